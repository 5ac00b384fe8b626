"""Classical stability margins of a SISO loop transfer L (negative feedback u = -L applied to e), continuous or
discrete, computed from its frequency response.

Crossings are bracketed on a dense logarithmic frequency grid and then solved to machine precision with Brent's
method on the exact frequency response (state-space evaluation, no polynomial conversion), so a loop whose
margins are known in closed form is reproduced to ~1e-12 (tests/test_tuning.py):

* gain crossovers w_gc: |L(jw)| = 1; phase margin PM = min over them of 180 deg - |arg L| (arg in (-180, 180]:
  the smallest phase change, lag or lead, that puts L on -1; at a crossover in the usual lag region that is
  180 deg + arg L, at a low-frequency crossover of the arm's gravity-unstable plant, where the phase leads, it
  counts the lead the same way);
* phase crossovers w_pc: Im L = 0 with Re L < 0; gain margin GM = min 1/|L| over those with |L| < 1 (the factor by
  which the loop gain may grow), and the lower gain margin max 1/|L| over those with |L| > 1 (the factor it
  may shrink, for a conditionally stable loop such as the arm's, whose gravity makes the plant unstable);
* delay margin DM = min over gain crossovers of the lag (180 deg + arg L mod 360 deg) / w_gc (s; for a
  discrete loop also in steps, DM / h);
* sensitivity peak Ms = max |1 / (1 + L)| over the grid, refined by a bounded scalar search.

python-control's ``stability_margins`` agrees where it answers (tests/test_tuning.py), but its polynomial method
is wrong on these discrete loops, its ``frd`` method misses a phase crossover at the Nyquist frequency (the upper
gain margin of the light end), and it has neither the lower/upper split nor a delay margin (docs/tuning.md).

A discrete loop is evaluated at z = exp(j w h) for 0 < w < pi / h (the Nyquist frequency).  The margins only
mean robustness if the nominal closed loop is stable, which :class:`Margins` records separately (``stable``,
from the closed-loop eigenvalues, see :mod:`harness.tuning.loops`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

__all__ = [
    "VERDICT_GUARD",
    "FreqResp",
    "Margins",
    "default_grid",
    "margins",
    "meets",
    "ss_freqresp",
    "tf_freqresp",
]

FreqResp = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Margins:
    """Margins of one loop.  Infinite values mean no crossing (e.g. GM = inf: the phase never reaches -180 deg).

    ``gm`` (factor), ``pm`` (deg), ``dm`` (s), ``ms`` (factor; nan if not computed), ``wgc`` / ``wpc`` (rad/s) the
    crossover frequencies that set PM / GM (nan if none), ``gm_low`` the lower gain margin (0 if none), ``dt`` the
    sampling step (None: continuous), ``stable`` whether the nominal closed loop is stable (None: not known).
    """

    gm: float
    pm: float
    dm: float
    ms: float
    wgc: float
    wpc: float
    gm_low: float = 0.0
    dt: float | None = None
    stable: bool | None = None

    @property
    def gm_db(self) -> float:
        """Gain margin in dB."""
        return 20.0 * math.log10(self.gm) if self.gm > 0 else -math.inf

    @property
    def dm_steps(self) -> float:
        """Delay margin in communication steps (discrete loops; nan for continuous)."""
        return self.dm / self.dt if self.dt else math.nan

    def meets(self, pm: float = 60.0, gm_db: float = 10.0) -> bool:
        """True if stable (or not known) with phase margin >= ``pm`` deg and gain margin >= ``gm_db`` dB (also
        the lower gain margin, if any, at most -gm_db)."""
        low_ok = self.gm_low <= 10.0 ** (-gm_db / 20.0)
        return self.stable is not False and self.pm >= pm and self.gm_db >= gm_db and low_ok

    def with_stability(self, stable: bool) -> Margins:
        """A copy with ``stable`` set."""
        return Margins(self.gm, self.pm, self.dm, self.ms, self.wgc, self.wpc, self.gm_low, self.dt, stable)


def default_grid(dt: float | None, w_min: float = 1e-3, w_max: float = 1e7, n: int = 1500) -> np.ndarray:
    """A logarithmic frequency grid (rad/s); for a discrete loop it ends just below pi / dt."""
    if dt is not None:
        w_max = math.pi / dt * (1.0 - 1e-9)
    return np.logspace(math.log10(w_min), math.log10(w_max), n)


def _root(fun: Callable[[float], float], lo: float, hi: float) -> float:
    """The root of ``fun`` in the bracket [lo, hi], by Brent's method to machine precision."""
    return float(brentq(fun, lo, hi, xtol=1e-14 * lo, rtol=1e-15, maxiter=200))


