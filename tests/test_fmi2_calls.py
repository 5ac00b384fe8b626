"""The FMI 2.0 layer (fmu_src/fmi2.c) under bad calls, and the good calls the standard promises.

Every bad call is checked four ways:

1. its return status is fmi2Error (3), NULL for fmi2Instantiate, or what FMI 2.0 asks otherwise;
2. a message arrived through the environment's logger callback, in category logStatusError, naming the problem;
3. the process lives: the call is first made in a forked child, which must exit with the status rather than die
   of a signal, and only then in this process;
4. afterwards the instance is in the state FMI 2.0 section 2.1.3 asks after fmi2Error: progress (fmi2DoStep,
   fmi2EnterContinuousTimeMode, fmi2Terminate) is refused, getters still answer, and fmi2Reset makes it usable
   again (a fresh run then matches one on a new instance).

The seven places where the first build departed from the standard (a blank instance name, errors unlogged after
fmi2SetDebugLogging(false), a state of the other interface type accepted, the stop time lost by fmi2SetFMUstate, a
negative stop time unreachable, a state saved mid-parameter-change refused, fmi2SetBoolean in Continuous-Time
Mode) are fixed; their tests stay.
"""

from __future__ import annotations

import math
import os
import random
import struct
import sys
import traceback
from collections.abc import Callable, Iterator
from ctypes import byref, c_char, c_char_p, c_double, c_int, c_size_t, c_void_p, create_string_buffer
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmi2_raw as raw
import fmpy
import pytest
from fmpy import extract
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackLoggerTYPE
from fmpy.model_description import ModelDescription

Instance = raw.Instance
Library = raw.Library
OK, DISCARD, ERROR = raw.OK, raw.DISCARD, raw.ERROR
CS, ME = raw.CO_SIMULATION, raw.MODEL_EXCHANGE
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = (
    raw.DO_STEP_STATUS,
    raw.PENDING_STATUS,
    raw.LAST_SUCCESSFUL_TIME,
    raw.TERMINATED,
)
ints, reals, strings, vrs = raw.ints, raw.reals, raw.strings, raw.vrs
Message = raw.Message
make_callbacks = raw.make_callbacks

NX, NZ = 6, 12
"""Continuous states and event indicators of the arm."""
H = 0.01
"""Communication step of the tests (100 substeps of the default h_int)."""
UNKNOWN_VR = 9999
OUTPUTS = ("q[1]", "q[2]", "q[3]", "qd[1]", "qd[2]", "qd[3]", "tau[1]", "tau_hold[1]", "x", "y", "theta")
FLAGS = ("saturated[1]", "saturated[2]", "saturated[3]", "at_limit[1]", "at_limit[2]", "at_limit[3]")
HARD_PUSH = {"tau_cmd[1]": 5000.0, "tau_cmd[2]": -100.0, "tau_cmd[3]": 412.0}
"""A command that saturates joints 1 and 3 and drives joint 3 into its end stop within 0.3 s."""

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the crash check forks a child process")


# ---------------------------------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def lib(fmu_file: Path, model_description: ModelDescription, tmp_path_factory: pytest.TempPathFactory) -> Library:
    """The FMU's shared library, unpacked once for the module and loaded with ctypes."""
    unzipdir = Path(extract(str(fmu_file), unzipdir=str(tmp_path_factory.mktemp("wallmo-fmu"))))
    identifier = model_description.coSimulation.modelIdentifier
    so = unzipdir / "binaries" / fmpy.platform / (identifier + fmpy.sharedLibraryExtension)
    return Library(so, model_description)


@pytest.fixture
def new(lib: Library) -> Iterator[Callable[..., Instance]]:
    """A factory of instances brought to a state (see Instance.to), all freed at teardown."""
    made: list[Instance] = []

    def make(kind: int = CS, state: str = "instantiated", name: str = "wallmo", logging_on: bool = False) -> Instance:
        inst = lib.instance(kind, name, logging_on).to(state)
        made.append(inst)
        return inst

    yield make
    for inst in made:
        inst.free()


# ---------------------------------------------------------------------------------------------------- helpers


def in_child(call: Callable[[], int]) -> tuple[bool, int]:
    """Run ``call`` in a forked child: (True, its result) if the child returned, (False, signal) if it died."""
    pid = os.fork()
    if pid == 0:  # the child: never return into pytest
        code = 255
        try:
            code = int(call()) & 0xFF
        except BaseException:
            traceback.print_exc()
            sys.stderr.flush()
        finally:
            os._exit(code)
    _, wait_status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(wait_status):
        return False, os.WTERMSIG(wait_status)
    return True, os.WEXITSTATUS(wait_status)


def assert_survives(call: Callable[[], int], expected: int) -> None:
    """Criterion 3: the call returns ``expected`` in a child process instead of crashing it."""
    returned, code = in_child(call)
    assert returned, f"the call killed the process with signal {code}"
    assert code == expected, f"in a child process the call returned {code}, not {expected}"


def error_messages(messages: list[str]) -> list[str]:
    """The messages logged with status fmi2Error in category logStatusError."""
    return [m for m in messages if m.startswith("[Error] logStatusError: ")]


def assert_logged(messages: list[str], words: tuple[str, ...]) -> None:
    """Criterion 2: one error message holds every one of ``words``."""
    errors = error_messages(messages)
    assert errors, f"no error message reached the logger (got {messages})"
    assert any(all(w in m for w in words) for m in errors), f"no message names {words}: {errors}"


def bits(values: list[float]) -> bytes:
    """The values' IEEE 754 bits, for comparisons bit for bit."""
    return struct.pack(f"<{len(values)}d", *values)


def snapshot(inst: Instance) -> tuple[bytes, list[bool]]:
    """The outputs and flags of an instance."""
    status, values = inst.get_reals(OUTPUTS)
    assert status == OK, inst.log[-1:]
    status, flags = inst.get_booleans(FLAGS)
    assert status == OK, inst.log[-1:]
    return bits(values), flags


def run(inst: Instance, commands: list[dict[str, float]]) -> list[tuple[bytes, list[bool]]]:
    """One step of H per command from the instance's current point; the outputs after each."""
    trace = []
    for command in commands:
        assert inst.set_reals(command) == OK, inst.log[-1:]
        assert inst.step(H) == OK, inst.log[-1:]
        trace.append(snapshot(inst))
    return trace


COMMANDS = [HARD_PUSH] * 30 + [{"tau_cmd[1]": 0.0, "tau_cmd[2]": 50.0, "tau_cmd[3]": -300.0}] * 15
"""A run of 0.45 s: saturate joints 1 and 3 and push joint 3 into its end stop, then let go."""


def reference_run(new: Callable[..., Instance]) -> list[tuple[bytes, list[bool]]]:
    """The first five COMMANDS on a fresh Co-Simulation instance."""
    return run(new(CS, "initialized"), COMMANDS[:5])


def assert_error_state(inst: Instance, new: Callable[..., Instance]) -> None:
    """Criterion 4: after fmi2Error only getters, fmi2Reset, fmi2FreeInstance and fmi2SetFMUstate make sense.

    Progress is refused with a message, getters answer, and fmi2Reset brings the instance back to Instantiated
    from where a run matches one on a fresh instance.
    """
    if inst.kind == CS:
        r = inst.raw(lambda i: i.fmi2DoStep(i.time(), H, 1))
        assert r.status == ERROR
        assert_logged(r.messages, ("fmi2DoStep", "not allowed in state Error"))
    else:
        r = inst.raw(lambda i: i.fmi2EnterContinuousTimeMode())
        assert r.status == ERROR
        assert_logged(r.messages, ("fmi2EnterContinuousTimeMode", "not allowed in state Error"))
    r = inst.raw(lambda i: i.fmi2Terminate())
    assert r.status == ERROR, "fmi2Terminate must not be accepted after fmi2Error (FMI 2.0 section 2.1.6)"
    status, _ = inst.get_reals(["q[1]", "time"])
    assert status == OK, f"getters must still answer in the error state (diagnostics): {inst.log[-1:]}"

    assert inst.fmi2Reset() == OK, inst.log[-1:]
    inst.to("initialized")
    if inst.kind == CS:
        assert run(inst, COMMANDS[:5]) == reference_run(new)
    else:
        x = (c_double * NX)()
        assert inst.fmi2GetDerivatives(x, NX) == OK, inst.log[-1:]
        fresh = new(ME, "initialized")
        y = (c_double * NX)()
        assert fresh.fmi2GetDerivatives(y, NX) == OK
        assert bits(list(x)) == bits(list(y))
        assert inst.new_discrete_states()[0] == OK
        assert inst.fmi2EnterContinuousTimeMode() == OK


# ---------------------------------------------------------------------------------------------------- the bad calls


Call = Callable[[Instance], int]


@dataclass(frozen=True)
class Bad:
    """A bad call: made on a ``kind`` instance brought to ``state``; returns ``status`` and logs ``words``."""

    id: str
    kind: int
    state: str
    call: Call
    words: tuple[str, ...]
    status: int = ERROR
    marks: tuple[Any, ...] = field(default=())


