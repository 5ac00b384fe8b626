"""Raw ctypes access to the FMI 3.0 functions of WallMo3.fmu or WallMo3s.fmu (the FMU without arrays), for tests
that make bad calls on purpose.

Every function is declared by hand with ``c_void_p`` for its pointer arguments, so a test can pass ``None`` (NULL),
read the raw ``fmi3Status`` and see what the FMU logged through ``logMessage`` (FMI 3.0 passes the message as is,
with no printf format).  :meth:`Library.refs` gives the value references of an FMI 2.0 array name on either FMU:
the array's one (``q``) or its elements' (``q[1]``, ``q[2]``, ``q[3]``).
"""

from __future__ import annotations

import ctypes
import os
import tempfile
import zipfile
from collections.abc import Callable
from ctypes import CFUNCTYPE, c_bool, c_char_p, c_double, c_int, c_size_t, c_uint32, c_void_p
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from fmpy.model_description import ModelDescription

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
"""fmi3Status."""

VR = c_uint32
_P = c_void_p
_S = c_int
LOG_MESSAGE = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)

_FUNCTIONS: dict[str, tuple[Any, list[Any]]] = {
    "fmi3SetDebugLogging": (_S, [c_bool, c_size_t, _P]),
    "fmi3EnterInitializationMode": (_S, [c_bool, c_double, c_double, c_bool, c_double]),
    "fmi3ExitInitializationMode": (_S, []),
    "fmi3EnterEventMode": (_S, []),
    "fmi3Terminate": (_S, []),
    "fmi3Reset": (_S, []),
    "fmi3FreeInstance": (None, []),
    "fmi3GetFloat64": (_S, [_P, c_size_t, _P, c_size_t]),
    "fmi3SetFloat64": (_S, [_P, c_size_t, _P, c_size_t]),
    "fmi3GetBoolean": (_S, [_P, c_size_t, _P, c_size_t]),
    "fmi3SetBoolean": (_S, [_P, c_size_t, _P, c_size_t]),
    "fmi3GetInt32": (_S, [_P, c_size_t, _P, c_size_t]),
    "fmi3SetString": (_S, [_P, c_size_t, _P, c_size_t]),
    "fmi3GetClock": (_S, [_P, c_size_t, _P]),
    "fmi3GetFMUState": (_S, [_P]),
    "fmi3SetFMUState": (_S, [_P]),
    "fmi3FreeFMUState": (_S, [_P]),
    "fmi3SerializedFMUStateSize": (_S, [_P, _P]),
    "fmi3SerializeFMUState": (_S, [_P, _P, c_size_t]),
    "fmi3DeserializeFMUState": (_S, [_P, c_size_t, _P]),
    "fmi3GetDirectionalDerivative": (_S, [_P, c_size_t, _P, c_size_t, _P, c_size_t, _P, c_size_t]),
    "fmi3GetAdjointDerivative": (_S, [_P, c_size_t, _P, c_size_t, _P, c_size_t, _P, c_size_t]),
    "fmi3EnterConfigurationMode": (_S, []),
    "fmi3UpdateDiscreteStates": (_S, [_P, _P, _P, _P, _P, _P]),
    "fmi3EnterContinuousTimeMode": (_S, []),
    "fmi3CompletedIntegratorStep": (_S, [c_bool, _P, _P]),
    "fmi3SetTime": (_S, [c_double]),
    "fmi3SetContinuousStates": (_S, [_P, c_size_t]),
    "fmi3GetContinuousStateDerivatives": (_S, [_P, c_size_t]),
    "fmi3GetEventIndicators": (_S, [_P, c_size_t]),
    "fmi3GetContinuousStates": (_S, [_P, c_size_t]),
    "fmi3GetNumberOfContinuousStates": (_S, [_P]),
    "fmi3EnterStepMode": (_S, []),
    "fmi3GetOutputDerivatives": (_S, [_P, c_size_t, _P, _P, c_size_t]),
    "fmi3DoStep": (_S, [c_double, c_double, c_bool, _P, _P, _P, _P]),
}


def floats(*values: float) -> ctypes.Array:
    return (c_double * len(values))(*values)


def vrs(*refs: int) -> ctypes.Array:
    return (VR * len(refs))(*refs)


VARIANTS = ("arrays", "scalar")
"""The two FMI 3.0 FMUs: WallMo3.fmu (arrays) and WallMo3s.fmu (scalar: no arrays, the FMI 2.0 names)."""


def fmu3_path(variant: str = "arrays") -> Path:
    """WallMo3.fmu (or, for the "scalar" variant, WallMo3s.fmu): $WALLMO_FMU3 ($WALLMO_FMU3S), else the one
    installed beside the harness package."""
    name, env = {"arrays": ("WallMo3.fmu", "WALLMO_FMU3"), "scalar": ("WallMo3s.fmu", "WALLMO_FMU3S")}[variant]
    override = os.environ.get(env)
    if override:
        return Path(override)
    from harness.plant import fmu_path

    return fmu_path().with_name(name)


