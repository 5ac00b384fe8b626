"""Sweeps: sweep files expand into the same cases every time, every engine gives the same rows, a killed sweep
resumes to the same results, and bad files fail before any case runs."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main as wallmo
from harness.operators import FAMILIES, MIN_REST, Operator
from harness.scenario import ScenarioError
from harness.sweep import load_sweep, run_sweep
from harness.sweep.results import ResultsFile
from harness.sweep.spec import check_cases, parse_sweep, shipped_sweep
from harness.sweep.worker import BOUND_COLUMNS
from harness.verdict import METRICS

SMOKE = shipped_sweep("smoke")


def _rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _without_wall_time(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


def _sweep(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


# ---- sweep files ---------------------------------------------------------------------------------------------------


def test_smoke_sweep_expands_to_the_same_cases_every_time() -> None:
    spec = load_sweep(SMOKE)
    a, b = check_cases(spec), check_cases(load_sweep("smoke"))
    assert len(a) == spec.count() == 3 * 2 * 4 * 2
    assert [(c.axes, c.data) for c in a] == [(c.axes, c.data) for c in b]
    # grid axes crossed, random draws (s_bar, start pose) shared by the 24 grid points of one sample
    assert len({(c.axes["primitive"], c.axes["payload"], c.axes["operator.family"]) for c in a}) == 24
    assert len({c.axes["s_bar"] for c in a}) == 2
    assert all(0.1 <= c.axes["s_bar"] <= 1.0 for c in a)


def test_step_and_gains_override_keeps_the_cases() -> None:
    """`wallmo sweep --step --gains`: the same cases (axes, draws, start poses), every case at the new step with the
    gains file; the name and the digest change, so a results folder is never resumed across the override."""
    from harness.scenario import read_gains, shipped
    from harness.sweep.spec import override_base

    gains = shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml"
    plain = load_sweep("smoke")
    spec = override_base(plain, 1e-3, gains)
    assert spec.name == "smoke_step0.001_tuned_1ms" and spec.digest != plain.digest
    assert override_base(plain, 2e-3, gains).digest != spec.digest
    assert override_base(plain) is plain
    cases, base = check_cases(spec), check_cases(plain)
    assert [c.axes for c in cases] == [c.axes for c in base]
    for case, ref in zip(cases, base, strict=True):
        sc, rf = case.scenario(), ref.scenario()
        assert sc.step == 1e-3 and sc.pid == read_gains(gains) and sc.start_joints() == rf.start_joints()
        assert sc.duration == pytest.approx(rf.duration, abs=1e-3)


def test_grid_cases_of_one_draw_start_from_the_same_pose() -> None:
    """The traversal sweep crosses a generator axis with random draws: the four generators of a draw run the same
    case from the same start pose, so their rows compare like with like."""
    cases = check_cases(load_sweep("traversal"))
    assert len(cases) == 4 * 120
    for j in range(0, len(cases), 4):
        group = cases[j : j + 4]
        assert [c.axes["generator"] for c in group] == ["paper", "repaired", "edge", "adaptive"]
        assert all(c.axes["start.q"] == group[0].axes["start.q"] for c in group)
        assert all(c.data["target"] == group[0].data["target"] for c in group)
    assert len({tuple(c.axes["start.q"]) for c in cases}) == 120


def test_holdable_poses_are_holdable_at_the_cases_payload() -> None:
    from harness.tuning.linearise import holdable

    for case in check_cases(load_sweep(SMOKE))[:12]:
        assert holdable(case.axes["start.q"], case.axes["payload"])


def test_grid_zip_and_range(tmp_path: Path) -> None:
    spec = load_sweep(_sweep(tmp_path, """
