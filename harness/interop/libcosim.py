"""Run an SSP package of the closed loop, or the plant FMU alone, in libcosim (DNV's co-simulation engine) through
its Python binding libcosimpy, and read the joint positions back.

libcosim's fixed-step master algorithm steps every component in parallel over [t_k, t_k+1] and only then passes
outputs to inputs (a Jacobi scheme): over step k the plant holds the controller's command of step k-1.
``wallmo run --ordering jacobi`` (:func:`harness.master.simulate`) runs the loop the same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..plant import N_JOINTS, fmu_path
from .ssp import PLANT

__all__ = ["JOINTS", "run_plant", "run_ssp"]

JOINTS = tuple(f"q[{i}]" for i in range(1, N_JOINTS + 1))
"""The plant outputs read back: the joint positions."""


def _libcosim() -> tuple[Any, Any, Any]:
    """libcosimpy's execution, observer and local-slave classes, its log at warnings and above."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
    except ImportError:
        raise ImportError("running in libcosim needs libcosimpy: pip install 'wallmo[interop]'") from None
    log_output_level(CosimLogLevel.WARNING)
    return CosimExecution, CosimObserver, CosimLocalSlave


def _joints(execution: Any, observer: Any, index: int, steps: int) -> np.ndarray:
    """Step ``execution`` ``steps`` times; the joint positions of slave ``index`` after each step (row k: at
    t_k+1)."""
    names = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    refs = [names[n] for n in JOINTS]
    last = observer.create_last_value()
    execution.add_observer(last)
    out = np.empty((steps, len(refs)))
    for k in range(steps):
        if not execution.step():
            raise RuntimeError(f"libcosim refused step {k} (see its log above)")
        out[k] = last.last_real_values(index, refs)
    return out


def run_ssp(ssp: Path, steps: int) -> np.ndarray:
    """``steps`` steps of an SSP package (:func:`harness.interop.ssp.export_ssp`) in libcosim at the package's own
    step; the plant's joint positions after each step."""
    execution, observer, _ = _libcosim()
    ex = execution.from_ssp_file(str(ssp))
    index = ex.slave_index_from_instance_name(PLANT)
    if index is None:
        raise ValueError(f"{ssp}: no component {PLANT!r}")
    return _joints(ex, observer, index, steps)


def run_plant(h: float, steps: int, values: Mapping[str, float], path: Path | None = None) -> np.ndarray:
    """The plant FMU (default: the installed FMI 2.0 one) alone in libcosim at step h, with ``values`` (parameters
    and the inputs tau_cmd, held) set as initial values; its joint positions after each step."""
    execution, observer, slave = _libcosim()
    ex = execution.from_step_size(round(h * 1e9))  # libcosim's time is in whole nanoseconds
    index = ex.add_local_slave(slave(fmu_path=str(path or fmu_path(2)), instance_name=PLANT))
    names = {v.name.decode(): v.reference for v in ex.slave_variables(index)}
    for name, value in values.items():
        if name not in names:
            raise ValueError(f"the plant FMU has no variable {name!r}")
        ex.real_initial_value(index, names[name], float(value))
    return _joints(ex, observer, index, steps)