def _roots(fun: Callable[[float], float], w: np.ndarray, values: np.ndarray) -> list[float]:
    """Sign changes of ``values`` on ``w`` refined with Brent's method on ``fun``."""
    out = []
    s = np.sign(values)
    for k in np.nonzero(s[:-1] * s[1:] < 0)[0]:
        out.append(_root(fun, w[k], w[k + 1]))
    for k in np.nonzero(values == 0.0)[0]:
        out.append(float(w[k]))
    return out


def margins(L: FreqResp, dt: float | None = None, w: np.ndarray | None = None, sensitivity: bool = True) -> Margins:
    """The margins of the loop whose frequency response is ``L`` (a vectorised function of w in rad/s).

    ``dt`` is the sampling step of a discrete loop (the grid then stops below the Nyquist frequency and the
    delay margin is also given in steps); ``w`` overrides the default grid (:func:`default_grid`; ``L`` is called
    with this very array, so it may recognise it); ``sensitivity`` False leaves out the sensitivity peak (Ms nan),
    a third of the work, for a pass/fail check on PM and GM (:meth:`Margins.meets`).
    """
    w = default_grid(dt) if w is None else np.asarray(w, dtype=float)
    Lw = L(w)

    def one(x: float) -> complex:
        return complex(L(np.array([x]))[0])

    # Gain crossovers: log|L| = 0.
    gc = _roots(lambda x: math.log(abs(one(x))), w, np.log(np.abs(Lw)))
    pm, dm, wgc = math.inf, math.inf, math.nan
    for x in gc:
        phase = math.degrees(np.angle(one(x)))  # in (-180, 180]
        # The smallest rotation, either way, that puts L(jw_gc) on -1; the delay margin needs the lag rotation.
        p = 180.0 - abs(phase)
        if p < pm:
            pm, wgc = p, x
        lag = (phase + 180.0) % 360.0
        dm = min(dm, math.radians(lag) / x)
    if not gc:
        pm = math.inf
    # Phase crossovers: Im L = 0 with Re L < 0; for a discrete loop L is real at the Nyquist frequency pi / h.
    pc = [x for x in _roots(lambda x: one(x).imag, w, Lw.imag) if one(x).real < 0.0]
    if dt is not None:
        w_nyq = math.pi / dt
        L_nyq = complex(L(np.array([w_nyq]))[0])
        if L_nyq.real < 0.0 and abs(L_nyq.imag) <= 1e-9 * abs(L_nyq):
            pc.append(w_nyq)
    gm, gm_low, wpc = math.inf, 0.0, math.nan
    for x in pc:
        mag = abs(one(x))
        if mag < 1.0 and 1.0 / mag < gm:
            gm, wpc = 1.0 / mag, x
        elif mag > 1.0:
            gm_low = max(gm_low, 1.0 / mag)
    if not sensitivity:
        return Margins(gm=gm, pm=pm, dm=dm, ms=math.nan, wgc=wgc, wpc=wpc, gm_low=gm_low, dt=dt)
    # Sensitivity peak (with the limit w -> inf of a continuous loop, or the Nyquist frequency of a discrete one).
    w_end = math.pi / dt if dt is not None else 1e12
    ms_end = float(abs(1.0 / (1.0 + one(w_end))))
    S = np.abs(1.0 / (1.0 + Lw))
    k = int(np.argmax(S))
    ms = float(S[k])
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, len(w) - 1)]
    if hi > lo:
        res = minimize_scalar(lambda x: -abs(1.0 / (1.0 + one(x))), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12 * hi})
        ms = max(ms, float(-res.fun))
    ms = max(ms, ms_end)
    return Margins(gm=gm, pm=pm, dm=dm, ms=ms, wgc=wgc, wpc=wpc, gm_low=gm_low, dt=dt)