def step(h: float, offset: float = 0.0) -> Call:
    """fmi2DoStep over h from the FMU's time plus offset."""
    return lambda i: i.fmi2DoStep(i.time() + offset, h, 1)


def get_real(name: str) -> Call:
    """fmi2GetReal of one variable by name."""
    return lambda i: i.get_reals([name])[0]


def set_real(name: str, value: float) -> Call:
    """fmi2SetReal of one variable by name."""
    return lambda i: i.set_reals({name: value})


def stepped(call: Call) -> Call:
    """``call`` after one good step (so that the time is not the start time)."""

    def do(i: Instance) -> int:
        assert i.step(H) == OK
        return call(i)

    return do


def with_stop_time(stop: float, h: float, start: float = 0.0) -> Call:
    """Set up with a stop time, initialise, then step over h from the start."""

    def do(i: Instance) -> int:
        assert i.fmi2SetupExperiment(0, 0.0, start, 1, stop) == OK
        assert i.fmi2EnterInitializationMode() == OK
        assert i.fmi2ExitInitializationMode() == OK
        return i.fmi2DoStep(start, h, 1)

    return do


def from_start(start: float, call: Call) -> Call:
    """Set up with a start time, initialise, then ``call``."""

    def do(i: Instance) -> int:
        assert i.fmi2SetupExperiment(0, 0.0, start, 0, 0.0) == OK
        assert i.fmi2EnterInitializationMode() == OK
        assert i.fmi2ExitInitializationMode() == OK
        return call(i)

    return do


def with_parameters(parameters: dict[str, float], call: Call) -> Call:
    """Initialise with these parameters, then ``call``."""

    def do(i: Instance) -> int:
        i.initialize(parameters=parameters)
        return call(i)

    return do


def flung(call: Call) -> Call:
    """``call`` after joints moving at 1e200 rad/s (finite states whose equations overflow)."""

    def do(i: Instance) -> int:
        assert i.fmi2SetContinuousStates(reals(0.6, 0.9, 0.97, 1e200, 1e200, 1e200), NX) == OK
        return call(i)

    return do


def diverging(i: Instance) -> int:
    """Initialise with an internal step far too coarse for the end stops, push into them and step on until the
    FMU gives up."""
    i.initialize(parameters={"h_int": 0.05})
    assert i.set_reals(HARD_PUSH) == OK
    status = OK
    for _ in range(40):
        status = i.step(0.05)
        if status != OK:
            break
    return status


def directional(known: str | int, seed: float, unknown: str | int = "qdd[1]") -> Call:
    """fmi2GetDirectionalDerivative of one unknown for one seeded known (names or raw value references)."""

    def do(i: Instance) -> int:
        k = i.lib.vr[known] if isinstance(known, str) else known
        u = i.lib.vr[unknown] if isinstance(unknown, str) else unknown
        out = reals(0.0)
        return i.fmi2GetDirectionalDerivative(vrs(u), 1, vrs(k), 1, reals(seed), out)

    return do


def set_states(values: list[float]) -> Call:
    """fmi2SetContinuousStates with these values."""
    return lambda i: i.fmi2SetContinuousStates(reals(*values), len(values))


def serialized(i: Instance) -> bytes:
    """The serialised FMU state of an instance at its current point."""
    status, state = i.get_state()
    assert status == OK
    data = i.serialize(state)
    assert i.free_state(state) == OK
    return data


def deserialize(make_bytes: Callable[[bytes], bytes]) -> Call:
    """fmi2DeSerializeFMUstate of bytes made from a good serialised state of the instance."""

    def do(i: Instance) -> int:
        status, state = i.deserialize(make_bytes(serialized(i)))
        if state:
            i.free_state(state)
        return status

    return do


def flip(data: bytes, at: int) -> bytes:
    """``data`` with one byte inverted."""
    return data[:at] + bytes([data[at] ^ 0xFF]) + data[at + 1 :]


def set_state_from_bytes(make_bytes: Callable[[bytes], bytes]) -> Call:
    """fmi2SetFMUstate with a pointer to bytes that are not a state the FMU handed out."""

    def do(i: Instance) -> int:
        data = make_bytes(serialized(i))
        buf = create_string_buffer(data, len(data))
        return i.fmi2SetFMUstate(buf)

    return do


def state_from_other_kind(i: Instance) -> int:
    """A state serialised by an instance of the other type (ME into CS or back): fmi2DeSerializeFMUstate
    refuses it already (the type is part of the state), else fmi2SetFMUstate must."""
    other = i.lib.instance(ME if i.kind == CS else CS).to("initialized")
    try:
        data = serialized(other)
    finally:
        other.free()
    status, state = i.deserialize(data)
    if status != OK:
        return status
    try:
        return i.fmi2SetFMUstate(state)
    finally:
        i.free_state(state)


def state_with_parameters_in_progress(i: Instance) -> int:
    """Get the state in Instantiated while q_min[1] has been raised but q_max[1] not yet, then set it back."""
    assert i.set_reals({"q_min[1]": 2.0}) == OK  # q_max[1] = 3.0 would follow
    status, state = i.get_state()
    assert status == OK
    try:
        return i.fmi2SetFMUstate(state)
    finally:
        i.free_state(state)


def stop_time_after_restore(i: Instance) -> int:
    """Save the state of a run with stopTime 0.05, reset, restore it: a step past 0.05 must be refused."""
    assert i.fmi2SetupExperiment(0, 0.0, 0.0, 1, 0.05) == OK
    assert i.fmi2EnterInitializationMode() == OK
    assert i.fmi2ExitInitializationMode() == OK
    status, state = i.get_state()
    assert status == OK
    try:
        assert i.fmi2Reset() == OK
        assert i.fmi2SetFMUstate(state) == OK
        return i.fmi2DoStep(0.0, 0.1, 1)
    finally:
        i.free_state(state)


def logging_off_then(call: Call) -> Call:
    """fmi2SetDebugLogging(loggingOn=false, nCategories=0) first, as FMI.jl and other importers do."""

    def do(i: Instance) -> int:
        assert i.fmi2SetDebugLogging(0, 0, None) == OK
        return call(i)

    return do


def null_array(fname: str, which: str, n: int = 1) -> Call:
    """A get/set function with one of vr and value NULL and nvr = n."""

    def do(i: Instance) -> int:
        vr = vrs(*[i.lib.vr["q[1]"]] * n)
        value = (c_double * n)() if "Real" in fname else (c_int * n)()
        args = (None, n, value) if which == "vr" else (vr, n, None)
        return getattr(i, fname)(*args)

    return do


def none_of_kind(fname: str) -> Call:
    """A get/set of a type the FMU has no variable of (Integer, String), with value reference 0."""

    def do(i: Instance) -> int:
        value = strings("") if "String" in fname else ints(0)
        return getattr(i, fname)(vrs(0), 1, value)

    return do


def event_info_null(i: Instance) -> int:
    """fmi2NewDiscreteStates(NULL)."""
    return i.fmi2NewDiscreteStates(None)


def completed_step_null(i: Instance) -> int:
    """fmi2CompletedIntegratorStep with NULL for both of its results."""
    return i.fmi2CompletedIntegratorStep(1, None, None)


def serialize_into(size_delta: int) -> Call:
    """fmi2SerializeFMUstate into a buffer size_delta bytes off the size the FMU asks for."""

    def do(i: Instance) -> int:
        _, state = i.get_state()
        size = c_size_t()
        assert i.fmi2SerializedFMUstateSize(state, byref(size)) == OK
        buf = (c_char * (size.value + size_delta))()
        try:
            return i.fmi2SerializeFMUstate(state, buf, size.value + size_delta)
        finally:
            i.free_state(state)

    return do


def state_call(fname: str) -> Call:
    """An FMU-state function with NULL where its state or buffer goes."""

    def do(i: Instance) -> int:
        _, state = i.get_state()
        try:
            if fname == "size":
                return i.fmi2SerializedFMUstateSize(state, None)
            if fname == "size-of-null":
                return i.fmi2SerializedFMUstateSize(None, byref(c_size_t()))
            if fname == "serialize":
                return i.fmi2SerializeFMUstate(state, None, 4096)
            if fname == "deserialize-bytes":
                return i.fmi2DeSerializeFMUstate(None, 16, byref(c_void_p()))
            if fname == "deserialize-out":
                data = serialized(i)
                return i.fmi2DeSerializeFMUstate(create_string_buffer(data, len(data)), len(data), None)
            raise ValueError(fname)
        finally:
            i.free_state(state)

    return do


def debug_logging(*categories: str | None) -> Call:
    """fmi2SetDebugLogging(true) with the given categories (None for a NULL entry)."""

    def do(i: Instance) -> int:
        arr = (c_char_p * len(categories))(*[c.encode() if c else None for c in categories])
        return i.fmi2SetDebugLogging(1, len(categories), arr)

    return do


