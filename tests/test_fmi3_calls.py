"""One test per row of docs/fmi3.md: bad FMI 3.0 calls to WallMo3 and to WallMo3s (the FMU without arrays).

Each bad call is made first in a forked child (the process must live), then here: the status is what FMI 3.0 asks,
a message naming the problem reached logMessage (category logStatusError for an error, whatever
fmi3SetDebugLogging says), and afterwards the instance is where the standard puts it: after fmi3Error progress and
fmi3Terminate are refused, getters answer and fmi3Reset makes it usable again; a rejected instantiation returns
NULL; a warning leaves the instance usable.  Every row runs on both FMUs ("arrays" and "scalar" in the test id),
but for the rows about arrays; a call names q, tau_cmd, ... by :meth:`Library.refs`, which gives the one array
reference on WallMo3 and the three element references on WallMo3s.
"""

from __future__ import annotations

import ctypes
import math
import os
from collections.abc import Callable
from ctypes import c_bool, c_char_p, c_double, c_size_t, c_void_p
from dataclasses import dataclass

import pytest
from fmi3_raw import ERROR, OK, VARIANTS, WARNING, Instance, Library, floats, fmu3_path, vrs


@pytest.fixture(scope="module")
def lib(request: pytest.FixtureRequest) -> Library:
    """The FMU of the variant the test is parametrised with (fmi3_raw.VARIANTS), unpacked once per module."""
    return Library(fmu3_path(request.param))


@dataclass
class Outcome:
    status: int | None  # None: an instantiation, judged by `instance`
    instance: Instance | None
    messages: list[str]
    after: str  # "error", "usable", "null"


Case = Callable[[Library], Outcome]
CASES: dict[str, tuple[Case, str]] = {}
ARRAYS_ONLY: set[str] = set()
"""The rows about arrays, which WallMo3s has not."""


def case(row: str, needle: str, arrays_only: bool = False) -> Callable[[Case], Case]:
    def register(f: Case) -> Case:
        CASES[row] = (f, needle)
        if arrays_only:
            ARRAYS_ONLY.add(row)
        return f

    return register


def _err(inst: Instance, status: int) -> Outcome:
    return Outcome(status, inst, inst.errors, "error")


def cs(lib: Library, stop: float | None = None) -> Instance:
    return Instance(lib, cs=True).initialized(stop)


def me(lib: Library) -> Instance:
    return Instance(lib, cs=False).initialized()


def _instantiate(lib: Library, **kw) -> Outcome:
    sink: list = []
    c, _cb = lib.instantiate_raw(kw.pop("cs", True), sink=sink, **kw)
    if c:
        lib.dll.fmi3FreeInstance(c)
    return Outcome(None, None, [m.text for m in sink], "null" if not c else "usable")


# ---------------------------------------------------------------- instantiation
@case("wrong instantiation token", "does not match this FMU's")
def _(lib):
    return _instantiate(lib, token=b"{00000000-0000-0000-0000-000000000000}")


@case("NULL instantiation token", "does not match")
def _(lib):
    return _instantiate(lib, token=b"", cs=False)


@case("empty instance name", "instanceName must be non-empty")
def _(lib):
    return _instantiate(lib, name=b"   ")


@case("NULL instance name", "instanceName must be non-empty")
def _(lib):
    return _instantiate(lib, name=None, cs=False)


@case("eventModeUsed with hasEventMode=false", "no Event Mode")
def _(lib):
    return _instantiate(lib, event_mode_used=True)


@case("required intermediate variables", "no intermediate update")
def _(lib):
    return _instantiate(lib, n_required=1)


@case("bad resource location (relative, no trailing separator)", "resourcePath")
def _(lib):
    out = _instantiate(lib, resource=b"not/absolute")
    out.after = "warning"
    return out


# ---------------------------------------------------------------- wrong state
@case("doStep in Instantiated", "not allowed in state Instantiated")
def _(lib):
    i = Instance(lib)
    return _err(i, i.step(0.0, 1e-3))


@case("doStep in Initialization Mode", "not allowed in state Initialization Mode")
def _(lib):
    i = Instance(lib)
    i.fmi3EnterInitializationMode(False, 0.0, 0.0, False, 0.0)
    return _err(i, i.step(0.0, 1e-3))


@case("doStep after Terminate", "not allowed in state Terminated")
def _(lib):
    i = cs(lib)
    i.fmi3Terminate()
    return _err(i, i.step(0.0, 1e-3))


