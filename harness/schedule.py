"""Gain scheduling of the joint velocity PIDs (Table 5) on the measured configuration q and the held effort.

A :class:`GainSchedule` is a table of PID gains (kp, ki, kd per joint) at the nodes of a grid over the joint box;
between nodes the gains are interpolated multilinearly in q, outside the grid the nearest boundary value is kept
(q clamped to the grid).  The scheduling variables are what the controller measures, never a plant parameter:

* q, and
* optionally the effort its integrators hold at rest, which reveals the payload: at rest the integrators carry
  the gravity torque g(q, m), affine in the payload m.  A schedule with payload classes keeps, per q node, the
  held efforts of joints 1 and 2 at 0 kg and per kg (``held``, tabulated offline from the linearisation's trim
  torques, like the gains); the controller interpolates them at its q and takes the least-squares payload
  estimate m_hat from the efforts it holds.  m_hat picks one of the classes (``payload``: the class boundaries in
  kg), each with its own table of gains over q.  The estimate is taken at rest only (at the start, and again after
  ``settle`` s with every joint at rest): moving, the integrators also carry inertial and friction torques.  Each
  class's nodes are tuned over the payloads of the class (harness/tuning/schedule.py; docs/tuning.md for the
  experiment that showed the payload is needed).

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
Held = tuple[float, float, float, float]
"""Per q node: the held efforts of joints 1 and 2 at 0 kg (N m, N) and their slopes per kg of payload."""

REST_SPEED = 1e-3
"""|qd| (rad/s, m/s) below which a joint counts as at rest for the held-effort estimate."""


@dataclass(frozen=True)
class GainSchedule:
    """PID gains at the nodes of a grid over q = (q1, q2, q3): ``axes`` the node coordinates per joint (increasing,
    at least one each), ``kp``, ``ki``, ``kd`` one triple per node in C order (q3's index fastest, as
    ``itertools.product(*axes)``), one such table per payload class (class 0 first).  ``derivative_filter``,
    ``anti_windup`` and ``derivative_on_measurement`` are those of :class:`PIDGains`, the same at every node.
    ``every``: the gains are looked up every that many communication steps (1: every step).

    Payload classes (module docstring): ``payload`` the class boundaries in kg of the estimated payload
    (increasing; empty: one class, q alone), ``held`` one :data:`Held` per q node (required with classes),
    ``settle`` the time at rest (s) before the estimate is taken again."""

    axes: Axes
    kp: tuple[Triple, ...]
    ki: tuple[Triple, ...]
    kd: tuple[Triple, ...]
    derivative_filter: float = 150.0
    anti_windup: bool = True
    derivative_on_measurement: bool = True
    every: int = 1
    payload: tuple[float, ...] = ()
    held: tuple[Held, ...] = ()
    settle: float = 0.2

    def __post_init__(self) -> None:
        self._check_axes()
        self._check_tables()
        if not (isinstance(self.every, int) and not isinstance(self.every, bool) and self.every >= 1):
            raise ValueError(f"schedule every = {self.every!r}: expected a whole number of steps >= 1")
        if not (self.settle >= 0.0 and math.isfinite(self.settle)):
            raise ValueError(f"schedule settle = {self.settle!r}: expected a time >= 0 s")
        n = self.n_nodes
        for c in range(self.classes):  # PIDGains checks each node's gains and the shared fields
            for k in range(n):
                self.node_gains(k, c)

    def _check_axes(self) -> None:
        """The q axes and the payload classes' boundaries: finite and strictly increasing."""
        if len(self.axes) != 3:
            raise ValueError(f"a gain schedule needs one axis per joint (3), got {len(self.axes)}")
        for j, ax in enumerate(self.axes, start=1):
            if not ax or not all(math.isfinite(v) for v in ax) or any(b <= a for a, b in itertools.pairwise(ax)):
                raise ValueError(f"schedule axis q{j} = {ax!r}: expected finite, strictly increasing node values")
        if not all(math.isfinite(v) for v in self.payload) or any(
                b <= a for a, b in itertools.pairwise(self.payload)):
            raise ValueError(f"schedule payload = {self.payload!r}: expected finite, strictly increasing class "
                             "boundaries (kg)")

    def _check_tables(self) -> None:
        """One gains triple per node and class, one held-effort row per node (with payload classes only)."""
        if not self.payload and self.held:
            raise ValueError("schedule held: a held-effort table without payload classes (payload = [...])")
        n = self.n_nodes
        per = f"{n} nodes x {self.classes} payload classes" if self.payload else f"{n} nodes (the axes' product)"
        for name in ("kp", "ki", "kd"):
            table = getattr(self, name)
            if len(table) != n * self.classes:
                raise ValueError(f"schedule {name}: {len(table)} triples for {per}")
        if self.payload and len(self.held) != n:
            raise ValueError(f"schedule held: {len(self.held)} rows for {n} nodes (payload classes need one "
                             "[j1 at 0 kg, j2 at 0 kg, j1 per kg, j2 per kg] per node)")
        for k, row in enumerate(self.held):
            if len(row) != 4 or not all(math.isfinite(v) for v in row) or row[2] ** 2 + row[3] ** 2 == 0.0:
                raise ValueError(f"schedule held, node {k}: expected four finite numbers, the slopes not both "
                                 f"zero, got {row!r}")

    @property
    def shape(self) -> tuple[int, int, int]:
        """Nodes per axis."""
        return len(self.axes[0]), len(self.axes[1]), len(self.axes[2])

    @property
    def n_nodes(self) -> int:
        """Nodes of the q grid (per payload class)."""
        return math.prod(len(ax) for ax in self.axes)

    @property
    def classes(self) -> int:
        """Payload classes (1: the schedule is on q alone)."""
        return len(self.payload) + 1

    def class_range(self, c: int) -> tuple[float, float]:
        """The estimated payloads (kg) of class c: [lower, upper), unbounded at the ends."""
        bounds = (-math.inf, *self.payload, math.inf)
        return bounds[c], bounds[c + 1]

    def nodes(self) -> list[tuple[float, float, float]]:
        """The node configurations, in the order of (each class's) gain table."""
        return [(a, b, c) for a, b, c in itertools.product(*self.axes)]

    def node_gains(self, k: int, c: int = 0) -> PIDGains:
        """The gains of node k in payload class c."""
        i = c * self.n_nodes + k
        return PIDGains(kp=self.kp[i], ki=self.ki[i], kd=self.kd[i], derivative_filter=self.derivative_filter,
                        anti_windup=self.anti_windup, derivative_on_measurement=self.derivative_on_measurement)

    def estimate(self, q: Sequence[float], held: Sequence[float]) -> float:
        """The payload (kg) whose gravity the held efforts of joints 1 and 2 (``held[0]``, ``held[1]``) balance at
        configuration q: least squares on the affine held-effort table interpolated at q (NaN without classes)."""
        if not self.payload:
            return math.nan
        a1 = a2 = b1 = b2 = 0.0
        for k, w in self.weights(q):
            r = self.held[k]
            a1 += w * r[0]
            a2 += w * r[1]
            b1 += w * r[2]
            b2 += w * r[3]
        return (b1 * (held[0] - a1) + b2 * (held[1] - a2)) / (b1 * b1 + b2 * b2)

    def payload_class(self, q: Sequence[float], held: Sequence[float]) -> int:
        """The class the controller picks at rest at q holding efforts ``held`` (0 without classes)."""
        return bisect.bisect_right(self.payload, self.estimate(q, held)) if self.payload else 0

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

    def gains_at(self, q: Sequence[float], c: int = 0) -> PIDGains:
        """The interpolated gains at configuration q in payload class c."""
        off = c * self.n_nodes
        wts = [(off + k, w) for k, w in self.weights(q)]

        def blend(table: tuple[Triple, ...]) -> Triple:
            return (sum(w * table[k][0] for k, w in wts), sum(w * table[k][1] for k, w in wts),
                    sum(w * table[k][2] for k, w in wts))

        return PIDGains(kp=blend(self.kp), ki=blend(self.ki), kd=blend(self.kd),
                        derivative_filter=self.derivative_filter, anti_windup=self.anti_windup,
                        derivative_on_measurement=self.derivative_on_measurement)

    def gains_held(self, q: Sequence[float], held: Sequence[float]) -> PIDGains:
        """The gains the controller runs at rest at q holding efforts ``held`` (its class, interpolated at q)."""
        return self.gains_at(q, self.payload_class(q, held))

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
    are the gains at the start configuration q0.

    With payload classes the controller starts at rest holding ``u0``: its integrators' efforts give the class.
    At a lookup with every joint's |qd| below :data:`REST_SPEED` it counts the time at rest; after
    ``schedule.settle`` s of it the class is taken again from the integrators (``payload_class``), which is how a
    payload picked up or set down reaches the gains.  A class change is a gain change like any other (bumpless)."""

    __slots__ = ("_count", "_every", "_n2", "_n3", "_node_consts", "_rest", "_settle", "payload_class", "schedule")

    def __init__(self, schedule: GainSchedule, h: float, q0: Sequence[float], u0: Triple, tau_min: Triple,
                 tau_max: Triple) -> None:
        cls = schedule.payload_class(q0, u0)
        super().__init__(schedule.gains_at(q0, cls), h, u0, tau_min, tau_max)
        self.schedule = schedule
        self.payload_class = cls
        self._every = schedule.every
        self._count = 0
        self._rest = 0
        # Lookups at rest before the class is taken again (none without classes).
        self._settle = max(1, math.ceil(schedule.settle / (h * schedule.every))) if schedule.payload else 0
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
        off = self.payload_class * self.schedule.n_nodes
        acc = [0.0] * 9
        for i, wi in ((i0, 1.0 - t1), (i1, t1)):
            for j, wj in ((j0, 1.0 - t2), (j1, t2)):
                wij = wi * wj
                for k, wk in ((k0, 1.0 - t3), (k1, t3)):
                    w = wij * wk
                    if w:
                        c = nodes[off + (i * n2 + j) * n3 + k]
                        for m in range(9):
                            acc[m] += w * c[m]
        return acc

    def step(self, q1: float, q2: float, q3: float, e1: float, e2: float, e3: float, m1: float = 0.0,
             m2: float = 0.0, m3: float = 0.0) -> Triple:
        """The commanded efforts at configuration q for the velocity errors e (m: -qd, as :meth:`update`)."""
        if self._count % self._every == 0:
            if self._settle:
                at_rest = abs(m1) < REST_SPEED and abs(m2) < REST_SPEED and abs(m3) < REST_SPEED
                self._rest = self._rest + 1 if at_rest else 0
                if self._rest >= self._settle:
                    self._rest = 0
                    self.payload_class = self.schedule.payload_class((q1, q2, q3), (self._I1, self._I2))
            c = self._consts
            b1, b2, b3, kp1, kp2, kp3, k1, k2, k3 = self._lookup(q1, q2, q3)
            # Bumpless: the command formed below with kp_new equals the one kp_old would give.
            self._I1 += (c[4] - kp1) * e1
            self._I2 += (c[5] - kp2) * e2
            self._I3 += (c[6] - kp3) * e3
            self._consts = (c[0], b1, b2, b3, kp1, kp2, kp3, k1, k2, k3, *c[10:])
        self._count += 1
        return self.update(e1, e2, e3, m1, m2, m3)