def me_array(fname: str, n: int, null: bool = False) -> Call:
    """An ME array function with an array of n (or NULL)."""

    def do(i: Instance) -> int:
        arr = None if null else (c_double * max(n, 1))(*([0.5] * max(n, 1)))
        return getattr(i, fname)(arr, n)

    return do


def interpolation(fname: str) -> Call:
    """fmi2SetRealInputDerivatives / fmi2GetRealOutputDerivatives of one variable (first order)."""

    def do(i: Instance) -> int:
        name = "tau_cmd[1]" if fname == "fmi2SetRealInputDerivatives" else "q[1]"
        return getattr(i, fname)(vrs(i.lib.vr[name]), 1, ints(1), reals(1.0))

    return do


def status_query(fname: str, kind: int, null: bool = False) -> Call:
    """fmi2GetXxxStatus of one kind into a value (or NULL)."""

    def do(i: Instance) -> int:
        cell = {"fmi2GetRealStatus": c_double, "fmi2GetStringStatus": c_void_p}.get(fname, c_int)()
        return getattr(i, fname)(kind, None if null else byref(cell))

    return do


# fmt: off
WRONG_STATE = [
    Bad("doStep-in-Instantiated", CS, "instantiated", lambda i: i.fmi2DoStep(0.0, H, 1),
        ("fmi2DoStep", "not allowed in state Instantiated")),
    Bad("doStep-in-InitializationMode", CS, "initialization", lambda i: i.fmi2DoStep(0.0, H, 1),
        ("fmi2DoStep", "not allowed in state Initialization Mode")),
    Bad("doStep-after-Terminate", CS, "terminated", step(H), ("fmi2DoStep", "not allowed in state Terminated")),
    Bad("getReal-in-Instantiated", CS, "instantiated", get_real("q[1]"),
        ("fmi2GetReal", "not allowed in state Instantiated")),
    Bad("getBoolean-in-Instantiated", CS, "instantiated", lambda i: i.get_booleans(["saturated[1]"])[0],
        ("fmi2GetBoolean", "not allowed in state Instantiated")),
    Bad("getDirectionalDerivative-in-Instantiated", CS, "instantiated", directional("tau_cmd[1]", 1.0),
        ("fmi2GetDirectionalDerivative", "not allowed in state Instantiated")),
    Bad("enterInitializationMode-twice", CS, "initialization", lambda i: i.fmi2EnterInitializationMode(),
        ("fmi2EnterInitializationMode", "not allowed in state Initialization Mode")),
    Bad("exitInitializationMode-twice-CS", CS, "initialized", lambda i: i.fmi2ExitInitializationMode(),
        ("fmi2ExitInitializationMode", "not allowed in state Step Complete")),
    Bad("exitInitializationMode-twice-ME", ME, "initialized", lambda i: i.fmi2ExitInitializationMode(),
        ("fmi2ExitInitializationMode", "not allowed in state Event Mode")),
    Bad("exitInitializationMode-before-enter", CS, "instantiated", lambda i: i.fmi2ExitInitializationMode(),
        ("fmi2ExitInitializationMode", "not allowed in state Instantiated")),
    Bad("setupExperiment-after-init", CS, "initialized", lambda i: i.fmi2SetupExperiment(0, 0.0, 0.0, 0, 0.0),
        ("fmi2SetupExperiment", "not allowed in state Step Complete")),
    Bad("setupExperiment-in-InitializationMode", CS, "initialization",
        lambda i: i.fmi2SetupExperiment(0, 0.0, 0.0, 0, 0.0),
        ("fmi2SetupExperiment", "not allowed in state Initialization Mode")),
    Bad("terminate-in-Instantiated", CS, "instantiated", lambda i: i.fmi2Terminate(),
        ("fmi2Terminate", "not allowed in state Instantiated")),
    Bad("terminate-twice", CS, "terminated", lambda i: i.fmi2Terminate(),
        ("fmi2Terminate", "not allowed in state Terminated")),
    Bad("setReal-input-after-Terminate", CS, "terminated", set_real("tau_cmd[1]", 1.0),
        ("fmi2SetReal", "not allowed in state Terminated")),
    Bad("cancelStep-without-pending-step", CS, "initialized", lambda i: i.fmi2CancelStep(),
        ("fmi2CancelStep", "not allowed in state Step Complete")),
    Bad("getRealStatus-in-Instantiated", CS, "instantiated", status_query("fmi2GetRealStatus", LAST_SUCCESSFUL_TIME),
        ("fmi2GetRealStatus", "not allowed in state Instantiated")),
    Bad("setRealInputDerivatives-after-Terminate", CS, "terminated",
        lambda i: i.fmi2SetRealInputDerivatives(None, 0, None, None),
        ("fmi2SetRealInputDerivatives", "not allowed in state Terminated")),
    # Model Exchange functions on a Co-Simulation instance
    *(
        Bad(f"{name}-on-CS", CS, "initialized", call, (name, "not a function of Co-Simulation"))
        for name, call in [
            ("fmi2GetDerivatives", me_array("fmi2GetDerivatives", NX)),
            ("fmi2GetEventIndicators", me_array("fmi2GetEventIndicators", NZ)),
            ("fmi2GetContinuousStates", me_array("fmi2GetContinuousStates", NX)),
            ("fmi2GetNominalsOfContinuousStates", me_array("fmi2GetNominalsOfContinuousStates", NX)),
            ("fmi2SetContinuousStates", me_array("fmi2SetContinuousStates", NX)),
            ("fmi2SetTime", lambda i: i.fmi2SetTime(0.5)),
            ("fmi2EnterEventMode", lambda i: i.fmi2EnterEventMode()),
            ("fmi2EnterContinuousTimeMode", lambda i: i.fmi2EnterContinuousTimeMode()),
            ("fmi2NewDiscreteStates", lambda i: i.new_discrete_states()[0]),
            ("fmi2CompletedIntegratorStep",
             lambda i: i.fmi2CompletedIntegratorStep(1, byref(c_int()), byref(c_int()))),
        ]
    ),
    # Co-Simulation functions on a Model Exchange instance
    *(
        Bad(f"{name}-on-ME", ME, "initialized", call, (name, "not a function of Model Exchange"))
        for name, call in [
            ("fmi2DoStep", lambda i: i.fmi2DoStep(0.0, H, 1)),
            ("fmi2CancelStep", lambda i: i.fmi2CancelStep()),
            ("fmi2GetStatus", status_query("fmi2GetStatus", DO_STEP_STATUS)),
            ("fmi2GetRealStatus", status_query("fmi2GetRealStatus", LAST_SUCCESSFUL_TIME)),
            ("fmi2GetBooleanStatus", status_query("fmi2GetBooleanStatus", TERMINATED)),
            ("fmi2SetRealInputDerivatives", lambda i: i.fmi2SetRealInputDerivatives(None, 0, None, None)),
            ("fmi2GetRealOutputDerivatives", lambda i: i.fmi2GetRealOutputDerivatives(None, 0, None, None)),
        ]
    ),
    # Model Exchange functions in the wrong mode
    Bad("getDerivatives-in-Instantiated", ME, "instantiated", me_array("fmi2GetDerivatives", NX),
        ("fmi2GetDerivatives", "not allowed in state Instantiated")),
    Bad("getEventIndicators-in-Instantiated", ME, "instantiated", me_array("fmi2GetEventIndicators", NZ),
        ("fmi2GetEventIndicators", "not allowed in state Instantiated")),
    Bad("newDiscreteStates-in-ContinuousTimeMode", ME, "continuous", lambda i: i.new_discrete_states()[0],
        ("fmi2NewDiscreteStates", "not allowed in state Continuous-Time Mode")),
    Bad("newDiscreteStates-in-InitializationMode", ME, "initialization", lambda i: i.new_discrete_states()[0],
        ("fmi2NewDiscreteStates", "not allowed in state Initialization Mode")),
    Bad("enterContinuousTimeMode-twice", ME, "continuous", lambda i: i.fmi2EnterContinuousTimeMode(),
        ("fmi2EnterContinuousTimeMode", "not allowed in state Continuous-Time Mode")),
    Bad("enterEventMode-in-InitializationMode", ME, "initialization", lambda i: i.fmi2EnterEventMode(),
        ("fmi2EnterEventMode", "not allowed in state Initialization Mode")),
    Bad("completedIntegratorStep-in-EventMode", ME, "initialized",
        lambda i: i.fmi2CompletedIntegratorStep(1, byref(c_int()), byref(c_int())),
        ("fmi2CompletedIntegratorStep", "not allowed in state Event Mode")),
    Bad("setContinuousStates-in-EventMode", ME, "initialized", me_array("fmi2SetContinuousStates", NX),
        ("fmi2SetContinuousStates", "not allowed in state Event Mode")),
    Bad("setTime-in-Instantiated", ME, "instantiated", lambda i: i.fmi2SetTime(0.5),
        ("fmi2SetTime", "not allowed in state Instantiated")),
    Bad("setTime-in-InitializationMode", ME, "initialization", lambda i: i.fmi2SetTime(0.5),
        ("fmi2SetTime", "not allowed in state Initialization Mode")),
    Bad("terminate-in-InitializationMode-ME", ME, "initialization", lambda i: i.fmi2Terminate(),
        ("fmi2Terminate", "not allowed in state Initialization Mode")),
    Bad("setBoolean-in-ContinuousTimeMode", ME, "continuous", lambda i: i.fmi2SetBoolean(None, 0, None),
        ("fmi2SetBoolean", "Continuous-Time Mode")),
]

