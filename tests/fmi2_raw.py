"""Raw ctypes access to the WallMo FMU's FMI 2.0 functions, for tests that make bad calls on purpose.

fmpy's wrappers raise on an error status and never pass NULL; here every function is declared by hand with
``c_void_p`` for its pointer arguments, so a test can pass ``None`` (NULL), read the raw ``fmi2Status`` and
look at what the FMU logged through the environment's logger (make_callbacks below).
"""

from __future__ import annotations

import ctypes
import os
import re
from collections.abc import Callable, Iterable, Sequence
from ctypes import byref, c_char_p, c_double, c_int, c_size_t, c_void_p
from dataclasses import dataclass
from types import TracebackType
from typing import Any

from fmpy.fmi1 import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)
from fmpy.model_description import ModelDescription

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
"""fmi2Status."""
MODEL_EXCHANGE, CO_SIMULATION = 0, 1
"""fmi2Type."""
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = range(4)
"""fmi2StatusKind."""

Real = c_double
Int = c_int
VR = ctypes.c_uint

_P = c_void_p
_STATUS = c_int
# name: (restype, argtypes without the leading fmi2Component)
_INSTANCE_FUNCTIONS: dict[str, tuple[Any, list[Any]]] = {
    "fmi2SetDebugLogging": (_STATUS, [Int, c_size_t, _P]),
    "fmi2SetupExperiment": (_STATUS, [Int, Real, Real, Int, Real]),
    "fmi2EnterInitializationMode": (_STATUS, []),
    "fmi2ExitInitializationMode": (_STATUS, []),
    "fmi2Terminate": (_STATUS, []),
    "fmi2Reset": (_STATUS, []),
    "fmi2FreeInstance": (None, []),
    "fmi2GetReal": (_STATUS, [_P, c_size_t, _P]),
    "fmi2GetInteger": (_STATUS, [_P, c_size_t, _P]),
    "fmi2GetBoolean": (_STATUS, [_P, c_size_t, _P]),
    "fmi2GetString": (_STATUS, [_P, c_size_t, _P]),
    "fmi2SetReal": (_STATUS, [_P, c_size_t, _P]),
    "fmi2SetInteger": (_STATUS, [_P, c_size_t, _P]),
    "fmi2SetBoolean": (_STATUS, [_P, c_size_t, _P]),
    "fmi2SetString": (_STATUS, [_P, c_size_t, _P]),
    "fmi2GetFMUstate": (_STATUS, [_P]),
    "fmi2SetFMUstate": (_STATUS, [_P]),
    "fmi2FreeFMUstate": (_STATUS, [_P]),
    "fmi2SerializedFMUstateSize": (_STATUS, [_P, _P]),
    "fmi2SerializeFMUstate": (_STATUS, [_P, _P, c_size_t]),
    "fmi2DeSerializeFMUstate": (_STATUS, [_P, c_size_t, _P]),
    "fmi2GetDirectionalDerivative": (_STATUS, [_P, c_size_t, _P, c_size_t, _P, _P]),
    "fmi2EnterEventMode": (_STATUS, []),
    "fmi2NewDiscreteStates": (_STATUS, [_P]),
    "fmi2EnterContinuousTimeMode": (_STATUS, []),
    "fmi2CompletedIntegratorStep": (_STATUS, [Int, _P, _P]),
    "fmi2SetTime": (_STATUS, [Real]),
    "fmi2SetContinuousStates": (_STATUS, [_P, c_size_t]),
    "fmi2GetDerivatives": (_STATUS, [_P, c_size_t]),
    "fmi2GetEventIndicators": (_STATUS, [_P, c_size_t]),
    "fmi2GetContinuousStates": (_STATUS, [_P, c_size_t]),
    "fmi2GetNominalsOfContinuousStates": (_STATUS, [_P, c_size_t]),
    "fmi2SetRealInputDerivatives": (_STATUS, [_P, c_size_t, _P, _P]),
    "fmi2GetRealOutputDerivatives": (_STATUS, [_P, c_size_t, _P, _P]),
    "fmi2DoStep": (_STATUS, [Real, Real, Int]),
    "fmi2CancelStep": (_STATUS, []),
    "fmi2GetStatus": (_STATUS, [Int, _P]),
    "fmi2GetRealStatus": (_STATUS, [Int, _P]),
    "fmi2GetIntegerStatus": (_STATUS, [Int, _P]),
    "fmi2GetBooleanStatus": (_STATUS, [Int, _P]),
    "fmi2GetStringStatus": (_STATUS, [Int, _P]),
}


def reals(*values: float) -> ctypes.Array:
    """An fmi2Real array."""
    return (Real * len(values))(*values)


def vrs(*refs: int) -> ctypes.Array:
    """An fmi2ValueReference array."""
    return (VR * len(refs))(*refs)


def ints(*values: int) -> ctypes.Array:
    """An fmi2Integer (or fmi2Boolean) array."""
    return (Int * len(values))(*values)