@case("GetFloat64 in Instantiated", "not allowed in state Instantiated")
def _(lib):
    i = Instance(lib)
    out = (c_double * 3)()
    return _err(i, i.fmi3GetFloat64(*lib.refs("q"), out, 3))


@case("EnterInitializationMode twice", "not allowed in state")
def _(lib):
    i = Instance(lib)
    i.fmi3EnterInitializationMode(False, 0.0, 0.0, False, 0.0)
    return _err(i, i.fmi3EnterInitializationMode(False, 0.0, 0.0, False, 0.0))


@case("ExitInitializationMode before Enter", "not allowed in state Instantiated")
def _(lib):
    i = Instance(lib)
    return _err(i, i.fmi3ExitInitializationMode())


@case("Terminate in Instantiated", "not allowed in state Instantiated")
def _(lib):
    i = Instance(lib)
    return _err(i, i.fmi3Terminate())


@case("EnterEventMode / EnterStepMode in Co-Simulation (hasEventMode=false)", "not allowed in state Step Mode")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3EnterStepMode())


@case("ME function on a CS instance (SetTime)", "not a function of Co-Simulation")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3SetTime(0.0))


@case("CS function on an ME instance (DoStep)", "not a function of Model Exchange")
def _(lib):
    i = me(lib)
    return _err(i, i.step(0.0, 1e-3))


@case("UpdateDiscreteStates in Continuous-Time Mode", "not allowed in state Continuous-Time Mode")
def _(lib):
    i = me(lib)
    b = (c_bool * 5)()
    t = c_double()
    return _err(i, i.fmi3UpdateDiscreteStates(*(ctypes.byref(b, k) for k in range(5)), ctypes.byref(t)))


@case("SetContinuousStates in Event Mode", "not allowed in state Event Mode")
def _(lib):
    i = Instance(lib, cs=False)
    i.fmi3EnterInitializationMode(False, 0.0, 0.0, False, 0.0)
    i.fmi3ExitInitializationMode()
    return _err(i, i.fmi3SetContinuousStates(floats(*[0.0] * 6), 6))


@case("Configuration Mode (no structural parameters)", "not allowed in state")
def _(lib):
    i = Instance(lib)
    return _err(i, i.fmi3EnterConfigurationMode())


# ---------------------------------------------------------------- NULL pointers, unknown references, sizes
@case("NULL valueReferences with nValueReferences > 0", "is NULL")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3GetFloat64(None, 1, (c_double * 3)(), 3))


@case("NULL values", "is NULL")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3SetFloat64(*lib.refs("tau_cmd"), None, 3))


@case("NULL FMUState pointer", "FMUState is NULL")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3GetFMUState(None))


@case("NULL doStep output arguments", "output argument is NULL")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3DoStep(0.0, 1e-3, False, None, None, None, None))


@case("NULL categories with nCategories > 0", "categories is NULL")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3SetDebugLogging(True, 2, None))


@case("unknown log category", "unknown log category")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3SetDebugLogging(True, 1, (c_char_p * 1)(b"logNothing")))


@case("unknown value reference", "9999 is not the value reference of a Float64")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3GetFloat64(vrs(9999), 1, (c_double * 1)(), 1))


@case("value reference of an array element other than the first", "is not the value reference", arrays_only=True)
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3GetFloat64(vrs(lib.vr["q"] + 1), 1, (c_double * 1)(), 1))


@case("value reference of another type (Float64 to GetBoolean)", "not the value reference of a Boolean")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3GetBoolean(*lib.refs("q"), (c_bool * 3)(), 3))


@case("nValues not the size of the arrays", "stand for 3 values, not nValues = 2")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3GetFloat64(*lib.refs("q"), (c_double * 3)(), 2))


@case("a type the FMU has none of (GetInt32)", "the FMU has none")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3GetInt32(vrs(1), 1, (ctypes.c_int32 * 1)(), 1))


@case("wrong number of continuous states", "the FMU has 6, not 5")
def _(lib):
    i = me(lib)
    return _err(i, i.fmi3GetContinuousStateDerivatives((c_double * 6)(), 5))


@case("directional derivative with a parameter as known", "m1 is not an input or a state")
def _(lib):
    i = me(lib)
    return _err(
        i,
        i.fmi3GetDirectionalDerivative(
            *lib.refs("qdd"), vrs(lib.vr["m1"]), 1, floats(1.0), 1, (c_double * 3)(), 3
        ),
    )