@dataclass
class Message:
    status: int
    category: str
    text: str


class Library:
    """The binary of an FMI 3.0 FMU, unpacked once, with every FMI 3.0 function declared for raw calls."""

    def __init__(self, fmu: Path) -> None:
        self.dir = tempfile.mkdtemp(prefix="wallmo3-")
        zipfile.ZipFile(fmu).extractall(self.dir)
        self.md: ModelDescription = read_model_description(self.dir)
        self.token: str = self.md.instantiationToken
        self.vr: dict[str, int] = {v.name: v.valueReference for v in self.md.modelVariables}
        self.arrays = any(v.dimensions for v in self.md.modelVariables)
        identifier = self.md.coSimulation.modelIdentifier
        self.dll = ctypes.CDLL(os.path.join(self.dir, "binaries", "x86_64-linux", f"{identifier}.so"))
        self.dll.fmi3GetVersion.restype = c_char_p
        for name in ("fmi3InstantiateCoSimulation", "fmi3InstantiateModelExchange"):
            getattr(self.dll, name).restype = c_void_p
        self.dll.fmi3InstantiateCoSimulation.argtypes = [
            c_char_p,
            c_char_p,
            c_char_p,
            c_bool,
            c_bool,
            c_bool,
            c_bool,
            _P,
            c_size_t,
            _P,
            LOG_MESSAGE,
            _P,
        ]
        self.dll.fmi3InstantiateModelExchange.argtypes = [c_char_p, c_char_p, c_char_p, c_bool, c_bool, _P, LOG_MESSAGE]
        for name, (restype, argtypes) in _FUNCTIONS.items():
            f = getattr(self.dll, name)
            f.restype = restype
            f.argtypes = [c_void_p, *argtypes]

    def refs(self, name: str) -> tuple[ctypes.Array, int]:
        """The value references of ``name`` and their number: the variable itself, or where the FMU has no such
        variable, the elements ``name[1]`` .. ``name[n]`` of the FMI 2.0 names."""
        if name in self.vr:
            return vrs(self.vr[name]), 1
        elements = []
        while f"{name}[{len(elements) + 1}]" in self.vr:
            elements.append(self.vr[f"{name}[{len(elements) + 1}]"])
        if not elements:
            raise KeyError(name)
        return vrs(*elements), len(elements)

    def instantiate_raw(
        self,
        cs: bool,
        name: bytes | None = b"wallmo3",
        token: bytes | None = None,
        resource: bytes | None = None,
        event_mode_used: bool = False,
        n_required: int = 0,
        sink: list[Message] | None = None,
    ) -> tuple[int | None, Any]:
        """The instance address (or None) and the logger to keep alive."""
        records = sink if sink is not None else []

        def log(env: object, status: int, category: bytes | None, message: bytes | None) -> None:
            records.append(Message(status, (category or b"").decode(), (message or b"").decode(errors="replace")))

        cb = LOG_MESSAGE(log)
        tok = self.token.encode() if token is None else token
        if cs:
            req = vrs(1) if n_required else None
            c = self.dll.fmi3InstantiateCoSimulation(
                name, tok, resource, False, False, event_mode_used, False, req, n_required, None, cb, None
            )
        else:
            c = self.dll.fmi3InstantiateModelExchange(name, tok, resource, False, False, None, cb)
        return c, cb


class Instance:
    """One instance with its messages; ``inst.fmi3Xxx(*args)`` calls the FMU with this instance first."""

    def __init__(self, lib: Library, cs: bool = True) -> None:
        self.lib = lib
        self.cs = cs
        self.records: list[Message] = []
        c, self._cb = lib.instantiate_raw(cs, sink=self.records)
        if not c:
            raise RuntimeError(f"instantiation failed: {self.records}")
        self.c: int | None = c

    def __getattr__(self, name: str) -> Callable[..., Any]:
        if not name.startswith("fmi3"):
            raise AttributeError(name)
        f = getattr(self.lib.dll, name)
        return lambda *args: f(self.c, *args)

    @property
    def errors(self) -> list[str]:
        return [m.text for m in self.records if m.status == ERROR]

    def initialized(self, stop_time: float | None = None) -> Instance:
        assert self.fmi3EnterInitializationMode(False, 0.0, 0.0, stop_time is not None, stop_time or 0.0) == OK
        assert self.fmi3ExitInitializationMode() == OK
        if not self.cs:
            assert self.fmi3EnterContinuousTimeMode() == OK
        return self

    def step(self, t: float, h: float, flags: Any = None) -> int:
        b = (c_bool * 3)()
        last = c_double()
        return self.fmi3DoStep(
            t, h, False, ctypes.byref(b, 0), ctypes.byref(b, 1), ctypes.byref(b, 2), ctypes.byref(last)
        )

    def get(self, name: str, n: int = 1) -> list[float]:
        out = (c_double * n)()
        assert self.fmi3GetFloat64(*self.lib.refs(name), out, n) == OK, self.errors
        return list(out)

    def free(self) -> None:
        if self.c:
            self.fmi3FreeInstance()
            self.c = None