name = "z"
base = "lift"
[[axis]]
key = "parameters.m_payload"
range = [0.0, 100.0, 3]
zip = "a"
[[axis]]
key = "parameters.h_int"
values = [1e-5, 2e-5, 5e-5]
zip = "a"
[[axis]]
key = "generator"
values = ["nominal", "repaired"]
"""))
    cases = check_cases(spec)
    assert len(cases) == 6
    assert {(c.axes["parameters.m_payload"], c.axes["parameters.h_int"]) for c in cases} == {
        (0.0, 1e-5), (50.0, 2e-5), (100.0, 5e-5)
    }
    assert cases[0].scenario().parameters["m_payload"] == 0.0


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('base = "lift"\nsteps = 2', "steps: unknown key"),
        ('base = "no_such"', "base: 'no_such' is neither"),
        ('base = "lift"\n[[axis]]\nkey = "payload"\nrange = [0, 1]', "axis[0].range: expected [start, stop, count]"),
        ('base = "lift"\n[[axis]]\nkey = "payload"\nuniform = [0, 1]', "seed: missing (required)"),
        ('base = "lift"\nseed = 1\n[[axis]]\nkey = "payload"\nuniform = [0, 1]', "samples: expected the number"),
        ('base = "lift"\n[[axis]]\nkey = "primitive"\nvalues = ["jump"]', "'jump' is not one of move, slide, lift"),
        ('base = "lift"\n[[axis]]\nkey = "operator.speed"\nvalues = [1]', "operators have the parameters"),
        ('base = "lift"\n[[axis]]\nkey = "payload"\nvalues = [1]\nzip = "a"\n[[axis]]\nkey = "s_bar"\n'
         'values = [1, 2]\nzip = "a"', "zip 'a' joins axes of different lengths"),
        ('base = "lift"\n[[axis]]\nkey = "parameters.no_such"\nvalues = [1.0]', "'no_such': the FMU has no such"),
        ('base = "lift"\n[[axis]]\nkey = "payload"\nvalues = [1.0]\nuniform = [0, 1]', "give exactly one of"),
        ('base = "lift"\n[case]\nprimitive = "lift"', "operator.family: missing"),
        ('base = "lift"\n[case]\nprimitive = "move"', "case.s_bar: missing"),
    ],
)
def test_bad_sweep_files_fail_before_any_case_runs(tmp_path: Path, body: str, message: str) -> None:
    path = _sweep(tmp_path, f'name = "bad"\n{body}\n')
    with pytest.raises(ScenarioError) as err:
        check_cases(load_sweep(path))
    assert message in str(err.value)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "out").exists()


# ---- operators --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("family", FAMILIES)
def test_every_operator_ends_released_for_a_second(family: str) -> None:
    op = Operator(family=family, direction=-1.0, amplitude=0.8, hold=0.7, seed=3)
    prof = op.profile("lift")
    t_release = prof.points[-1][0]
    assert prof.points[-1][1] == 0.0
    assert op.duration == pytest.approx(t_release + MIN_REST)
    t = np.linspace(0.0, op.duration, 5001)
    _, alpha = prof.sample(t)
    assert np.all(np.abs(alpha) <= 0.8 + 1e-12)
    assert np.all(alpha[t >= t_release] == 0.0)
    assert alpha[np.argmax(np.abs(alpha) > 0)] < 0  # pushed in the given direction first


def test_random_walk_is_seeded() -> None:
    a, b, c = (Operator(family="random_walk", seed=s, hold=2.0).profile("move").points for s in (5, 5, 6))
    assert a == b != c


def test_operator_refuses_a_short_rest() -> None:
    with pytest.raises(ValueError, match=r"released >= 1\.0 s"):
        Operator(family="ramp", rest=0.5)


# ---- engines ------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def smoke_two_workers(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("smoke2")
    outcome = run_sweep(load_sweep(SMOKE), out, workers=2, progress=False)
    assert outcome.ran == outcome.total == 48
    return out


def test_results_have_a_row_per_case_with_every_column(smoke_two_workers: Path) -> None:
    rows = _rows(smoke_two_workers)
    assert [int(r["case"]) for r in rows] == list(range(48))
    assert all(r["status"] == "ok" for r in rows)
    assert set(METRICS) <= set(rows[0]) and set(BOUND_COLUMNS) <= set(rows[0])
    # The time-optimal traversal bounds every generator's time to target from below; the verdict's "there" (within
    # 1.5 mm and slower than 0.01) may come a little before the exact rest-to-rest arrival the bound times.
    ratios = [float(r["time_ratio"]) for r in rows if math.isfinite(float(r["time_ratio"]))]
    assert ratios and min(ratios) > 0.98
    for name in ("summary.md", "deviation_by_axis.png", "joint_box.png", "cases/case_00047.toml"):
        assert (smoke_two_workers / name).is_file()
    summary = (smoke_two_workers / "summary.md").read_text()
    assert "GUID" in summary and "numpy" in summary and "wallmo run" in summary


def test_a_case_file_reproduces_its_row(smoke_two_workers: Path) -> None:
    """The worst case's scenario, written to DIR/cases, run alone: the same deviation bit for bit."""
    from harness.master import run_scenario
    from harness.scenario import Scenario

    row = max(_rows(smoke_two_workers), key=lambda r: float(r["max_deviation_mm"]))
    scenario = Scenario.load(smoke_two_workers / "cases" / f"case_{int(row['case']):05d}.toml")
    assert repr(1e3 * float(run_scenario(scenario).deviation.max())) == row["max_deviation_mm"]