VERDICT_GUARD = (0.1, 0.01)
"""What :func:`meets` adds, in deg of phase margin and dB of gain, to the spread of a bracket's two ends before it
takes the bracket's verdict from the grid alone (the ends are 1 % apart in frequency on the default grid)."""


def _decided(ends: tuple[float, float], target: float, guard: float) -> bool | None:
    """True / False if both ends of a bracket are clearly at or above / below ``target`` (by ``guard`` plus their
    own spread, which bounds what a smooth function does between them), None if the bracket must be solved."""
    lo, hi = min(ends), max(ends)
    room = guard + (hi - lo)
    if lo - room >= target:
        return True
    if hi + room < target:
        return False
    return None


def meets(L: FreqResp, dt: float | None, w: np.ndarray, pm: float, gm_db: float,
          guard: tuple[float, float] = VERDICT_GUARD) -> tuple[bool, bool]:
    """(PM >= ``pm`` deg, GM >= ``gm_db`` dB with the lower gain margin at most -``gm_db``): the verdict of
    :meth:`Margins.meets` on :func:`margins` (stability aside), for a pass/fail check that needs no figures.

    The same crossings on the same grid ``w``, but a crossing is solved exactly (Brent's method, as
    :func:`margins`) only where the grid cannot decide it: where the phase margin at its bracket's two ends, or
    the gain in dB, is not clearly on one side of the target (:func:`_decided`, :data:`VERDICT_GUARD`).  The
    tuner checks each candidate at every operating point, and almost every crossing is far from the target, so
    the root search, most of :func:`margins`' work, is mostly skipped.  tests/test_tuning.py holds the verdict
    equal to :func:`margins`' on real joint loops near and far from the targets."""
    Lw = L(w)
    phase_ok = gain_ok = True

    def one(x: float) -> complex:
        return complex(L(np.array([x]))[0])

    logmag = np.log(np.abs(Lw))
    s = np.sign(logmag)
    for k in np.nonzero(s[:-1] * s[1:] < 0)[0]:
        # The phase margin moves by at most the phase's turn between the ends (not their margins' difference:
        # L may pass -1 between two ends of equal margin).
        turn = abs(math.degrees(np.angle(Lw[k + 1] / Lw[k])))
        ends = (180.0 - abs(math.degrees(np.angle(Lw[k]))), 180.0 - abs(math.degrees(np.angle(Lw[k + 1]))))
        ok = _decided(ends, pm, guard[0] + turn)
        if ok is None:
            x = _root(lambda x: math.log(abs(one(x))), w[k], w[k + 1])
            ok = 180.0 - abs(math.degrees(np.angle(one(x)))) >= pm
        if not ok:
            phase_ok = False
            break
    for k in np.nonzero(logmag == 0.0)[0]:
        phase_ok = phase_ok and 180.0 - abs(math.degrees(np.angle(Lw[k]))) >= pm
    # A phase crossover (Im L = 0, Re L < 0) fails if its gain is within gm_db of 0 dB either way (an upper or a
    # lower gain margin short).
    gain_db = 20.0 * logmag / math.log(10.0)
    im = Lw.imag
    s = np.sign(im)
    for k in np.nonzero(s[:-1] * s[1:] < 0)[0]:
        positive = _decided((float(Lw.real[k]), float(Lw.real[k + 1])), 0.0, 0.0)
        ok = True if positive else None if positive is None else _gain_decided(gain_db[k], gain_db[k + 1], gm_db,
                                                                                guard[1])
        if ok is None:
            lx = one(_root(lambda x: one(x).imag, w[k], w[k + 1]))
            ok = lx.real >= 0.0 or _gain_passes(abs(lx), gm_db)
        if not ok:
            gain_ok = False
            break
    for k in np.nonzero(im == 0.0)[0]:
        gain_ok = gain_ok and (Lw.real[k] >= 0.0 or _gain_passes(abs(Lw[k]), gm_db))
    if dt is not None:
        w_nyq = math.pi / dt
        L_nyq = complex(L(np.array([w_nyq]))[0])
        if L_nyq.real < 0.0 and abs(L_nyq.imag) <= 1e-9 * abs(L_nyq):
            gain_ok = gain_ok and _gain_passes(abs(L_nyq), gm_db)
    return phase_ok, gain_ok


