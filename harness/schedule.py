"""Gain scheduling of the joint velocity PIDs (Table 5) on the measured configuration q.

A :class:`GainSchedule` is a table of PID gains (kp, ki, kd per joint) at the nodes of a grid over the joint box;
between nodes the gains are interpolated multilinearly in q, outside the grid the nearest boundary value is kept
(q clamped to the grid).  The scheduling variable is what the controller measures, q, never a plant parameter: the
payload is covered by tuning each node for every payload the arm can hold there (harness/tuning/schedule.py,
docs/tuning.md for the experiment that chose q).

:class:`ScheduledPIDs` runs :class:`harness.controllers.JointPIDs`' law with gains that follow q.  Gain changes are
bumpless: before the step's command is formed, the integrator takes I += (kp_old - kp_new) e, so that
u = kp e + I + D is the same with the old and the new gains at the step they change.  Over the following steps this
is exactly the incremental PI law u_k = u_{k-1} + kp_k (e_k - e_{k-1}) + ki h e_{k-1}, whose output is continuous
whatever the gains do; ki and kd need nothing: the integrator and the derivative filter hold effort (N m / N), so a
new ki or kd changes only the next increments.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from .controllers import JointPIDs, PIDGains, Triple, filter_coefficients

__all__ = [
    "Axes",
    "GainSchedule",
    "ScheduledPIDs",
]

Axes = tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]


@dataclass(frozen=True)
class GainSchedule:
    """PID gains at the nodes of a grid over q = (q1, q2, q3): ``axes`` the node coordinates per joint (increasing,
    at least one each), ``kp``, ``ki``, ``kd`` one triple per node in C order (q3's index fastest, as
    ``itertools.product(*axes)``).  ``derivative_filter``, ``anti_windup`` and ``derivative_on_measurement`` are
    those of :class:`PIDGains`, the same at every node.  ``every``: the gains are looked up every that many
    communication steps (1: every step)."""

    axes: Axes
    kp: tuple[Triple, ...]
    ki: tuple[Triple, ...]
    kd: tuple[Triple, ...]
    derivative_filter: float = 150.0
    anti_windup: bool = True
    derivative_on_measurement: bool = True
    every: int = 1

    def __post_init__(self) -> None:
        if len(self.axes) != 3:
            raise ValueError(f"a gain schedule needs one axis per joint (3), got {len(self.axes)}")
        for j, ax in enumerate(self.axes, start=1):
            if not ax or not all(math.isfinite(v) for v in ax) or any(b <= a for a, b in itertools.pairwise(ax)):
                raise ValueError(f"schedule axis q{j} = {ax!r}: expected finite, strictly increasing node values")
        n = math.prod(len(ax) for ax in self.axes)
        for name in ("kp", "ki", "kd"):
            table = getattr(self, name)
            if len(table) != n:
                raise ValueError(f"schedule {name}: {len(table)} triples for {n} nodes (the axes' product)")
        if not (isinstance(self.every, int) and not isinstance(self.every, bool) and self.every >= 1):
            raise ValueError(f"schedule every = {self.every!r}: expected a whole number of steps >= 1")
        for k in range(n):  # PIDGains checks each node's gains and the shared fields
            self.node_gains(k)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Nodes per axis."""
        return len(self.axes[0]), len(self.axes[1]), len(self.axes[2])

    def nodes(self) -> list[tuple[float, float, float]]:
        """The node configurations, in the order of the gain tables."""
        return [(a, b, c) for a, b, c in itertools.product(*self.axes)]

    def node_gains(self, k: int) -> PIDGains:
        """The gains of node k."""
        return PIDGains(kp=self.kp[k], ki=self.ki[k], kd=self.kd[k], derivative_filter=self.derivative_filter,
                        anti_windup=self.anti_windup, derivative_on_measurement=self.derivative_on_measurement)

    def weights(self, q: Sequence[float]) -> list[tuple[int, float]]:
        """(node index, weight) of the multilinear interpolation at q (q clamped to the grid); weights sum to 1."""
        per_axis = []
        for ax, x in zip(self.axes, q, strict=True):
            if len(ax) == 1 or x <= ax[0]:
                per_axis.append(((0, 1.0),))
            elif x >= ax[-1]:
                per_axis.append(((len(ax) - 1, 1.0),))
            else:
                i = bisect.bisect_right(ax, x) - 1
                t = (x - ax[i]) / (ax[i + 1] - ax[i])
                per_axis.append(((i, 1.0 - t), (i + 1, t)))
        _, n2, n3 = self.shape
        out = []
        for (i, wi), (j, wj), (k, wk) in itertools.product(*per_axis):
            w = wi * wj * wk
            if w:
                out.append(((i * n2 + j) * n3 + k, w))
        return out

    def gains_at(self, q: Sequence[float]) -> PIDGains:
        """The interpolated gains at configuration q."""
        wts = self.weights(q)

        def blend(table: tuple[Triple, ...]) -> Triple:
            return (sum(w * table[k][0] for k, w in wts), sum(w * table[k][1] for k, w in wts),
                    sum(w * table[k][2] for k, w in wts))

        return PIDGains(kp=blend(self.kp), ki=blend(self.ki), kd=blend(self.kd),
                        derivative_filter=self.derivative_filter, anti_windup=self.anti_windup,
                        derivative_on_measurement=self.derivative_on_measurement)

    @classmethod
    def fixed(cls, gains: PIDGains) -> GainSchedule:
        """A one-node schedule holding ``gains`` everywhere."""
        return cls(((0.0,), (0.0,), (0.0,)), (gains.kp,), (gains.ki,), (gains.kd,), gains.derivative_filter,
                   gains.anti_windup, gains.derivative_on_measurement)