def test_one_worker_gives_the_same_rows(tmp_path: Path, smoke_two_workers: Path) -> None:
    run_sweep(load_sweep(SMOKE), tmp_path, workers=1, progress=False)
    assert _without_wall_time(_rows(tmp_path)) == _without_wall_time(_rows(smoke_two_workers))


def test_dask_local_cluster_gives_the_same_rows(tmp_path: Path, smoke_two_workers: Path) -> None:
    run_sweep(load_sweep(SMOKE), tmp_path, dask_local=2, progress=False)
    assert _without_wall_time(_rows(tmp_path)) == _without_wall_time(_rows(smoke_two_workers))


def test_dask_scheduler_with_two_worker_processes_gives_the_same_rows(tmp_path: Path, smoke_two_workers: Path) -> None:
    dask = Path(sys.executable).parent / "dask"
    file = tmp_path / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([str(dask), "scheduler", "--scheduler-file", str(file), "--port", "0",
                               "--no-dashboard"], **quiet)]  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not file.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        for _ in range(2):
            procs.append(subprocess.Popen([str(dask), "worker", "--scheduler-file", str(file), "--nthreads", "1",
                                           "--no-dashboard"], **quiet))  # fmt: skip
        import json

        from distributed import Client

        address = json.loads(file.read_text())["address"]
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "out"
        assert wallmo(["sweep", str(SMOKE), "--out", str(out), "--scheduler", address, "--quiet"]) in (0, 3)
        assert _without_wall_time(_rows(out)) == _without_wall_time(_rows(smoke_two_workers))
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_killed_sweep_resumes_to_the_same_results(tmp_path: Path, smoke_two_workers: Path) -> None:
    """The sweep's whole process group killed (SIGKILL) part way, then started again with the same --out: only the
    missing cases run, none twice, none missing, and the file equals the uninterrupted run's."""
    out = tmp_path / "out"
    wallmo_command = Path(sys.executable).parent / "wallmo"  # the installed command, as a user runs it
    cmd = [str(wallmo_command), "sweep", str(SMOKE), "--out", str(out), "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            cwd=tmp_path)  # fmt: skip
    results = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if results.is_file() and results.read_text().count("\n") > 12:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = {r["case"] for r in _rows(out)} if results.stat().st_size else set()
    assert 0 < len(done_before) < 48
    resumed = run_sweep(load_sweep(SMOKE), out, workers=2, progress=False)
    assert resumed.resumed == len(done_before) and resumed.ran == 48 - len(done_before)
    rows = _rows(out)
    assert [int(r["case"]) for r in rows] == list(range(48))
    assert _without_wall_time(rows) == _without_wall_time(_rows(smoke_two_workers))


def test_a_torn_last_row_is_run_again(tmp_path: Path, smoke_two_workers: Path) -> None:
    import shutil

    out = tmp_path / "out"
    shutil.copytree(smoke_two_workers, out)
    text = (out / "results.csv").read_text()
    lines = text.splitlines(keepends=True)
    (out / "results.csv").write_text("".join(lines[:-3]) + lines[-3][: len(lines[-3]) // 2])  # cases 45, 46 gone
    outcome = run_sweep(load_sweep(SMOKE), out, workers=1, progress=False)
    assert outcome.resumed == 45 and outcome.ran == 3
    assert (out / "results.csv").read_text().count("\n") == 49
    assert _without_wall_time(_rows(out)) == _without_wall_time(_rows(smoke_two_workers))


def test_another_sweep_is_not_resumed_into_a_folder(tmp_path: Path, smoke_two_workers: Path) -> None:
    import shutil

    shutil.copytree(smoke_two_workers, tmp_path / "out")
    other = _sweep(tmp_path, 'name = "smoke"\nbase = "lift"\n[[axis]]\nkey = "payload"\nvalues = [1.0]\n')
    with pytest.raises(ScenarioError, match="holds the results of another sweep"):
        run_sweep(load_sweep(other), tmp_path / "out", workers=1, progress=False)


def test_failing_and_hung_cases_are_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    """A case the FMU refuses when it initialises (an actuator bound of 0: the open end of the range, which only the
    FMU checks) is an error row, one over its time limit a timeout row; the others run, and the exit code says the
    sweep did not pass.  A value outside the model description's range is refused before any case runs."""
    outside = _sweep(tmp_path, 'name = "outside"\nbase = "lift"\n[[axis]]\nkey = "payload"\nvalues = [-5.0, 80.0]\n')
    with pytest.raises(ScenarioError, match=r"case_00000.*parameters: 'm_payload': -5 is outside the FMU's range"):
        check_cases(load_sweep(outside))
    path = _sweep(tmp_path, """
name = "faults"
base = "lift"
[[axis]]
key = "parameters.tau_max[1]"
values = [0.0, 1000.0]
""")
    out = tmp_path / "out"
    assert wallmo(["sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 3
    rows = _rows(out)
    assert [r["status"] for r in rows] == ["error", "ok"]
    assert "FMUCallError" in rows[0]["message"] and "tau_max[1] = 0 is outside its range" in rows[0]["message"]
    assert rows[1]["passed"] == "true"
    # The time limit far from both cases' times (the refusal takes milliseconds, 20 s of Lift several seconds), so
    # that a loaded machine does not turn the error into a timeout or let the run finish.
    slow = _sweep(tmp_path, """
name = "slow"
base = "lift"
[[axis]]
key = "parameters.tau_max[1]"
values = [0.0, 1000.0]
[[axis]]
key = "duration"
values = [20.0]
""")
    out2 = tmp_path / "out2"
    assert wallmo(["sweep", str(slow), "--out", str(out2), "--workers", "2", "--timeout", "1.0", "--quiet"]) == 3
    assert [r["status"] for r in _rows(out2)] == ["error", "timeout"]


def test_results_file_refuses_a_file_as_folder(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ScenarioError, match="not a folder"):
        ResultsFile.open(f, ["case"], {"name": "x"})


def test_scheduler_without_distributed_says_what_to_install(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    path = _sweep(tmp_path, 'name = "one"\nbase = "lift"\n[[axis]]\nkey = "payload"\nvalues = [80.0]\n')
    assert wallmo(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:1"]) == 1
    assert "pip install 'wallmo[cluster]'" in capsys.readouterr().err


def test_parse_sweep_counts_without_running() -> None:
    spec = parse_sweep({"base": "lift", "axis": [{"key": "payload", "values": [1.0, 2.0]}]}, Path("."), "t", "t")
    assert spec.count() == 2 and math.isclose(check_cases(spec)[1].data["parameters"]["m_payload"], 2.0)


def test_sweep_benchmark_runs() -> None:
    """The sweep benchmark is run by hand for its figures (README); this only checks that it runs and prints them."""
    from harness.sweep import bench

    text = bench.report(quick=True)
    assert "cases per second" in text and "Dask LocalCluster" in text


def test_a_killed_worker_s_case_runs_again(tmp_path: Path, smoke_two_workers: Path) -> None:
    """A local worker process killed from outside mid-case: the case runs again on a new worker, and the results
    equal the undisturbed run's."""
    import threading

    out = tmp_path / "out"
    killed: list[int] = []

    def kill_a_worker() -> None:
        import multiprocessing

        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            children = multiprocessing.active_children()
            if children and (out / "results.csv").is_file() and (out / "results.csv").read_text().count("\n") > 5:
                os.kill(children[0].pid, signal.SIGKILL)
                killed.append(children[0].pid)
            time.sleep(0.05)

    t = threading.Thread(target=kill_a_worker)
    t.start()
    run_sweep(load_sweep(SMOKE), out, workers=2, progress=False)
    t.join()
    assert killed
    assert _without_wall_time(_rows(out)) == _without_wall_time(_rows(smoke_two_workers))