def strings(*values: str) -> ctypes.Array:
    """An fmi2String array."""
    return (c_char_p * len(values))(*(v.encode() for v in values))


_LABELS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_WELL_ESCAPED = re.compile(r"(?:[^%]|%%)*", re.DOTALL)


@dataclass(frozen=True)
class Message:
    """One call of the logger callback.

    ``text`` is the message as a printf-style logger shows it: the FMU passes no printf arguments, so formatting
    amounts to undoing its ``%%`` escapes. ``escaped`` says whether the raw message was safe to format (every
    ``%`` doubled); one that was not would make a printf-style logger read arguments that were never passed.
    """

    instance: str
    status: int
    category: str
    text: str
    escaped: bool

    def __str__(self) -> str:
        label = _LABELS[self.status] if 0 <= self.status < len(_LABELS) else str(self.status)
        return f"[{label}] {self.category}: {self.text}"


def make_callbacks(sink: Callable[[Message], None]) -> fmi2CallbackFunctions:
    """FMI 2.0 callbacks whose logger hands each message to ``sink``; keep the result alive with the instance.

    Like harness.plant.make_callbacks (one logger per instance, no fmpy proxy), but each message keeps the
    instance name it came with and whether its raw text was safe for a printf-style logger.
    """

    def logger(env: object, name: bytes | None, status: int, category: bytes | None, message: bytes | None) -> None:
        raw = (message or b"").decode(errors="replace")
        sink(
            Message(
                instance=(name or b"").decode(errors="replace"),
                status=status,
                category=(category or b"").decode(errors="replace"),
                text=raw.replace("%%", "%"),
                escaped=_WELL_ESCAPED.fullmatch(raw) is not None,
            )
        )

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks


class Library:
    """The FMU's shared library with every FMI 2.0 function declared for raw calls."""

    def __init__(self, so_path: str | os.PathLike[str], model_description: ModelDescription) -> None:
        """Load ``so_path``; ``model_description`` gives the GUID and the value references by name."""
        self.dll = ctypes.CDLL(os.fspath(so_path))
        self.md = model_description
        self.guid: str = model_description.guid
        self.vr: dict[str, int] = {v.name: v.valueReference for v in model_description.modelVariables}
        self.dll.fmi2GetVersion.restype = c_char_p
        self.dll.fmi2GetVersion.argtypes = []
        self.dll.fmi2GetTypesPlatform.restype = c_char_p
        self.dll.fmi2GetTypesPlatform.argtypes = []
        inst = self.dll.fmi2Instantiate
        inst.restype = c_void_p
        inst.argtypes = [c_char_p, Int, c_char_p, c_char_p, _P, Int, Int]
        for name, (restype, argtypes) in _INSTANCE_FUNCTIONS.items():
            f = getattr(self.dll, name)
            f.restype = restype
            f.argtypes = [c_void_p, *argtypes]

    def instantiate_raw(
        self,
        name: bytes | None,
        fmu_type: int,
        guid: bytes | None,
        callbacks: fmi2CallbackFunctions | None,
        logging_on: bool = False,
        resource_location: bytes | None = b"",
    ) -> int | None:
        """fmi2Instantiate exactly as given (None for NULL); the component address or None."""
        functions = byref(callbacks) if callbacks is not None else None
        return self.dll.fmi2Instantiate(name, fmu_type, guid, resource_location, functions, 0, int(logging_on))

    def instance(self, kind: int = CO_SIMULATION, name: str = "wallmo", logging_on: bool = False) -> Instance:
        """A new instance in Instantiated."""
        return Instance(self, kind, name, logging_on)


@dataclass
class Raw:
    """A raw call's status and the messages it logged (as ``str(Message)``)."""

    status: int
    messages: list[str]