@case("adjoint derivative with an input as unknown", "is not an output, a state or a derivative")
def _(lib):
    i = me(lib)
    return _err(
        i,
        i.fmi3GetAdjointDerivative(
            *lib.refs("tau_cmd"), *lib.refs("q"), floats(1, 1, 1), 3, (c_double * 3)(), 3
        ),
    )


# ---------------------------------------------------------------- NaN, Inf, absurd and fixed parameters
@case("NaN input", "tau_cmd[1] = nan is not a finite number")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3SetFloat64(*lib.refs("tau_cmd"), floats(math.nan, 0, 0), 3))


@case("Inf input", "tau_cmd[3] = inf is not a finite number")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3SetFloat64(*lib.refs("tau_cmd"), floats(0, 0, math.inf), 3))


@case("NaN continuous state", "is not a finite number")
def _(lib):
    i = me(lib)
    return _err(i, i.fmi3SetContinuousStates(floats(0, 0, 0, math.nan, 0, 0), 6))


@case("Inf time (SetTime)", "is not a finite number")
def _(lib):
    i = me(lib)
    return _err(i, i.fmi3SetTime(math.inf))


@case("NaN startTime", "startTime nan is not a finite number")
def _(lib):
    i = Instance(lib)
    return _err(i, i.fmi3EnterInitializationMode(False, 0.0, math.nan, False, 0.0))


@case("stopTime before startTime", "must be a number not before startTime")
def _(lib):
    i = Instance(lib)
    return _err(i, i.fmi3EnterInitializationMode(False, 0.0, 1.0, True, 0.5))


@case("absurd parameter: negative mass", "invalid parameter: m1")
def _(lib):
    i = Instance(lib)
    i.fmi3SetFloat64(vrs(lib.vr["m1"]), 1, floats(-1.0), 1)
    return _err(i, i.fmi3EnterInitializationMode(False, 0.0, 0.0, False, 0.0))


@case("absurd parameter: q_min >= q_max", "invalid parameter")
def _(lib):
    i = Instance(lib)
    i.fmi3SetFloat64(*lib.refs("q_min"), floats(2.0, 0.702, 0.0), 3)
    return _err(i, i.fmi3EnterInitializationMode(False, 0.0, 0.0, False, 0.0))


@case("absurd parameter: q_start outside [q_min, q_max]", "q_start[2] = 1.3 is outside [q_min[2], q_max[2]]")
def _(lib):
    i = Instance(lib)
    i.fmi3SetFloat64(*lib.refs("q_start"), floats(0.6, 1.3, 0.97), 3)
    return _err(i, i.fmi3EnterInitializationMode(False, 0.0, 0.0, False, 0.0))


@case("absurd parameter: h_int = 0", "invalid parameter: h_int")
def _(lib):
    i = Instance(lib)
    i.fmi3SetFloat64(vrs(lib.vr["h_int"]), 1, floats(0.0), 1)
    return _err(i, i.fmi3EnterInitializationMode(False, 0.0, 0.0, False, 0.0))


@case("non-tunable parameter set after initialisation", "m1 is a fixed parameter and cannot be set in state Step Mode")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3SetFloat64(vrs(lib.vr["m1"]), 1, floats(20.0), 1))


@case("setting an output", "q[1] is not an input or a parameter")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3SetFloat64(*lib.refs("q"), floats(0, 0, 0), 3))


# ---------------------------------------------------------------- doStep
@case("doStep with a negative step", "must be a positive number")
def _(lib):
    i = cs(lib)
    return _err(i, i.step(0.0, -1e-3))


@case("doStep with a zero step", "must be a positive number")
def _(lib):
    i = cs(lib)
    return _err(i, i.step(0.0, 0.0))


@case("doStep with a NaN step", "must be a positive number")
def _(lib):
    i = cs(lib)
    return _err(i, i.step(0.0, math.nan))


@case("doStep with a huge step (1e300)", "takes more than 1e+06 substeps")
def _(lib):
    i = cs(lib)
    return _err(i, i.step(0.0, 1e300))


@case("doStep with a communication point that goes backwards", "is not the FMU's time")
def _(lib):
    i = cs(lib)
    assert i.step(0.0, 1e-2) == OK
    return _err(i, i.step(0.0, 1e-2))


@case("doStep past the stop time", "goes past the stop time")
def _(lib):
    i = cs(lib, stop=0.01)
    return _err(i, i.step(0.0, 0.02))


@case("doStep of 1e4 s (1e8 substeps of h_int)", "a step of 10000 s takes more than 1e+06 substeps")
def _(lib):
    i = cs(lib)
    return _err(i, i.step(0.0, 1e4))