class ScheduledPIDs(JointPIDs):
    """:class:`JointPIDs` whose gains follow the measured configuration (module docstring: bumpless transfer).

    :meth:`step` takes q with the errors; every ``schedule.every``-th call it interpolates the gains at q and, if
    they moved, shifts the integrators by (kp_old - kp_new) e before :meth:`JointPIDs.update` forms the command
    with the new constants.  The interpolation runs on plain floats (one tuple of (b, kp, ki h) per node, prepared
    once); a lookup still costs about eight PID updates, hence ``every`` (docs/tuning.md).  ``gains`` (JointPIDs')
    are the gains at the start configuration q0."""

    __slots__ = ("_count", "_every", "_n2", "_n3", "_node_consts", "schedule")

    def __init__(self, schedule: GainSchedule, h: float, q0: Sequence[float], u0: Triple, tau_min: Triple,
                 tau_max: Triple) -> None:
        super().__init__(schedule.gains_at(q0), h, u0, tau_min, tau_max)
        self.schedule = schedule
        self._every = schedule.every
        self._count = 0
        _, self._n2, self._n3 = schedule.shape
        # Per node the constants update uses, b (the derivative filter's) and ki h, in JointPIDs' _consts order.
        self._node_consts = [
            (*filter_coefficients(schedule.derivative_filter, kd, h)[1], *kp, *(k * h for k in ki))
            for kp, ki, kd in zip(schedule.kp, schedule.ki, schedule.kd, strict=True)
        ]

    def _lookup(self, q1: float, q2: float, q3: float) -> list[float]:
        """(b1, b2, b3, kp1, kp2, kp3, ki1 h, ki2 h, ki3 h) interpolated at q: trilinear over the cell's eight
        nodes, written out on the node tuples (no PIDGains built, unlike :meth:`GainSchedule.gains_at`)."""
        cells = []
        for ax, x in zip(self.schedule.axes, (q1, q2, q3), strict=True):
            n = len(ax)
            if n == 1 or x <= ax[0]:
                cells.append((0, 0, 0.0))
            elif x >= ax[-1]:
                cells.append((n - 1, n - 1, 0.0))
            else:
                i = bisect.bisect_right(ax, x) - 1
                cells.append((i, i + 1, (x - ax[i]) / (ax[i + 1] - ax[i])))
        (i0, i1, t1), (j0, j1, t2), (k0, k1, t3) = cells
        n2, n3 = self._n2, self._n3
        nodes = self._node_consts
        acc = [0.0] * 9
        for i, wi in ((i0, 1.0 - t1), (i1, t1)):
            for j, wj in ((j0, 1.0 - t2), (j1, t2)):
                wij = wi * wj
                for k, wk in ((k0, 1.0 - t3), (k1, t3)):
                    w = wij * wk
                    if w:
                        c = nodes[(i * n2 + j) * n3 + k]
                        for m in range(9):
                            acc[m] += w * c[m]
        return acc

    def step(self, q1: float, q2: float, q3: float, e1: float, e2: float, e3: float, m1: float = 0.0,
             m2: float = 0.0, m3: float = 0.0) -> Triple:
        """The commanded efforts at configuration q for the velocity errors e (m: -qd, as :meth:`update`)."""
        if self._count % self._every == 0:
            c = self._consts
            b1, b2, b3, kp1, kp2, kp3, k1, k2, k3 = self._lookup(q1, q2, q3)
            # Bumpless: the command formed below with kp_new equals the one kp_old would give.
            self._I1 += (c[4] - kp1) * e1
            self._I2 += (c[5] - kp2) * e2
            self._I3 += (c[6] - kp3) * e3
            self._consts = (c[0], b1, b2, b3, kp1, kp2, kp3, k1, k2, k3, *c[10:])
        self._count += 1
        return self.update(e1, e2, e3, m1, m2, m3)