class Instance:
    """One FMU instance: its component pointer, its callbacks (kept alive) and the messages its logger got."""

    def __init__(self, lib: Library, kind: int, name: str, logging_on: bool) -> None:
        """fmi2Instantiate a ``kind`` instance; raises if the FMU returns NULL."""
        self.lib = lib
        self.kind = kind
        self.records: list[Message] = []
        self.callbacks = make_callbacks(self.records.append)
        c = lib.instantiate_raw(name.encode(), kind, lib.guid.encode(), self.callbacks, logging_on)
        if not c:
            raise RuntimeError(f"fmi2Instantiate returned NULL: {self.log}")
        self.c: int | None = c

    # ------------------------------------------------------------------ plumbing

    @property
    def log(self) -> list[str]:
        """Every message logged so far, formatted as "[Status] category: text"."""
        return [str(m) for m in self.records]

    def __getattr__(self, name: str) -> Callable[..., Any]:
        """``inst.fmi2Xxx(*args)`` calls the FMU's fmi2Xxx with this component first and returns its status."""
        if not name.startswith("fmi2"):
            raise AttributeError(name)
        f = getattr(self.lib.dll, name)
        return lambda *args: f(self.c, *args)

    def raw(self, call: Callable[[Instance], int]) -> Raw:
        """Run ``call(self)`` and return its status with only the messages logged during it."""
        start = len(self.records)
        status = call(self)
        return Raw(status, [str(m) for m in self.records[start:]])

    def free(self) -> None:
        """fmi2FreeInstance, once."""
        if self.c:
            self.lib.dll.fmi2FreeInstance(self.c)
            self.c = None

    def __enter__(self) -> Instance:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.free()

    # ------------------------------------------------------------------ values

    def refs(self, names: Iterable[str]) -> ctypes.Array:
        """The value references of ``names``."""
        return vrs(*(self.lib.vr[n] for n in names))

    def get_reals(self, names: Sequence[str]) -> tuple[int, list[float]]:
        """fmi2GetReal by name: the status and the values."""
        out = (Real * len(names))()
        status = self.fmi2GetReal(self.refs(names), len(names), out)
        return status, list(out)

    def get_booleans(self, names: Sequence[str]) -> tuple[int, list[bool]]:
        """fmi2GetBoolean by name: the status and the values."""
        out = (Int * len(names))()
        status = self.fmi2GetBoolean(self.refs(names), len(names), out)
        return status, [bool(v) for v in out]

    def set_reals(self, values: dict[str, float]) -> int:
        """fmi2SetReal by name; the status."""
        return self.fmi2SetReal(self.refs(values), len(values), reals(*values.values()))

    def time(self) -> float:
        """The FMU's time, read through fmi2GetReal of the independent variable."""
        status, (t,) = self.get_reals(["time"])
        if status != OK:
            raise RuntimeError(f"fmi2GetReal(time) returned {status}: {self.log[-1:]}")
        return t

    def step(self, h: float) -> int:
        """fmi2DoStep from the FMU's own time over h; the status."""
        return self.fmi2DoStep(self.time(), h, 1)

    # ------------------------------------------------------------------ getting to a state

    def initialize(self, start: float = 0.0, parameters: dict[str, float] | None = None) -> None:
        """From Instantiated through setup and initialisation to Step Complete (CS) or Event Mode (ME)."""
        _check(self, self.fmi2SetupExperiment(0, 0.0, start, 0, 0.0), "fmi2SetupExperiment")
        if parameters:
            _check(self, self.set_reals(parameters), "fmi2SetReal")
        _check(self, self.fmi2EnterInitializationMode(), "fmi2EnterInitializationMode")
        _check(self, self.fmi2ExitInitializationMode(), "fmi2ExitInitializationMode")

    def to(self, state: str) -> Instance:
        """Bring a fresh instance to ``state``: instantiated, initialization, initialized (Step Complete or
        Event Mode), continuous (ME only) or terminated."""
        if state == "instantiated":
            return self
        _check(self, self.fmi2SetupExperiment(0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment")
        _check(self, self.fmi2EnterInitializationMode(), "fmi2EnterInitializationMode")
        if state == "initialization":
            return self
        _check(self, self.fmi2ExitInitializationMode(), "fmi2ExitInitializationMode")
        if state == "initialized":
            return self
        if state == "continuous":
            _check(self, self.new_discrete_states()[0], "fmi2NewDiscreteStates")
            _check(self, self.fmi2EnterContinuousTimeMode(), "fmi2EnterContinuousTimeMode")
            return self
        if state == "terminated":
            _check(self, self.fmi2Terminate(), "fmi2Terminate")
            return self
        raise ValueError(f"unknown state {state!r}")

    def new_discrete_states(self) -> tuple[int, fmi2EventInfo]:
        """fmi2NewDiscreteStates with a fresh event info."""
        info = fmi2EventInfo()
        return self.fmi2NewDiscreteStates(byref(info)), info

    # ------------------------------------------------------------------ FMU state

    def get_state(self) -> tuple[int, c_void_p]:
        """fmi2GetFMUstate into a new state."""
        state = c_void_p()
        return self.fmi2GetFMUstate(byref(state)), state

    def free_state(self, state: c_void_p) -> int:
        """fmi2FreeFMUstate."""
        return self.fmi2FreeFMUstate(byref(state))

    def serialize(self, state: c_void_p) -> bytes:
        """fmi2SerializedFMUstateSize and fmi2SerializeFMUstate; raises on an error status."""
        size = c_size_t()
        _check(self, self.fmi2SerializedFMUstateSize(state, byref(size)), "fmi2SerializedFMUstateSize")
        buf = (ctypes.c_char * size.value)()
        _check(self, self.fmi2SerializeFMUstate(state, buf, size.value), "fmi2SerializeFMUstate")
        return bytes(buf)

    def deserialize(self, data: bytes) -> tuple[int, c_void_p]:
        """fmi2DeSerializeFMUstate into a new state."""
        state = c_void_p()
        buf = ctypes.create_string_buffer(data, len(data))
        return self.fmi2DeSerializeFMUstate(buf, len(data), byref(state)), state


def _check(inst: Instance, status: int, what: str) -> None:
    if status != OK:
        raise RuntimeError(f"{what} returned {status}: {inst.log[-1:]}")