def _cs_from(lib: Library, start: float) -> Instance:
    i = Instance(lib)
    assert i.fmi3EnterInitializationMode(False, 0.0, start, False, 0.0) == OK
    assert i.fmi3ExitInitializationMode() == OK
    return i


@case("doStep one second backwards at t = 1.7e9", "currentCommunicationPoint 1699999999 is not the FMU's time")
def _(lib):
    i = _cs_from(lib, 1.7e9)
    assert i.step(1.7e9, 1e-3) == OK
    return _err(i, i.step(1.7e9 - 1.0, 1e-3))


@case("doStep that does not advance the time (1 s at t = 1e17)", "a step of 1 s does not advance the time 1e+17")
def _(lib):
    i = _cs_from(lib, 1e17)
    return _err(i, i.step(1e17, 1.0))


# ---------------------------------------------------------------- results that are not finite numbers
def _flung(lib: Library) -> Instance:
    """An ME instance whose joints move at 1e200 rad/s: finite states whose equations overflow."""
    i = me(lib)
    assert i.fmi3SetContinuousStates(floats(0.6, 0.9, 0.97, 1e200, 1e200, 1e200), 6) == OK
    return i


@case("derivatives that overflow (joints at 1e200 rad/s)", "fmi3GetContinuousStateDerivatives: qdd[1] = ")
def _(lib):
    i = _flung(lib)
    return _err(i, i.fmi3GetContinuousStateDerivatives((c_double * 6)(), 6))


@case("an output that overflows (joints at 1e200 rad/s)", "fmi3GetFloat64: qdd[1] = ")
def _(lib):
    i = _flung(lib)
    return _err(i, i.fmi3GetFloat64(*lib.refs("qdd"), (c_double * 3)(), 3))


@case("directional derivative that overflows (seed 1e308)", "fmi3GetDirectionalDerivative: qdd[1] = ")
def _(lib):
    i = me(lib)
    out = (c_double * 3)()
    return _err(i, i.fmi3GetDirectionalDerivative(*lib.refs("qdd"), *lib.refs("qd"), floats(0.0, 1e308, 0.0), 3,
                                                  out, 3))


@case("adjoint derivative that overflows (seeds 1e308)", "fmi3GetAdjointDerivative: q[1] = ")
def _(lib):
    i = me(lib)
    out = (c_double * 3)()
    return _err(i, i.fmi3GetAdjointDerivative(*lib.refs("qdd"), *lib.refs("q"), floats(1e308, 1e308, 1e308), 3,
                                              out, 3))


# ---------------------------------------------------------------- FMU state bytes
def _serialized(i: Instance) -> bytes:
    s = c_void_p()
    assert i.fmi3GetFMUState(ctypes.byref(s)) == OK
    n = c_size_t()
    i.fmi3SerializedFMUStateSize(s, ctypes.byref(n))
    buf = (ctypes.c_uint8 * n.value)()
    i.fmi3SerializeFMUState(s, buf, n.value)
    i.fmi3FreeFMUState(ctypes.byref(s))
    return bytes(buf)


def _deserialize(i: Instance, data: bytes) -> int:
    s = c_void_p()
    buf = (ctypes.c_uint8 * max(len(data), 1)).from_buffer_copy(data or b"\0")
    status = i.fmi3DeserializeFMUState(buf, len(data), ctypes.byref(s))
    if s.value:
        i.fmi3FreeFMUState(ctypes.byref(s))
    return status


@case("deserialize garbage bytes", "not an FMU state of this FMU")
def _(lib):
    i = cs(lib)
    return _err(i, _deserialize(i, os.urandom(len(_serialized(i)))))


@case("deserialize truncated bytes", "bytes given, an FMU state has")
def _(lib):
    i = cs(lib)
    return _err(i, _deserialize(i, _serialized(i)[:-9]))