NULL_POINTERS = [
    *(
        Bad(f"{fname}-NULL-{which}", kind, state, null_array(fname, which), (fname, "is NULL with nvr = 1"))
        for fname, kind, state in [
            ("fmi2GetReal", CS, "initialized"),
            ("fmi2SetReal", CS, "initialized"),
            ("fmi2GetBoolean", ME, "initialized"),
            ("fmi2SetBoolean", CS, "initialized"),
            ("fmi2GetInteger", CS, "initialized"),
            ("fmi2SetInteger", CS, "instantiated"),
            ("fmi2GetString", CS, "initialized"),
            ("fmi2SetString", CS, "instantiated"),
        ]
        for which in ("vr", "value")
    ),
    Bad("newDiscreteStates-NULL-eventInfo", ME, "initialized", event_info_null,
        ("fmi2NewDiscreteStates", "eventInfo is NULL")),
    Bad("completedIntegratorStep-NULL-flags", ME, "continuous", completed_step_null,
        ("fmi2CompletedIntegratorStep", "is NULL")),
    *(
        Bad(f"{fname}-NULL-array", ME, "continuous", me_array(fname, n, null=True), (fname, "the array is NULL"))
        for fname, n in [
            ("fmi2GetDerivatives", NX),
            ("fmi2GetEventIndicators", NZ),
            ("fmi2GetContinuousStates", NX),
            ("fmi2SetContinuousStates", NX),
            ("fmi2GetNominalsOfContinuousStates", NX),
        ]
    ),
    Bad("getFMUstate-NULL", CS, "initialized", lambda i: i.fmi2GetFMUstate(None),
        ("fmi2GetFMUstate", "FMUstate is NULL")),
    Bad("setFMUstate-NULL", CS, "initialized", lambda i: i.fmi2SetFMUstate(None),
        ("fmi2SetFMUstate", "FMUstate is NULL")),
    Bad("serializedFMUstateSize-NULL-size", CS, "initialized", state_call("size"),
        ("fmi2SerializedFMUstateSize", "is NULL")),
    Bad("serializedFMUstateSize-NULL-state", CS, "initialized", state_call("size-of-null"),
        ("fmi2SerializedFMUstateSize", "is NULL")),
    Bad("serializeFMUstate-NULL-buffer", CS, "initialized", state_call("serialize"),
        ("fmi2SerializeFMUstate", "is NULL")),
    Bad("deSerializeFMUstate-NULL-bytes", CS, "initialized", state_call("deserialize-bytes"),
        ("fmi2DeSerializeFMUstate", "is NULL")),
    Bad("deSerializeFMUstate-NULL-FMUstate", CS, "initialized", state_call("deserialize-out"),
        ("fmi2DeSerializeFMUstate", "is NULL")),
    Bad("getDirectionalDerivative-NULL-seeds", CS, "initialized",
        lambda i: i.fmi2GetDirectionalDerivative(vrs(i.lib.vr["q[1]"]), 1, vrs(i.lib.vr["tau_cmd[1]"]), 1, None,
                                                 reals(0.0)),
        ("fmi2GetDirectionalDerivative", "is NULL")),
    Bad("getDirectionalDerivative-NULL-result", ME, "initialized",
        lambda i: i.fmi2GetDirectionalDerivative(vrs(i.lib.vr["qdd[1]"]), 1, vrs(i.lib.vr["q[2]"]), 1, reals(1.0),
                                                 None),
        ("fmi2GetDirectionalDerivative", "is NULL")),
    Bad("setDebugLogging-NULL-categories", CS, "instantiated", lambda i: i.fmi2SetDebugLogging(1, 2, None),
        ("fmi2SetDebugLogging", "categories is NULL but nCategories = 2")),
    Bad("setDebugLogging-NULL-category", CS, "instantiated", debug_logging("logEvents", None),
        ("fmi2SetDebugLogging", "category 1 is NULL")),
    Bad("getRealStatus-NULL-value", CS, "initialized", status_query("fmi2GetRealStatus", LAST_SUCCESSFUL_TIME, True),
        ("fmi2GetRealStatus", "value is NULL")),
    Bad("getBooleanStatus-NULL-value", CS, "initialized", status_query("fmi2GetBooleanStatus", TERMINATED, True),
        ("fmi2GetBooleanStatus", "value is NULL")),
]

UNKNOWN_REFERENCES = [
    Bad("getReal-unknown-vr", CS, "initialized", lambda i: i.fmi2GetReal(vrs(UNKNOWN_VR), 1, reals(0.0)),
        ("fmi2GetReal", f"{UNKNOWN_VR} is not the value reference of a Real")),
    Bad("getReal-of-a-Boolean", CS, "initialized",
        lambda i: i.fmi2GetReal(vrs(i.lib.vr["saturated[1]"]), 1, reals(0.0)),
        ("fmi2GetReal", "is not the value reference of a Real")),
    Bad("setReal-unknown-vr", CS, "initialized", lambda i: i.fmi2SetReal(vrs(UNKNOWN_VR), 1, reals(0.0)),
        ("fmi2SetReal", f"{UNKNOWN_VR} is not the value reference of a Real")),
    Bad("setReal-unknown-vr-among-good", CS, "initialized",
        lambda i: i.fmi2SetReal(vrs(i.lib.vr["tau_cmd[1]"], UNKNOWN_VR), 2, reals(1.0, 2.0)),
        ("fmi2SetReal", f"{UNKNOWN_VR} is not the value reference of a Real")),
    Bad("getBoolean-unknown-vr", CS, "initialized", lambda i: i.fmi2GetBoolean(vrs(UNKNOWN_VR), 1, ints(0)),
        ("fmi2GetBoolean", f"{UNKNOWN_VR} is not the value reference of a Boolean")),
    Bad("getBoolean-of-a-Real", ME, "initialized", lambda i: i.fmi2GetBoolean(vrs(i.lib.vr["q[1]"]), 1, ints(0)),
        ("fmi2GetBoolean", "is not the value reference of a Boolean")),
    Bad("setBoolean-unknown-vr", CS, "initialized", lambda i: i.fmi2SetBoolean(vrs(UNKNOWN_VR), 1, ints(1)),
        ("fmi2SetBoolean", f"{UNKNOWN_VR} is not the value reference of a Boolean")),
    *(
        Bad(f"{fname}-none-exist", CS, state, none_of_kind(fname),
            (fname, "0 is not the value reference of a"))
        for fname, state in [
            ("fmi2GetInteger", "initialized"),
            ("fmi2SetInteger", "initialized"),
            ("fmi2GetString", "initialized"),
            ("fmi2SetString", "instantiated"),
        ]
    ),
    Bad("directionalDerivative-known-is-a-parameter", CS, "initialized", directional("m1", 1.0),
        ("fmi2GetDirectionalDerivative", "is not an input or a state")),
    Bad("directionalDerivative-known-unknown-vr", CS, "initialized", directional(UNKNOWN_VR, 1.0),
        ("fmi2GetDirectionalDerivative", f"{UNKNOWN_VR} is not an input or a state")),
    Bad("directionalDerivative-unknown-is-an-input", ME, "initialized",
        directional("q[1]", 1.0, unknown="tau_cmd[1]"),
        ("fmi2GetDirectionalDerivative", "is not an output, a state or a derivative")),
    Bad("directionalDerivative-unknown-unknown-vr", ME, "initialized", directional("q[1]", 1.0, unknown=UNKNOWN_VR),
        ("fmi2GetDirectionalDerivative", f"{UNKNOWN_VR} is not an output")),
]