def _gain_decided(a: float, b: float, gm_db: float, guard: float) -> bool | None:
    """The verdict of a phase crossover whose bracket's ends have gains ``a`` and ``b`` dB: True if both are
    clearly at least ``gm_db`` below or above 0 dB on the same side, False if both are clearly within it, None if
    it must be solved (:func:`_decided`'s room)."""
    room = guard + abs(a - b)
    lo, hi = min(a, b), max(a, b)
    if hi + room <= -gm_db or lo - room >= gm_db:
        return True
    if lo - room > -gm_db and hi + room < gm_db:
        return False
    return None


def _gain_passes(mag: float, gm_db: float) -> bool:
    """A phase crossover of gain ``mag`` keeps the gain margins (:meth:`Margins.meets`): below 1 by at least
    ``gm_db`` (GM = 1 / mag), or above it by at least that (the lower gain margin 1 / mag)."""
    if mag < 1.0:
        return 20.0 * math.log10(1.0 / mag) >= gm_db
    if mag > 1.0:
        return 1.0 / mag <= 10.0 ** (-gm_db / 20.0)
    return True


def ss_freqresp(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float, dt: float | None = None) -> FreqResp:
    """The frequency response of a SISO state-space model (continuous at s = jw, discrete at z = e^{jwh})."""
    A = np.asarray(A, dtype=complex)
    b = np.asarray(B, dtype=complex).reshape(-1, 1)
    c = np.asarray(C, dtype=complex).reshape(-1)
    eye = np.eye(A.shape[0])
    # Modal form L = sum r_i / (s - lambda_i) + D when the eigenvectors are well conditioned (fast on a grid),
    # else one batched solve (s_k I - A) x_k = b over the grid.
    lam, V = np.linalg.eig(A)
    modal = bool(np.isfinite(V).all()) and np.linalg.cond(V) < 1e6
    if modal:
        r = (c @ V) * np.linalg.solve(V, b[:, 0])

    def resp(w: np.ndarray) -> np.ndarray:
        w = np.atleast_1d(np.asarray(w, dtype=float))
        s = np.exp(1j * w * dt) if dt is not None else 1j * w
        if modal:
            return (1.0 / (s[:, None] - lam[None, :])) @ r + D
        x = np.linalg.solve(s[:, None, None] * eye - A, np.broadcast_to(b, (len(s), *b.shape)))
        return x[:, :, 0] @ c + D

    return resp


def tf_freqresp(num: np.ndarray, den: np.ndarray, dt: float | None = None) -> FreqResp:
    """The frequency response of a SISO rational function num / den (coefficients, highest power first)."""

    def resp(w: np.ndarray) -> np.ndarray:
        w = np.atleast_1d(np.asarray(w, dtype=float))
        s = np.exp(1j * w * dt) if dt is not None else 1j * w
        return np.polyval(num, s) / np.polyval(den, s)

    return resp
