"""The README's result tables are generated (harness/report.py) and match a fresh run of the shipped scenarios."""

from __future__ import annotations

from pathlib import Path

from harness.report import TABLES, regenerate, stale

README = Path(__file__).parent.parent / "README.md"


def test_every_generated_table_in_the_readme_matches_a_fresh_run() -> None:
    text = README.read_text(encoding="utf-8")
    assert all(f"<!-- report: {name} -->" in text for name in TABLES), "every table is in the README"
    assert stale(text) == [], "run `wallmo report readme` and commit the README"


def test_a_changed_figure_is_found_and_rewritten() -> None:
    text = "intro\n<!-- report: a -->\n| x |\n|---|\n| 1.0 |\n<!-- /report -->\nend\n"

    def make(name: str) -> str:
        return "| x |\n|---|\n| 2.0 |"

    assert stale(text, make) == ["a"]
    fresh = regenerate(text, make)
    assert fresh == text.replace("| 1.0 |", "| 2.0 |") and stale(fresh, make) == []
