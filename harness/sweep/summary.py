"""A sweep's summary: ``summary.md`` (pass rates, failures by kind, the worst cases with the command that reproduces
each, package versions and the FMU's GUID) and two plots: the deviation against each axis, and the worst cases
over the joint box.  Everything is computed from results.csv, so a resumed sweep summarises what it holds."""

from __future__ import annotations

import json
import math
import platform
import shlex
from collections import Counter
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ..files import replacing
from ..verdict import ACCURACY
from .results import finite

__all__ = ["versions", "write_plots", "write_summary"]

WORST = 10
"""How many worst cases summary.md lists."""
_PACKAGES = ("wallmo", "numpy", "scipy", "fmpy", "control", "dask", "distributed")


def versions() -> dict[str, str]:
    """Python's and the packages' versions: the same sweep file and seed give the same cases with these."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _rate(k: int, n: int) -> str:
    return f"{k} / {n} ({100 * k / n:.1f} %)" if n else "0 / 0"


def _badness(row: Mapping[str, str]) -> tuple[int, float]:
    """Sort key, worst first: errors and timeouts, then failed verdicts, by deviation."""
    if row["status"] != "ok":
        return (0, 0.0)
    dev = finite(row["max_deviation_mm"])
    return (1 if row["passed"] == "false" else 2, -dev if math.isfinite(dev) else -math.inf)


def write_summary(
    folder: Path,
    rows: Sequence[Mapping[str, str]],
    axis_keys: Sequence[str],
    identity: Mapping[str, Any],
    total: int,
) -> str:
    """Write ``folder/summary.md`` and return its text."""
    n = len(rows)
    ok = [r for r in rows if r["status"] == "ok"]
    status = Counter(r["status"] for r in rows)
    passed = sum(r["passed"] == "true" for r in rows)
    accurate = sum(finite(r["max_deviation_mm"]) <= 1e3 * ACCURACY for r in ok)
    reachable = [r for r in ok if r["target_reachable"] == "true" and r["target_asked"] == "true"]
    unreachable = [r for r in ok if r["target_reachable"] == "false"]
    reached = sum(r["target_reached"] == "true" for r in reachable)
    safe = sum(r["passed"] == "true" for r in unreachable)
    reasons: Counter[str] = Counter()
    for r in rows:
        if r["passed"] != "true":
            for part in r["message"].split("; "):
                reasons[_reason(part) if r["status"] == "ok" else r["status"]] += 1
    lines = [
        f"# Sweep `{identity['name']}`",
        "",
        f"{identity.get('description', '')}".strip(),
        "",
        f"- cases: {n} of {total} ran ({', '.join(f'{k}: {v}' for k, v in sorted(status.items()))})",
        f"- passed every check of the verdict (harness/verdict.py): **{_rate(passed, n)}**",
        f"- within {1e3 * ACCURACY:g} mm of the path: {_rate(accurate, n)}",
        f"- reachable targets the operator asked for, reached: {_rate(reached, len(reachable))}",
        f"- targets beyond what the arm can reach or hold, stopped safely (on the path, at rest, no end stop): "
        f"{_rate(safe, len(unreachable))}; of them stopped at an edge the generator reported: "
        f"{_rate(sum(r['stopped_at_edge'] == 'true' for r in unreachable), len(unreachable))}",
        f"- end stop touched: {sum(r['end_stop'] == 'true' for r in ok)}; runaway (> 100 mm): "
        f"{sum(r['runaway'] == 'true' for r in ok)}; not at rest at the end: "
        f"{sum(r['end_at_rest'] == 'false' for r in ok)}",
    ]
    if ok:
        dev = np.array([finite(r["max_deviation_mm"]) for r in ok])
        wall = np.array([finite(r["wall_time"]) for r in ok])
        lines.append(
            f"- max path deviation: median {np.nanmedian(dev):.3f} mm, 95th percentile "
            f"{np.nanpercentile(dev, 95):.3f} mm, worst {np.nanmax(dev):.3f} mm; wall time per case: median "
            f"{np.nanmedian(wall):.2f} s"
        )
    if reasons:
        lines += ["", "## Failures by kind", "", "| failure | cases |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in reasons.most_common()]
    lines += _by_operator(ok)
    worst = sorted((r for r in rows if r["passed"] != "true" or r["status"] != "ok"), key=_badness)[:WORST]
    if not worst:
        worst = sorted(ok, key=_badness)[:WORST]
    lines += ["", f"## Worst cases (first {len(worst)})", ""]
    lines += ["| case | " + " | ".join(axis_keys) + " | deviation [mm] | verdict | reproduce |",
              "|---|" + "---|" * len(axis_keys) + "---|---|---|"]  # fmt: skip
    for r in worst:
        case_file = folder / "cases" / f"case_{int(r['case']):05d}.toml"
        cmd = f"wallmo run {shlex.quote(str(case_file))}"
        verdict = "pass" if r["passed"] == "true" else (r["message"] or r["status"])
        lines.append(
            f"| {r['case']} | " + " | ".join(_short(r[k]) for k in axis_keys)
            + f" | {_short(r['max_deviation_mm'])} | {verdict} | `{cmd}` |"
        )  # fmt: skip
    lines += ["", "## Reproducibility", ""]
    lines += [f"- sweep file: `{identity['source']}` (digest {identity['digest']}), seed {identity['seed']}"]
    lines += [f"- FMU: {identity['fmu']} (GUID {identity['guid']})"]
    lines += [f"- {k} {v}" for k, v in identity["versions"].items()]
    if ok:
        lines += ["", "Plots: `deviation_by_axis.png`, `joint_box.png`.", ""]
    text = "\n".join(lines)
    with replacing(folder / "summary.md") as tmp:
        tmp.write_text(text, encoding="utf-8")
    return text


_GROUPS = ("generator", "operator.family")
"""The axes the operator table is split by, where the sweep has them."""


def _by_operator(ok: Sequence[Mapping[str, str]]) -> list[str]:
    """Per generator and operator family (where the sweep has those axes; else all cases): the time to target over
    the time-optimal bound, how closely the path followed the stick, and how far it went after the last release."""
    if not ok or "follow_rms" not in ok[0]:
        return []
    keys = [k for k in _GROUPS if k in ok[0]]
    groups: dict[str, list[Mapping[str, str]]] = {}
    for r in ok:
        name = " / ".join(r[k].strip('"') for k in keys) if keys else "all"
        groups.setdefault(name, []).append(r)
    out = [
        "", "## The operator and the time-optimal bound", "",
        "Time ratio: time to target over the time-optimal traversal of the same path (harness/optimal.py), over "
        "the cases that reached their target; follow: RMS of sd - alpha s_bar; stop: path distance after the last "
        "release (medians).", "",
        f"| {' / '.join(keys) or 'cases'} | cases | with a bound | time ratio: median | worst | follow RMS | "
        "stop distance |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for name, rs in sorted(groups.items()):
        ratio = _finite([r.get("time_ratio", "nan") for r in rs])
        follow = _finite([r["follow_rms"] for r in rs])
        stop = _finite([r["stop_distance"] for r in rs])
        out.append(
            f"| {name} | {len(rs)} | {len(ratio)} | {_fmt(np.median, ratio, 2)} | {_fmt(np.max, ratio, 2)} | "
            f"{_fmt(np.median, follow, 4)} | {_fmt(np.median, stop, 4)} |"
        )
    return out


def _finite(values: Sequence[str]) -> np.ndarray:
    """The finite numbers among results-file fields."""
    a = np.array([finite(v) for v in values], dtype=float)
    return a[np.isfinite(a)]


def _fmt(stat: Any, values: np.ndarray, digits: int) -> str:
    """stat(values) to ``digits`` decimals, or "-" when there are none (a case with no target, no release)."""
    return f"{stat(values):.{digits}f}" if len(values) else "-"


def _reason(message: str) -> str:
    """The kind of a verdict's failure ("kind: detail", harness.verdict)."""
    return message.split(":", 1)[0]