@case("deserialize bytes with one flipped bit", "wrong header or checksum")
def _(lib):
    i = cs(lib)
    data = bytearray(_serialized(i))
    data[len(data) // 2] ^= 0x04
    return _err(i, _deserialize(i, bytes(data)))


@case("deserialize a Model Exchange state into a Co-Simulation instance", "of a Model Exchange instance")
def _(lib):
    m = me(lib)
    data = _serialized(m)
    m.free()
    i = cs(lib)
    return _err(i, _deserialize(i, data))


@case("serialize into a buffer too small", "is below the")
def _(lib):
    i = cs(lib)
    s = c_void_p()
    i.fmi3GetFMUState(ctypes.byref(s))
    buf = (ctypes.c_uint8 * 8)()
    status = i.fmi3SerializeFMUState(s, buf, 8)
    i.fmi3FreeFMUState(ctypes.byref(s))
    return _err(i, status)


@case("clock functions (the FMU has no clocks)", "has no clocks")
def _(lib):
    i = cs(lib)
    return _err(i, i.fmi3GetClock(vrs(1), 1, (c_bool * 1)()))


@pytest.mark.parametrize(
    ("lib", "row"),
    [(variant, row) for variant in VARIANTS for row in CASES if variant == "arrays" or row not in ARRAYS_ONLY],
    indirect=["lib"],
)
def test_bad_call(lib: Library, row: str) -> None:
    pid = os.fork()
    if pid == 0:  # the call in a child first: it must not take the process down
        code = 0
        try:
            CASES[row][0](lib)
        except BaseException:
            code = 3
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, f"the child died: {status}"

    f, needle = CASES[row]
    out = f(lib)
    assert any(needle in m for m in out.messages), out.messages
    if out.after == "null":
        return
    if out.after == "warning":
        return
    i = out.instance
    assert i is not None
    assert out.status == ERROR
    assert any(m.category == "logStatusError" for m in i.records)
    # In the error state: progress is refused, getters answer, fmi3Reset makes the instance usable again.
    assert i.fmi3Terminate() == ERROR
    if i.cs:
        assert i.step(0.0, 1e-3) == ERROR
    else:
        assert i.fmi3EnterContinuousTimeMode() == ERROR
    tau = (c_double * 3)()
    assert i.fmi3GetFloat64(*i.lib.refs("tau_cmd"), tau, 3) == OK
    assert i.fmi3Reset() == OK
    i.initialized()
    if i.cs:
        assert i.step(0.0, 1e-3) == OK
        fresh = cs(i.lib)
        assert fresh.step(0.0, 1e-3) == OK
        assert i.get("q", 3) == fresh.get("q", 3)
        fresh.free()
    else:
        assert i.fmi3GetContinuousStateDerivatives((c_double * 6)(), 6) == OK
    i.free()


def test_the_table_has_a_row_for_every_case() -> None:
    """docs/fmi3.md lists every case here (by its row text) and has at least 30 rows."""
    from pathlib import Path

    doc = (Path(__file__).parents[1] / "docs" / "fmi3.md").read_text()
    missing = [row for row in CASES if f"| {row} |" not in doc]
    assert not missing
    assert len(CASES) >= 30


@pytest.mark.parametrize("lib", VARIANTS, indirect=True)
def test_warning_resource_path_leaves_instance_usable(lib: Library) -> None:
    sink: list = []
    c, _cb = lib.instantiate_raw(True, resource=b"relative", sink=sink)
    assert c and sink[0].status == WARNING and sink[0].category == "logStatusWarning"
    lib.dll.fmi3FreeInstance(c)


@pytest.mark.parametrize("lib", VARIANTS, indirect=True)
def test_derivatives_of_more_values_than_the_fmu_has(lib: Library) -> None:
    """Knowns and unknowns may repeat, as many as the importer likes (FMI 2.0 takes any number too): 100 repeats
    of tau_cmd (300 values) give 100 times the derivative of one, seeds added up."""
    i = me(lib)
    n = 100
    (qdd, k), (tau, _) = lib.refs("qdd"), lib.refs("tau_cmd")
    one = (c_double * 3)()
    assert i.fmi3GetDirectionalDerivative(qdd, k, tau, k, floats(0.01, -0.02, 0.03), 3, one, 3) == OK
    many = (c_double * (3 * n))()
    assert i.fmi3GetDirectionalDerivative(vrs(*list(qdd) * n), k * n, vrs(*list(tau) * n), k * n,
                                          floats(*[0.01, -0.02, 0.03] * n), 3 * n, many, 3 * n) == OK, i.errors
    assert list(many) == pytest.approx([n * v for v in one] * n, rel=1e-12)
    adjoint = (c_double * (3 * n))()
    assert i.fmi3GetAdjointDerivative(vrs(*list(qdd) * n), k * n, vrs(*list(tau) * n), k * n,
                                      floats(*[1.0, 0.0, 0.0] * n), 3 * n, adjoint, 3 * n) == OK, i.errors
    assert all(math.isfinite(v) for v in adjoint)
    i.free()
