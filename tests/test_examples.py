"""The loop-tuning scripts in docs/examples run and say what is true: each is run here as a user would run it."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from types import ModuleType

import pytest
from PIL import Image

from harness.scenario import read_gains
from harness.tuning.linearise import linearise, shared
from harness.tuning.loops import joint_margins

EXAMPLES = Path(__file__).parent.parent / "docs" / "examples"


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bode_nyquist_draws_and_python_control_agrees_on_the_phase_margin(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files = _load("bode_nyquist").main(["--out", str(tmp_path)])
    for f in files:
        with Image.open(f) as im:
            assert im.format == "PNG" and im.size[0] > 500
    text = capsys.readouterr().out
    pairs = re.findall(r"python-control \(frd\) GM \S+, PM ([\d.]+) deg \| harness .*?PM ([\d.]+) deg", text)
    assert len(pairs) == 3
    for theirs, ours in pairs:
        assert float(theirs) == pytest.approx(float(ours), abs=0.01)


def test_tune_joint_meets_the_criteria_it_was_given(tmp_path: Path) -> None:
    out = tmp_path / "g.toml"
    q = [0.6, 0.9, 0.9708]
    gains = _load("tune_joint").main(["--joint", "1", "--pm", "50", "--gm", "8", "--out", str(out)])
    assert read_gains(out) == gains
    for m in (0.0, 65.0, 130.0):
        op = linearise(q, payload=m)
        if op.holdable:
            margins = joint_margins(op, gains, shared().geometry, 1e-3)[0]
            assert margins.pm >= 50.0 and margins.gm_db >= 8.0


def test_margins_over_payload_follow_the_inertia(tmp_path: Path) -> None:
    """At q = (1.293, 1.192, 0.031) the payload spans joint 1's inertia 55.7 to 520 kg m^2 (docs/tuning.md)."""
    result = _load("margins_over_payload").main(["--payloads", "4", "--out", str(tmp_path)])
    assert result["payload"].tolist() == pytest.approx([0.0, 130.0 / 3, 260.0 / 3, 130.0])
    assert result["inertia1"][0] == pytest.approx(55.7, abs=0.05)
    assert result["inertia1"][-1] == pytest.approx(520.4, abs=0.05)
    assert (tmp_path / "margins_over_payload.png").stat().st_size > 10_000
