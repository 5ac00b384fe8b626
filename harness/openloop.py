"""Open-loop torque drives of the arm FMU: the plant alone, before any controller (the demo until the
controller lands, and a quick look at the physics)."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .plant import REAL_OUTPUTS, TAU_HOLD, Plant


@dataclass(frozen=True)
class OpenLoopRun:
    """Samples of one run: time and every Real output of the FMU (columns as REAL_OUTPUTS)."""

    t: np.ndarray
    real: np.ndarray

    def column(self, name: str) -> np.ndarray:
        """One output's samples by name."""
        return self.real[:, REAL_OUTPUTS.index(name)]


def hold_and_wiggle(
    plant: Plant, duration: float = 2.0, step: float = 1e-3, amplitude: tuple[float, float, float] = (60.0, 200.0, 20.0)
) -> OpenLoopRun:
    """Drive the arm with the holding torque measured at the start plus sinusoids of the given amplitudes
    (0.5, 0.7 and 0.9 Hz on joints 1, 2 and 3): the arm sways about its start pose without a controller."""
    if not (duration > 0 and step > 0):
        raise ValueError(f"duration {duration} and step {step} must be positive")
    n = round(duration / step)
    hold = [plant.real[TAU_HOLD + i] for i in range(3)]
    freq = (0.5, 0.7, 0.9)
    t = np.empty(n + 1)
    real = np.empty((n + 1, len(REAL_OUTPUTS)))
    t[0] = plant.time
    real[0] = plant.real
    for k in range(1, n + 1):
        tk = plant.time
        plant.set_tau_cmd(*(hold[i] + amplitude[i] * math.sin(2 * math.pi * freq[i] * tk) for i in range(3)))
        plant.step(step)
        t[k] = plant.time
        real[k] = plant.real
    return OpenLoopRun(t, real)


def write_csv(run: OpenLoopRun, path: Path) -> None:
    """The run as CSV: a header of names, then one row per sample."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *REAL_OUTPUTS])
        for tk, row in zip(run.t, run.real, strict=True):
            w.writerow([repr(float(tk)), *(repr(float(v)) for v in row)])


def plot(run: OpenLoopRun, path: Path) -> None:
    """Joint positions, applied efforts and the tool path in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    for i, unit in zip(range(1, 4), ("rad", "m", "rad"), strict=True):
        ax[0].plot(run.t, run.column(f"q[{i}]"), label=f"q{i} [{unit}]")
        ax[1].plot(run.t, run.column(f"tau[{i}]"), label=f"tau{i} [{'N' if i == 2 else 'N m'}]")
    ax[0].set(xlabel="t [s]", title="joint positions")
    ax[1].set(xlabel="t [s]", title="applied efforts")
    ax[2].plot(run.column("x"), run.column("y"))
    ax[2].set(xlabel="x [m]", ylabel="y [m]", title="tool path", aspect="equal")
    for a in ax[:2]:
        a.legend()
        a.grid(True)
    ax[2].grid(True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