def _short(text: str) -> str:
    v = finite(text)
    if math.isfinite(v):
        return f"{v:.4g}"
    try:
        value = json.loads(text)
    except ValueError:
        return text
    if isinstance(value, list):
        return "(" + ", ".join(f"{x:.3f}" if isinstance(x, float) else str(x) for x in value) + ")"
    return str(value)


def write_plots(folder: Path, rows: Sequence[Mapping[str, str]], axis_keys: Sequence[str]) -> list[Path]:
    """``deviation_by_axis.png`` (a panel per axis; a categorical axis as jittered columns) and ``joint_box.png``
    (start poses in the joint box, coloured by deviation, failures marked)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return []
    dev = np.array([max(finite(r["max_deviation_mm"]), 1e-4) for r in ok])
    failed = np.array([r["passed"] != "true" for r in ok])
    written = []
    keys = [k for k in axis_keys if k != "start.q"] or list(axis_keys)
    cols = min(3, len(keys)) or 1
    nrows = math.ceil(len(keys) / cols) if keys else 1
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.2 * nrows), squeeze=False)
    rng = np.random.Generator(np.random.PCG64(0))
    for ax, key in zip(axes.flat, keys, strict=False):
        raw = [json.loads(r[key]) for r in ok]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw):
            x = np.array(raw, dtype=float)
            ax.set_xlabel(key)
        else:
            labels = sorted({json.dumps(v) for v in raw})
            x = np.array([labels.index(json.dumps(v)) for v in raw]) + rng.uniform(-0.2, 0.2, len(raw))
            ax.set_xticks(range(len(labels)), [_short(lab) for lab in labels], rotation=30, fontsize=7)
            ax.set_xlabel(key)
        ax.scatter(x[~failed], dev[~failed], s=8, c="tab:blue", label="passed")
        ax.scatter(x[failed], dev[failed], s=14, c="tab:red", marker="x", label="failed")
        ax.axhline(1e3 * ACCURACY, color="k", lw=0.8, ls="--", label=f"{1e3 * ACCURACY:g} mm")
        ax.set_yscale("log")
        ax.set_ylabel("max path deviation [mm]")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"path deviation per case ({len(ok)} cases, {int(failed.sum())} failed)")
    fig.tight_layout()
    path = folder / "deviation_by_axis.png"
    with replacing(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    written.append(path)

    q = np.array([[finite(r[f"q_start{i}"]) for i in (1, 2, 3)] for r in ok])
    fig, axes2 = plt.subplots(1, 3, figsize=(14, 4.4), layout="constrained")
    names = ("q1 [rad]", "q2 [m]", "q3 [rad]")
    order = np.argsort(dev)  # the worst drawn last, on top
    for ax, (a, b) in zip(axes2, ((0, 1), (0, 2), (1, 2)), strict=True):
        sc = ax.scatter(q[order, a], q[order, b], c=np.log10(dev[order]), s=10, cmap="viridis")
        bad = failed[order]
        ax.scatter(q[order][bad, a], q[order][bad, b], s=40, facecolors="none", edgecolors="tab:red", label="failed")
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.grid(alpha=0.3)
    fig.colorbar(sc, ax=axes2, label="log10 max path deviation [mm]")
    axes2[0].legend(fontsize=7)
    fig.suptitle("start poses over the joint box (failed cases circled)")
    path = folder / "joint_box.png"
    with replacing(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    written.append(path)
    return written