NAN_INF = [
    *(
        Bad(f"setReal-tau_cmd-{label}", CS, "initialized", set_real("tau_cmd[1]", value),
            ("fmi2SetReal", "tau_cmd[1]", "is not a finite number"))
        for label, value in [("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf)]
    ),
    Bad("setReal-tau_cmd-nan-ME", ME, "continuous", set_real("tau_cmd[2]", math.nan),
        ("fmi2SetReal", "tau_cmd[2]", "is not a finite number")),
    Bad("setReal-parameter-nan", CS, "instantiated", set_real("m_payload", math.nan),
        ("fmi2SetReal", "m_payload", "is not a finite number")),
    Bad("setContinuousStates-nan", ME, "continuous", set_states([0.6, 0.9, math.nan, 0.0, 0.0, 0.0]),
        ("fmi2SetContinuousStates", "x[2]", "is not a finite number")),
    Bad("setContinuousStates-inf", ME, "continuous", set_states([0.6, 0.9, 0.97, 0.0, math.inf, 0.0]),
        ("fmi2SetContinuousStates", "x[4]", "is not a finite number")),
    Bad("setTime-nan", ME, "initialized", lambda i: i.fmi2SetTime(math.nan),
        ("fmi2SetTime", "is not a finite number")),
    Bad("setTime-inf", ME, "continuous", lambda i: i.fmi2SetTime(math.inf),
        ("fmi2SetTime", "is not a finite number")),
    Bad("directionalDerivative-seed-nan", CS, "initialized", directional("tau_cmd[1]", math.nan),
        ("fmi2GetDirectionalDerivative", "seed", "tau_cmd[1]", "is not a finite number")),
    Bad("directionalDerivative-seed-inf", ME, "continuous", directional("qd[2]", math.inf),
        ("fmi2GetDirectionalDerivative", "seed", "qd[2]", "is not a finite number")),
    Bad("getDerivatives-overflow", ME, "continuous", flung(lambda i: i.fmi2GetDerivatives((c_double * NX)(), NX)),
        ("fmi2GetDerivatives", "qdd[1] = ", "is not a finite number")),
    Bad("getReal-output-overflow", ME, "continuous", flung(get_real("qdd[3]")),
        ("fmi2GetReal", "qdd[3] = ", "is not a finite number")),
    Bad("directionalDerivative-result-overflow", ME, "continuous", directional("qd[2]", 1e308, unknown="qdd[2]"),
        ("fmi2GetDirectionalDerivative", "qdd[2] = ", "is not a finite number")),
    Bad("setupExperiment-startTime-nan", CS, "instantiated", lambda i: i.fmi2SetupExperiment(0, 0.0, math.nan, 0, 0),
        ("fmi2SetupExperiment", "startTime", "is not a finite number")),
    Bad("setupExperiment-tolerance-negative", CS, "instantiated",
        lambda i: i.fmi2SetupExperiment(1, -1e-6, 0.0, 0, 0.0),
        ("fmi2SetupExperiment", "tolerance", "must be a positive number")),
    Bad("setupExperiment-stopTime-before-start", CS, "instantiated",
        lambda i: i.fmi2SetupExperiment(0, 0.0, 1.0, 1, 0.5),
        ("fmi2SetupExperiment", "stopTime", "not before startTime")),
]

STEPS = [
    *(
        Bad(f"doStep-h-{label}", CS, "initialized", step(h), ("fmi2DoStep", "communicationStepSize", "positive"))
        for label, h in [("negative", -H), ("zero", 0.0), ("nan", math.nan), ("inf", math.inf)]
    ),
    Bad("doStep-h-huge", CS, "initialized", step(1e300), ("fmi2DoStep", "more than", "substeps")),
    Bad("doStep-h-1e4-too-many-substeps", CS, "initialized", step(1e4),
        ("fmi2DoStep", "a step of 10000 s takes more than 1e+06 substeps of h_int = 0.0001 s (1e+08)")),
    Bad("doStep-h_int-1e-7-too-many-substeps", CS, "instantiated",
        with_parameters({"h_int": 1e-7}, lambda i: i.fmi2DoStep(0.0, 0.5, 1)),
        ("fmi2DoStep", "more than 1e+06 substeps of h_int = 1e-07 s")),
    Bad("doStep-point-1s-backwards-at-t-1.7e9", CS, "instantiated",
        from_start(1.7e9, lambda i: i.fmi2DoStep(1.7e9 - 1.0, H, 1)),
        ("fmi2DoStep", "currentCommunicationPoint 1699999999 is not the FMU's time 1700000000")),
    Bad("doStep-time-does-not-advance-at-t-1e17", CS, "instantiated",
        from_start(1e17, lambda i: i.fmi2DoStep(1e17, 1.0, 1)),
        ("fmi2DoStep", "a step of 1 s does not advance the time 1e+17")),
    Bad("doStep-point-backwards", CS, "initialized", stepped(step(H, offset=-H)),
        ("fmi2DoStep", "currentCommunicationPoint", "is not the FMU's time")),
    Bad("doStep-point-ahead", CS, "initialized", step(H, offset=1.0),
        ("fmi2DoStep", "currentCommunicationPoint", "is not the FMU's time")),
    Bad("doStep-point-nan", CS, "initialized", lambda i: i.fmi2DoStep(math.nan, H, 1),
        ("fmi2DoStep", "currentCommunicationPoint")),
    Bad("doStep-past-stopTime", CS, "instantiated", with_stop_time(0.05, 0.1), ("fmi2DoStep", "past the stop time")),
    Bad("doStep-diverges", CS, "instantiated", diverging, ("fmi2DoStep", "the state diverged")),
]

WRONG_VARIABLE = [
    Bad("setReal-fixed-parameter-in-StepComplete", CS, "initialized", set_real("m1", 10.0),
        ("fmi2SetReal", "m1 is a fixed parameter", "Step Complete")),
    Bad("setReal-fixed-parameter-after-steps", CS, "initialized", stepped(set_real("h_int", 1e-3)),
        ("fmi2SetReal", "h_int is a fixed parameter", "Step Complete")),
    Bad("setReal-fixed-parameter-in-EventMode", ME, "initialized", set_real("q_max[2]", 1.5),
        ("fmi2SetReal", "q_max[2] is a fixed parameter", "Event Mode")),
    Bad("setReal-fixed-parameter-in-ContinuousTimeMode", ME, "continuous", set_real("g", 9.0),
        ("fmi2SetReal", "g is a fixed parameter", "Continuous-Time Mode")),
    Bad("setReal-output", CS, "initialized", set_real("q[1]", 0.5), ("fmi2SetReal", "q[1] is not an input")),
    Bad("setReal-output-in-Instantiated", CS, "instantiated", set_real("x", 0.5),
        ("fmi2SetReal", "x is not an input")),
    Bad("setReal-calculated-parameter", CS, "instantiated", set_real("I1_33", 1.0),
        ("fmi2SetReal", "I1_33 is not an input")),
    Bad("setReal-calculated-parameter-in-InitializationMode", ME, "initialization", set_real("I3_33", 1.0),
        ("fmi2SetReal", "I3_33 is not an input")),
    Bad("setReal-local", CS, "initialized", set_real("qdd[1]", 1.0), ("fmi2SetReal", "qdd[1] is not an input")),
    Bad("setReal-independent-time", ME, "initialized", set_real("time", 1.0), ("fmi2SetReal", "time is not an input")),
    Bad("setBoolean-output", CS, "initialized", lambda i: i.fmi2SetBoolean(vrs(i.lib.vr["at_limit[2]"]), 1, ints(1)),
        ("fmi2SetBoolean", "at_limit[2] is not an input")),
    Bad("setRealInputDerivatives-nvr-1", CS, "initialized", interpolation("fmi2SetRealInputDerivatives"),
        ("fmi2SetRealInputDerivatives", "canInterpolateInputs")),
    Bad("getRealOutputDerivatives-nvr-1", CS, "initialized", interpolation("fmi2GetRealOutputDerivatives"),
        ("fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder")),
]

FMU_STATES = [
    Bad("deSerialize-garbage", CS, "initialized", deserialize(lambda d: random.Random(1).randbytes(len(d))),
        ("fmi2DeSerializeFMUstate", "not an FMU state of this FMU")),
    Bad("deSerialize-zeros", CS, "initialized", deserialize(lambda d: bytes(len(d))),
        ("fmi2DeSerializeFMUstate", "not an FMU state of this FMU")),
    Bad("deSerialize-one-byte-changed", CS, "initialized", deserialize(lambda d: flip(d, len(d) // 2)),
        ("fmi2DeSerializeFMUstate", "checksum")),
    Bad("deSerialize-truncated-by-one", CS, "initialized", deserialize(lambda d: d[:-1]),
        ("fmi2DeSerializeFMUstate", "bytes given")),
    Bad("deSerialize-header-only", ME, "continuous", deserialize(lambda d: d[:16]),
        ("fmi2DeSerializeFMUstate", "16 bytes given")),
    Bad("deSerialize-one-byte-too-many", CS, "initialized", deserialize(lambda d: d + b"\0"),
        ("fmi2DeSerializeFMUstate", "bytes given")),
    Bad("deSerialize-empty", CS, "initialized", deserialize(lambda d: b""), ("fmi2DeSerializeFMUstate", "0 bytes")),
    Bad("serialize-into-short-buffer", CS, "initialized", serialize_into(-1),
        ("fmi2SerializeFMUstate", "is below the")),
    Bad("setFMUstate-garbage-pointer", CS, "initialized",
        set_state_from_bytes(lambda d: random.Random(2).randbytes(len(d))),
        ("fmi2SetFMUstate", "not an FMU state of this FMU")),
    Bad("setFMUstate-of-the-other-FMU-type", CS, "initialized", state_from_other_kind,
        ("FMU state", "Model Exchange")),
    Bad("stopTime-lost-by-setFMUstate", CS, "instantiated", stop_time_after_restore,
        ("fmi2DoStep", "past the stop time")),
]

LOGGING = [
    Bad("setDebugLogging-unknown-category", CS, "instantiated", debug_logging("logEverything"),
        ("fmi2SetDebugLogging", "unknown log category 'logEverything'")),
    Bad("setDebugLogging-unknown-after-known", ME, "continuous", debug_logging("logEvents", "logFoo"),
        ("fmi2SetDebugLogging", "unknown log category 'logFoo'")),
    Bad("error-logged-after-setDebugLogging-off", CS, "initialized", logging_off_then(step(-H)),
        ("fmi2DoStep", "communicationStepSize")),
]

ARRAY_SIZES = [
    *(
        Bad(f"{fname}-n-{n}", ME, state, me_array(fname, n), (fname, f"the FMU has {expected}, not {n}"))
        for fname, expected, state, sizes in [
            ("fmi2GetDerivatives", NX, "continuous", (0, 5, 7)),
            ("fmi2GetEventIndicators", NZ, "initialized", (0, 11, 13)),
            ("fmi2SetContinuousStates", NX, "continuous", (5, 12)),
            ("fmi2GetContinuousStates", NX, "continuous", (3,)),
            ("fmi2GetNominalsOfContinuousStates", NX, "initialized", (7,)),
        ]
        for n in sizes
    ),
]

# fmt: on

ALL_BAD = WRONG_STATE + NULL_POINTERS + UNKNOWN_REFERENCES + NAN_INF + STEPS + WRONG_VARIABLE + FMU_STATES
ALL_BAD += LOGGING + ARRAY_SIZES


def params(cases: list[Bad]) -> list[Any]:
    """Cases as pytest parameters with their ids and marks."""
    return [pytest.param(c, id=c.id, marks=c.marks) for c in cases]


def test_ids_are_unique() -> None:
    """Every bad call has its own id."""
    ids = [c.id for c in ALL_BAD]
    assert len(ids) == len(set(ids))


@pytest.mark.parametrize("case", params(ALL_BAD))
def test_bad_call(case: Bad, new: Callable[..., Instance]) -> None:
    """The bad call returns its status, logs a message naming the problem, does not crash, and leaves the
    instance in the error state that fmi2Reset recovers from."""
    inst = new(case.kind, case.state)
    assert_survives(lambda: case.call(inst), case.status)
    r = inst.raw(case.call)
    assert r.status == case.status, f"returned {r.status}, expected {case.status}; logged {r.messages}"
    assert_logged(r.messages, case.words)
    assert all(m.escaped and m.instance == "wallmo" for m in inst.records)
    assert_error_state(inst, new)


# ---------------------------------------------------------------------------------------------------- parameters


ABSURD = [
    ("m1", -1.0, "m1 = -1 is outside its range (0.0, 1000.0] kg"),
    ("m2", 0.0, "m2 = 0 is outside its range (0.0, 1000.0] kg"),
    ("m_payload", -5.0, "m_payload = -5 is outside its range [0.0, 130.0] kg"),
    ("r1", -0.1, "r1 = -0.1 is outside its range [0.0, 10.0] m"),
    ("q_min[2]", 1.5, "q_min[2] = 1.5 must be below q_max[2] = 1.202"),
    ("q_max[1]", -0.2, "q_min[1] = -0.1016 must be below q_max[1] = -0.2"),
    ("h_int", 0.0, "h_int = 0 is outside its range [1.0e-7, 0.1] s"),
    ("h_int", -1e-4, "h_int = -0.0001 is outside its range [1.0e-7, 0.1] s"),
    ("tau_min[3]", 500.0, "tau_min[3] = 500 is outside its range [-1.0e5, 0.0) N.m"),
    ("tau_max[1]", -2000.0, "tau_max[1] = -2000 is outside its range (0.0, 1.0e5] N.m"),
    ("kf[2]", -1.0, "kf[2] = -1 is outside its range [0.0, 1.0e4] N.s/m"),
    ("d_stop[3]", -1.0, "d_stop[3] = -1 is outside its range [0.0, 1.0e7] N.m.s/rad"),
    ("g", -9.81, "g = -9.81 is outside its range [0.0, 20.0] m/s2"),
    ("h3", -1.0, "h3 = -1 is outside its range [0.0, 10.0] m"),
    ("q_start[2]", 1.3, "q_start[2] = 1.3 is outside [q_min[2], q_max[2]] = [0.702, 1.202]"),
    ("q_start[1]", -0.2, "q_start[1] = -0.2 is outside [q_min[1], q_max[1]] = [-0.1016, 1.3216]"),
]


@pytest.mark.parametrize("kind", [CS, ME], ids=["CS", "ME"])
@pytest.mark.parametrize("when", ["before-enter", "in-InitializationMode"])
@pytest.mark.parametrize(("name", "value", "words"), ABSURD, ids=[f"{n}={v:g}" for n, v, _ in ABSURD])
def test_absurd_parameter(
    name: str, value: float, words: str, when: str, kind: int, new: Callable[..., Instance]
) -> None:
    """An absurd parameter is accepted by fmi2SetReal (others may follow that make it consistent) and refused at
    fmi2EnterInitializationMode, or at fmi2ExitInitializationMode when set in Initialization Mode, with a message
    naming it; the instance is then in the error state."""
    inst = new(kind, "instantiated" if when == "before-enter" else "initialization")
    if when == "before-enter":
        assert inst.fmi2SetupExperiment(0, 0.0, 0.0, 0, 0.0) == OK
    assert inst.set_reals({name: value}) == OK, inst.log
    function = "fmi2EnterInitializationMode" if when == "before-enter" else "fmi2ExitInitializationMode"
    call: Call = lambda i: getattr(i, function)()  # noqa: E731
    assert_survives(lambda: call(inst), ERROR)
    r = inst.raw(call)
    assert r.status == ERROR
    assert_logged(r.messages, (function, "invalid parameter", words))
    assert_error_state(inst, new)


def test_absurd_parameter_then_corrected_is_accepted(new: Callable[..., Instance]) -> None:
    """Parameters are checked as a set at initialisation: q_min[1] above the old q_max[1] is fine once q_max[1]
    follows."""
    inst = new(CS)
    assert inst.fmi2SetupExperiment(0, 0.0, 0.0, 0, 0.0) == OK
    assert inst.set_reals({"q_min[1]": 1.5, "q_max[1]": 2.0, "q_start[1]": 1.6}) == OK
    assert inst.fmi2EnterInitializationMode() == OK
    assert inst.fmi2ExitInitializationMode() == OK
    assert inst.step(H) == OK
    assert error_messages(inst.log) == []


# ---------------------------------------------------------------------------------------------------- fmi2Instantiate


def null_function(kind: str) -> Any:
    """A NULL function pointer of the callback type ``kind``."""
    types = {"allocateMemory": fmi2CallbackAllocateMemoryTYPE, "freeMemory": fmi2CallbackFreeMemoryTYPE}
    return types[kind](0)


@dataclass(frozen=True)
class BadInstantiate:
    """fmi2Instantiate with a bad argument: returns NULL and logs ``words`` (nothing when there is no logger)."""

    id: str
    name: bytes | None = b"wallmo"
    fmu_type: int = CS
    guid: str | None = None  # None: the right one
    null_guid: bool = False
    no_callbacks: bool = False
    null_callback: str | None = None
    null_logger: bool = False
    words: tuple[str, ...] = ()
    marks: tuple[Any, ...] = ()


# fmt: off
INSTANTIATE = [
    BadInstantiate("wrong-GUID", guid="{00000000-0000-0000-0000-000000000000}",
                   words=("fmi2Instantiate", "GUID '{00000000-0000-0000-0000-000000000000}' does not match")),
    BadInstantiate("wrong-GUID-ME", fmu_type=ME, guid="{c9baa4aa}", words=("GUID '{c9baa4aa}' does not match",)),
    BadInstantiate("wrong-GUID-with-printf-directives", guid="%s%n%d%%",
                   words=("GUID '%s%n%d%%' does not match",)),
    BadInstantiate("empty-GUID", guid="", words=("GUID '' does not match",)),
    BadInstantiate("NULL-GUID", null_guid=True, words=("GUID '(null)' does not match",)),
    BadInstantiate("NULL-instanceName", name=None, words=("instanceName must be non-empty",)),
    BadInstantiate("empty-instanceName", name=b"", words=("instanceName must be non-empty",)),
    BadInstantiate("blank-instanceName", name=b" \t ", words=("instanceName",)),
    BadInstantiate("unknown-fmuType", fmu_type=7, words=("unknown fmuType 7",)),
    BadInstantiate("NULL-allocateMemory", null_callback="allocateMemory", words=("allocateMemory and freeMemory",)),
    BadInstantiate("NULL-freeMemory", null_callback="freeMemory", words=("allocateMemory and freeMemory",)),
    BadInstantiate("NULL-callbacks-struct", no_callbacks=True),
    BadInstantiate("NULL-logger-and-wrong-GUID", null_logger=True, guid="{bad}"),
]
# fmt: on


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=c.marks) for c in INSTANTIATE])
def test_bad_instantiate(case: BadInstantiate, lib: Library) -> None:
    """fmi2Instantiate returns NULL, logs through the given logger (when there is one), does not crash, and a
    good fmi2Instantiate afterwards works."""
    records: list[Message] = []
    callbacks = make_callbacks(records.append)
    if case.null_callback:
        setattr(callbacks, case.null_callback, null_function(case.null_callback))
    if case.null_logger:
        callbacks.logger = fmi2CallbackLoggerTYPE(0)
    guid = None if case.null_guid else (case.guid if case.guid is not None else lib.guid).encode()

    def call() -> int | None:
        return lib.instantiate_raw(case.name, case.fmu_type, guid, None if case.no_callbacks else callbacks)

    def in_child_call() -> int:
        c = call()
        return 1 if c else 0

    assert_survives(in_child_call, 0)
    component = call()
    if component:
        lib.dll.fmi2FreeInstance(component)
    assert component is None, "fmi2Instantiate must return NULL"
    if case.words:
        assert_logged([str(m) for m in records], case.words)
        assert all(m.escaped for m in records), "a message with an unescaped % reached the printf-style logger"
        assert all(m.instance == (case.name or b"").decode() for m in records)
    else:
        assert records == []
    with lib.instance() as good:
        good.to("initialized")
        assert good.step(H) == OK


def test_null_component_is_refused(lib: Library) -> None:
    """Every instance function given a NULL component returns fmi2Error (there is no logger to tell);
    fmi2FreeInstance(NULL) is ignored (FMI 2.0 section 2.1.5)."""
    dll = lib.dll
    calls: list[Callable[[], int]] = [
        lambda: dll.fmi2DoStep(None, 0.0, H, 1),
        lambda: dll.fmi2Reset(None),
        lambda: dll.fmi2GetReal(None, None, 0, None),
        lambda: dll.fmi2SetFMUstate(None, None),
        lambda: dll.fmi2SetDebugLogging(None, 1, 0, None),
        lambda: dll.fmi2GetDerivatives(None, None, 0),
    ]
    for call in calls:
        assert_survives(call, ERROR)
        assert call() == ERROR

    def free_null() -> int:
        dll.fmi2FreeInstance(None)
        return OK

    assert_survives(free_null, OK)
    free_null()


# ---------------------------------------------------------------------------------------------------- fine edge calls


@pytest.mark.parametrize(
    ("call", "status"),
    [
        pytest.param(lambda i: i.fmi2GetReal(None, 0, None), OK, id="getReal-nvr-0-NULL-arrays"),
        pytest.param(lambda i: i.fmi2SetReal(None, 0, None), OK, id="setReal-nvr-0-NULL-arrays"),
        pytest.param(lambda i: i.fmi2GetInteger(None, 0, None), OK, id="getInteger-nvr-0"),
        pytest.param(lambda i: i.fmi2FreeFMUstate(None), OK, id="freeFMUstate-NULL-ignored"),
        pytest.param(lambda i: i.fmi2FreeFMUstate(byref(c_void_p())), OK, id="freeFMUstate-of-NULL-ignored"),
        pytest.param(lambda i: i.fmi2SetDebugLogging(1, 0, None), OK, id="setDebugLogging-all-on"),
        pytest.param(debug_logging("logEvents", "logCalls"), OK, id="setDebugLogging-known-categories"),
        pytest.param(status_query("fmi2GetStatus", DO_STEP_STATUS), DISCARD, id="getStatus-without-pending-step"),
        pytest.param(status_query("fmi2GetRealStatus", DO_STEP_STATUS), DISCARD, id="getRealStatus-other-kind"),
        pytest.param(status_query("fmi2GetStringStatus", PENDING_STATUS), DISCARD, id="getStringStatus-pending"),
        pytest.param(status_query("fmi2GetIntegerStatus", DO_STEP_STATUS), DISCARD, id="getIntegerStatus"),
        pytest.param(step(H, offset=1e-12), OK, id="doStep-point-within-rounding"),
        pytest.param(
            lambda i: i.fmi2SetRealInputDerivatives(None, 0, None, None), OK, id="setRealInputDerivatives-nvr-0"
        ),
    ],
)
def test_edge_call_is_accepted(call: Call, status: int, new: Callable[..., Instance]) -> None:
    """Calls at the edge of what is allowed return their status without an error message and leave the instance
    running."""
    inst = new(CS, "initialized")
    assert_survives(lambda: call(inst), status)
    r = inst.raw(call)
    assert r.status == status
    assert error_messages(r.messages) == []
    assert inst.step(H) == OK


# ---------------------------------------------------------------------------------------------------- good calls


def test_get_set_fmu_state_round_trip(new: Callable[..., Instance]) -> None:
    """Step, save, step more, restore, step again: the outputs after the restore equal the first ones bit for
    bit, and fmi2GetFMUstate into the same state overwrites it in place."""
    inst = new(CS, "initialized")
    run(inst, COMMANDS[:5])
    status, state = inst.get_state()
    assert status == OK
    saved_time = inst.time()
    first = run(inst, COMMANDS[5:20])
    assert inst.fmi2SetFMUstate(state) == OK
    assert inst.time() == saved_time
    assert run(inst, COMMANDS[5:20]) == first
    # Reuse of the state's memory (FMI 2.0 section 2.1.8: *FMUstate != NULL points to a state to overwrite).
    address = state.value
    assert inst.fmi2GetFMUstate(byref(state)) == OK
    assert state.value == address
    later = run(inst, COMMANDS[20:])
    assert inst.fmi2SetFMUstate(state) == OK
    assert run(inst, COMMANDS[20:]) == later
    assert inst.free_state(state) == OK
    assert not state.value, "fmi2FreeFMUstate returns a NULL pointer in FMUstate"
    assert error_messages(inst.log) == []


def test_set_fmu_state_recovers_from_error(new: Callable[..., Instance]) -> None:
    """After fmi2Error, fmi2SetFMUstate to a state saved before (FMI 2.0 section 2.1.3) restarts the run as if
    the error had not happened."""
    inst = new(CS, "initialized")
    run(inst, COMMANDS[:3])
    status, state = inst.get_state()
    assert status == OK
    expected = run(inst, COMMANDS[3:10])
    assert inst.fmi2SetFMUstate(state) == OK
    assert inst.step(-1.0) == ERROR
    assert inst.step(H) == ERROR  # in the error state
    assert inst.fmi2SetFMUstate(state) == OK
    assert run(inst, COMMANDS[3:10]) == expected
    inst.free_state(state)


@pytest.mark.parametrize("second_state", ["instantiated", "initialized"])
def test_serialize_round_trip_into_second_instance(second_state: str, new: Callable[..., Instance]) -> None:
    """A state serialised in one instance, deserialised and set in a second one, continues identically there;
    serialising the deserialised state gives the same bytes."""
    a = new(CS, "initialized")
    run(a, COMMANDS[:7])
    status, state = a.get_state()
    assert status == OK
    data = a.serialize(state)
    a.free_state(state)

    b = new(CS, second_state)
    status, copy = b.deserialize(data)
    assert status == OK, b.log
    assert b.serialize(copy) == data
    assert b.fmi2SetFMUstate(copy) == OK, b.log
    b.free_state(copy)
    assert b.time() == a.time()
    assert snapshot(b) == snapshot(a)
    assert run(b, COMMANDS[7:]) == run(a, COMMANDS[7:])


def test_model_exchange_state_round_trip(new: Callable[..., Instance]) -> None:
    """A Model Exchange instance restores its continuous states, time and mode from an FMU state."""
    inst = new(ME, "continuous")
    x = reals(0.7, 0.8, 1.0, 0.1, -0.2, 0.3)
    assert inst.fmi2SetTime(0.25) == OK
    assert inst.fmi2SetContinuousStates(x, NX) == OK
    status, state = inst.get_state()
    assert status == OK
    before = (c_double * NX)()
    assert inst.fmi2GetDerivatives(before, NX) == OK
    assert inst.fmi2SetContinuousStates(reals(0.0, 1.0, 0.5, 0.0, 0.0, 0.0), NX) == OK
    assert inst.fmi2EnterEventMode() == OK
    assert inst.fmi2SetFMUstate(state) == OK
    after = (c_double * NX)()
    assert inst.fmi2GetDerivatives(after, NX) == OK
    assert bits(list(after)) == bits(list(before))
    assert inst.time() == 0.25
    assert inst.fmi2CompletedIntegratorStep(1, byref(c_int()), byref(c_int())) == OK  # back in Continuous-Time
    inst.free_state(state)


def test_reset_then_rerun_matches_first_run(new: Callable[..., Instance]) -> None:
    """fmi2Reset brings back the defaults (FMI 2.0 section 2.1.6): after a run with other parameters and a stop
    time, a default run equals one on a fresh instance bit for bit and may go past the old stop time; the
    first set-up again repeats the first run."""
    inst = new(CS)
    assert inst.fmi2SetupExperiment(0, 0.0, 0.0, 1, 0.46) == OK
    assert inst.set_reals({"m_payload": 130.0, "h_int": 5e-4}) == OK
    assert inst.fmi2EnterInitializationMode() == OK
    assert inst.fmi2ExitInitializationMode() == OK
    payload_run = run(inst, COMMANDS)
    assert inst.fmi2Terminate() == OK
    assert inst.fmi2Reset() == OK
    inst.to("initialized")
    status, (payload, t) = inst.get_reals(["m_payload", "time"])
    assert status == OK and payload == 80.0 and t == 0.0, "fmi2Reset must restore the start values"
    longer = [*COMMANDS, *COMMANDS[-5:]]  # to 0.5 s, past the first run's stop time
    default_run = run(inst, longer)
    assert default_run == run(new(CS, "initialized"), longer)
    assert default_run[: len(COMMANDS)] != payload_run
    assert inst.fmi2Reset() == OK
    assert inst.fmi2SetupExperiment(0, 0.0, 0.0, 1, 0.46) == OK
    assert inst.set_reals({"m_payload": 130.0, "h_int": 5e-4}) == OK
    assert inst.fmi2EnterInitializationMode() == OK
    assert inst.fmi2ExitInitializationMode() == OK
    assert run(inst, COMMANDS) == payload_run
    assert inst.step(0.02) == ERROR  # the stop time holds again


def test_several_instances_share_no_state(new: Callable[..., Instance]) -> None:
    """Instances with different parameters stepped in turn give what each gives alone; an error in one of
    them leaves the others running."""
    light, heavy, broken = new(CS, name="light"), new(CS, name="heavy"), new(CS, "initialized", name="broken")
    light.initialize(parameters={"m_payload": 0.0})
    heavy.initialize(parameters={"m_payload": 130.0, "g": 9.0})
    me = new(ME, "continuous", name="me")
    assert broken.step(-1.0) == ERROR
    interleaved_light, interleaved_heavy = [], []
    for command in COMMANDS:
        interleaved_light += run(light, [command])
        assert broken.step(H) == ERROR
        interleaved_heavy += run(heavy, [command])
        assert me.fmi2SetTime(light.time()) == OK
    alone_light = new(CS)
    alone_light.initialize(parameters={"m_payload": 0.0})
    alone_heavy = new(CS)
    alone_heavy.initialize(parameters={"m_payload": 130.0, "g": 9.0})
    assert interleaved_light == run(alone_light, COMMANDS)
    assert interleaved_heavy == run(alone_heavy, COMMANDS)
    assert interleaved_light != interleaved_heavy
    assert error_messages(light.log) == error_messages(heavy.log) == error_messages(me.log) == []
    assert len(error_messages(broken.log)) == 1 + len(COMMANDS)
    assert {m.instance for m in broken.records} == {"broken"}


def test_log_events_when_a_joint_saturates(new: Callable[..., Instance]) -> None:
    """With loggingOn, logEvents reports a joint reaching and leaving its actuator bound and entering an end
    stop, with status fmi2OK; without it nothing is logged until fmi2SetDebugLogging turns logEvents on, and
    then logCalls stays off."""
    loud = new(CS, "initialized", logging_on=True)
    run(loud, COMMANDS)
    events = [m for m in loud.log if m.startswith("[OK] logEvents: ")]
    assert any("joint 1 reached its actuator bound" in m for m in events), events
    assert any("joint 1 left its actuator bound" in m for m in events), events
    assert any("joint 3 entered its end stop" in m for m in events), events
    assert any(m.startswith("[OK] logCalls: fmi2DoStep") for m in loud.log)

    quiet = new(CS, "initialized")
    release = {"tau_cmd[1]": 0.0, "tau_cmd[2]": 0.0, "tau_cmd[3]": 0.0}
    run(quiet, [*COMMANDS[:5], release])
    assert quiet.log == []
    assert debug_logging("logEvents")(quiet) == OK
    run(quiet, [HARD_PUSH])
    assert any("joint 1 reached its actuator bound" in m for m in quiet.log), quiet.log
    assert not any("logCalls" in m for m in quiet.log)
    assert quiet.fmi2SetDebugLogging(0, 1, (c_char_p * 1)(b"logEvents")) == OK
    count = len(quiet.log)
    run(quiet, [release, HARD_PUSH])
    assert len(quiet.log) == count


def test_log_events_in_model_exchange(new: Callable[..., Instance]) -> None:
    """In Model Exchange, fmi2NewDiscreteStates reports a saturation that an input change caused."""
    inst = new(ME, "initialized", logging_on=True)
    assert inst.set_reals({"tau_cmd[2]": 1e4}) == OK
    status, info = inst.new_discrete_states()
    assert status == OK
    assert not info.newDiscreteStatesNeeded and not info.terminateSimulation
    assert any(m.startswith("[OK] logEvents: ") and "joint 2 reached its actuator bound" in m for m in inst.log)


def test_last_successful_time(new: Callable[..., Instance]) -> None:
    """fmi2GetRealStatus(fmi2LastSuccessfulTime) is the end of the last step, also after fmi2Terminate;
    fmi2GetBooleanStatus(fmi2Terminated) is false."""
    inst = new(CS)
    inst.initialize(start=2.0)
    value = c_double(-1.0)
    assert inst.fmi2GetRealStatus(LAST_SUCCESSFUL_TIME, byref(value)) == OK
    assert value.value == 2.0
    for _ in range(7):
        assert inst.step(H) == OK
    assert inst.fmi2GetRealStatus(LAST_SUCCESSFUL_TIME, byref(value)) == OK
    assert value.value == pytest.approx(2.0 + 7 * H, abs=1e-12)
    assert value.value == inst.time()
    flag = c_int(7)
    assert inst.fmi2GetBooleanStatus(TERMINATED, byref(flag)) == OK
    assert flag.value == 0
    assert inst.fmi2Terminate() == OK
    assert inst.fmi2GetRealStatus(LAST_SUCCESSFUL_TIME, byref(value)) == OK
    assert value.value == inst.time()


def test_stop_time_is_reachable_exactly(new: Callable[..., Instance]) -> None:
    """A step that ends on stopTime is accepted, one beyond is refused."""
    inst = new(CS)
    assert inst.fmi2SetupExperiment(0, 0.0, 0.0, 1, 0.05) == OK
    assert inst.fmi2EnterInitializationMode() == OK
    assert inst.fmi2ExitInitializationMode() == OK
    for _ in range(5):
        assert inst.step(H) == OK
    assert inst.step(H) == ERROR


def test_negative_stop_time_is_reachable_exactly(new: Callable[..., Instance]) -> None:
    """A step that ends exactly on a negative stopTime is accepted."""
    inst = new(CS)
    assert with_stop_time(-1e6, 1.0, start=-1e6 - 1.0)(inst) == OK, inst.log


def test_state_with_parameters_in_progress_is_restored(new: Callable[..., Instance]) -> None:
    """fmi2SetFMUstate restores a state taken in Instantiated between two parameter settings."""
    inst = new(CS)
    assert state_with_parameters_in_progress(inst) == OK, inst.log


def test_version_and_platform(lib: Library) -> None:
    """fmi2GetVersion and fmi2GetTypesPlatform answer without an instance (FMI 2.0 section 2.1.4)."""
    assert lib.dll.fmi2GetVersion() == b"2.0"
    assert lib.dll.fmi2GetTypesPlatform() == b"default"


@pytest.mark.parametrize(
    ("location", "warned"),
    [(b"file:", False), (b"", False), (None, False), (b"not a uri", True)],
)
def test_resource_location(lib: Library, location: bytes | None, warned: bool, tmp_path: Path) -> None:
    """The FMU has no resources: any resource location gives a usable instance; one that is not a file: URI
    (FMI 2.0 section 2.1.5 asks for a URI) is reported with an fmi2Warning message."""
    if location == b"file:":
        location = (tmp_path / "resources").as_uri().encode() + b"/"
    records: list[Message] = []
    callbacks = make_callbacks(records.append)
    component = lib.instantiate_raw(b"wallmo", CS, lib.guid.encode(), callbacks, resource_location=location)
    assert component
    try:
        assert lib.dll.fmi2SetupExperiment(component, 0, 0.0, 0.0, 0, 0.0) == OK
        assert lib.dll.fmi2EnterInitializationMode(component) == OK
        assert lib.dll.fmi2ExitInitializationMode(component) == OK
    finally:
        lib.dll.fmi2FreeInstance(component)
    warnings = [str(m) for m in records if m.status == 1]
    if warned:
        assert warnings and "fmuResourceLocation" in warnings[0] and "not a file: URI" in warnings[0]
    else:
        assert records == []
