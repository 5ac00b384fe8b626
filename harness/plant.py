"""The arm FMU seen from Python: fmpy loads and initialises it, the step loop calls its C functions directly.

Every build of the FMU runs: WallMo.fmu (FMI 2.0), WallMo3.fmu (FMI 3.0, docs/fmi3.md) or WallMo3s.fmu (FMI 3.0
without arrays, for importers that have no array support), chosen with ``fmi_version`` (and
``fmu_path(3, scalar=True)``) or read from the model description's ``fmiVersion``.  The harness speaks the FMI 2.0
names throughout (``q[1]``, ``kf[2]``).  WallMo3.fmu has arrays instead (``q``, ``kf``), so the plant keeps an
*element view* of the model description (:func:`element_view`): one variable per value, an array's elements named
as in FMI 2.0, each mapped to the array that holds it and its position there.  For a description without arrays
(FMI 2.0, WallMo3s.fmu) the view is the description itself.

Every value reference comes from the FMU's modelDescription.xml, looked up by variable name (for FMI 3.0 the
array's); the names are the FMU's interface (fmu_src/variables.h, fmu_src/variables3.c).

The step loop's four calls (set the commands, doStep, get the Real outputs, get the flags) go straight to the
shared library with prepared ctypes arguments: fmpy's ``fmi2*``/``fmi3*`` methods are Python wrappers that look the
function up, convert every argument through ``argtypes`` and check the status, which costs more than the C model's
step itself.  :class:`Stepper` is the one home of that fast I/O: it owns a run's output buffers, makes the four
calls, checks their status under the FMU's own FMI version's names and hands the step loop the measured signals by
name (q, qd, applied tau, pose, saturation flags).  For FMI 2.0 the calls are the library's fmi2SetReal,
fmi2DoStep, fmi2GetReal and fmi2GetBoolean themselves; for FMI 3.0 small closures with the same signatures that
call fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64 and fmi3GetBoolean with the value counts and doStep's output
flags.  :meth:`Plant.set_inputs`, :meth:`Plant.do_step` and :meth:`Plant.outputs` are the plain path through
fmpy's own list-taking methods, for the specification loop (harness.reference).
"""

from __future__ import annotations

import copy
import ctypes
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from types import TracebackType
from typing import Any, ClassVar, NamedTuple, NoReturn

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2ValueReference,
)
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64
from fmpy.model_description import ModelDescription, ScalarVariable

from .kinematics import GEOMETRY_NAMES, Geometry

__all__ = [
    "BOOLEAN_OUTPUTS",
    "FMI_VERSIONS",
    "FMU3S_ENV",
    "FMU3_ENV",
    "FMU_ENV",
    "INPUTS",
    "N_JOINTS",
    "POSE",
    "QD",
    "REAL_OUTPUTS",
    "TAU",
    "TAU_HOLD",
    "WARNING",
    "Element",
    "FMUCallError",
    "Measured",
    "Plant",
    "Q",
    "Stepper",
    "element_view",
    "fmi2Real",
    "fmi_major",
    "fmu_path",
    "make_callbacks",
    "make_log_message",
    "refused_parameter",
    "start_values",
    "variables_by_name",
]

FMU_ENV = "WALLMO_FMU"
"""Environment variable that points the harness at another build of the FMI 2.0 FMU."""
FMU3_ENV = "WALLMO_FMU3"
"""Environment variable that points the harness at another build of the FMI 3.0 FMU."""
FMU3S_ENV = "WALLMO_FMU3S"
"""Environment variable that points the harness at another build of the FMI 3.0 FMU without arrays."""
FMI_VERSIONS = (2, 3)
"""The FMI versions the harness has an FMU for."""
_FMU_FILES = {
    (2, False): ("WallMo.fmu", FMU_ENV),
    (3, False): ("WallMo3.fmu", FMU3_ENV),
    (3, True): ("WallMo3s.fmu", FMU3S_ENV),
}

N_JOINTS = 3
INPUTS = tuple(f"tau_cmd[{i}]" for i in range(1, N_JOINTS + 1))
REAL_OUTPUTS = (
    *(f"q[{i}]" for i in range(1, 4)),
    *(f"qd[{i}]" for i in range(1, 4)),
    *(f"tau[{i}]" for i in range(1, 4)),
    *(f"tau_hold[{i}]" for i in range(1, 4)),
    "x",
    "y",
    "theta",
)
"""The Real outputs in the order of Plant.real: q, qd, applied tau, holding torque, tool pose."""
BOOLEAN_OUTPUTS = (*(f"saturated[{i}]" for i in range(1, 4)), *(f"at_limit[{i}]" for i in range(1, 4)))
"""The Boolean outputs in the order of Plant.flags."""

# Offsets into Plant.real (a Stepper reads its outputs by name).
Q, QD, TAU, TAU_HOLD, POSE = 0, 3, 6, 9, 12
_REAL_INDEX = {name: k for k, name in enumerate(REAL_OUTPUTS)}
_FLAG_INDEX = {name: k for k, name in enumerate(BOOLEAN_OUTPUTS)}


def fmu_path(fmi_version: int = 2, scalar: bool = False) -> Path:
    """The FMU file of one FMI version (2: WallMo.fmu, 3: WallMo3.fmu, or with ``scalar`` WallMo3s.fmu, the FMI 3.0
    FMU without arrays): $WALLMO_FMU (or $WALLMO_FMU3, $WALLMO_FMU3S) if set, else the one built and installed with
    the package."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(
            f"FMI version {fmi_version!r}: the harness has FMUs for FMI {' and '.join(map(str, FMI_VERSIONS))}"
        )
    if (fmi_version, scalar) not in _FMU_FILES:
        raise ValueError(
            f"there is no FMI {fmi_version} FMU without arrays: only FMI 3.0 has arrays, and WallMo.fmu has the "
            "FMI 2.0 names already"
        )
    filename, env = _FMU_FILES[fmi_version, scalar]
    override = os.environ.get(env)
    if override:
        path = Path(override)
        if not path.is_file():
            raise FileNotFoundError(f"{env}={override} is not a file")
        return path
    path = Path(str(resources.files("harness").joinpath(filename)))
    if not path.is_file():
        raise FileNotFoundError(
            f"no {filename} beside the harness package ({path}); `pip install .` builds and installs it, "
            f"or point {env} at a build"
        )
    return path


def fmi_major(md: ModelDescription) -> int:
    """The FMI major version of a model description (2 or 3)."""
    return int(str(md.fmiVersion).split(".")[0])


def variables_by_name(md: ModelDescription) -> dict[str, ScalarVariable]:
    """The model description's variables keyed by name."""
    return {v.name: v for v in md.modelVariables}


def start_values(md: ModelDescription, causality: str = "parameter") -> dict[str, float]:
    """Start values of every variable of one causality (parameters by default) as floats; for FMI 3.0 take the
    :func:`element_view` (an array's start is several numbers)."""
    return {v.name: float(v.start) for v in md.modelVariables if v.causality == causality and v.start is not None}


class Element(NamedTuple):
    """Where one value of the element view lives: at ``index`` (from 0) of the FMU's ``variable``, which holds
    ``size`` values (1 for a scalar, whose element is the variable itself)."""

    variable: ScalarVariable
    index: int
    size: int


def element_view(md: ModelDescription) -> tuple[ModelDescription, dict[str, Element]]:
    """The model description with one variable per value, and each such variable's :class:`Element` by name.

    An FMI 3.0 array ``BASE`` of n values becomes ``BASE[1]`` .. ``BASE[n]`` (the FMI 2.0 names), copies of the
    array with its i-th start value and no dimensions; they keep the array's value reference, which only stands
    for the whole array.  A description without arrays (FMI 2.0) is returned as it is.  Only one-dimensional
    arrays of fixed size are split (the WallMo FMU has no others).
    """
    elements: dict[str, Element] = {}
    flat: list[ScalarVariable] = []
    for var in md.modelVariables:
        if not var.dimensions:
            elements[var.name] = Element(var, 0, 1)
            flat.append(var)
            continue
        if len(var.dimensions) != 1 or var.dimensions[0].start is None:
            raise ValueError(f"variable {var.name}: only one-dimensional arrays of fixed size are supported")
        size = int(var.dimensions[0].start)
        starts: list[str | None] = [None] * size if var.start is None else list(str(var.start).split())
        if len(starts) != size:
            raise ValueError(f"variable {var.name} has {size} values but {len(starts)} start values")
        for i, start in enumerate(starts):
            element = copy.copy(var)
            element.name = f"{var.name}[{i + 1}]"
            element.start = start
            element.dimensions = []
            element.shape = ()
            elements[element.name] = Element(var, i, size)
            flat.append(element)
    if len(flat) == len(md.modelVariables):
        return md, elements
    view = copy.copy(md)
    view.modelVariables = flat
    return view, elements


class FMUCallError(RuntimeError):
    """An FMI call returned an error status; the message carries what the FMU logged."""


_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
WARNING = 1
"""fmi2Warning / fmi3Warning: the highest status that is not an error (fmpy's rule too)."""


class _IO(NamedTuple):
    """The raw C calls of one instance with FMI 2.0's signatures and their prepared arguments:
    ``put(component, input_refs, n_inputs, values)`` sets the commands (laid out and typed as Plant.tau_cmd),
    ``step(component, time, h, 1)`` is doStep (time and h as :data:`fmi2Real` objects), ``get_real(component,
    real_refs, n_real, values)`` and ``get_flags(component, flag_refs, n_flags, values)`` read the outputs into
    arrays laid out (and typed) as Plant.real and Plant.flags.  Each returns the FMI status as an int, checked by
    the caller under ``names``.  No ``argtypes`` and no binding of arguments (functools.partial costs more than a
    call here, ctypes functions having no vectorcall): every argument is already a ctypes object, which is what
    makes them cheap.  Valid while the plant is open."""

    put: Callable[..., int]
    step: Callable[..., int]
    get_real: Callable[..., int]
    get_flags: Callable[..., int]
    component: ctypes.c_void_p
    counts: tuple[ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t]
    """The value references of inputs, Real outputs and flags (for FMI 3.0 an array is one)."""
    names: tuple[str, str, str, str]


def _format_message(status: int, category: bytes, message: str) -> str:
    label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
    return f"[{label}] {category.decode(errors='replace')}: {message}"


def make_callbacks(sink: Callable[[str], None]) -> fmi2CallbackFunctions:
    """FMI 2.0 callbacks of one instance whose logger hands each message to ``sink``; keep the result alive as
    long as the instance.

    The WallMo FMU passes every message as a format without arguments, its '%' doubled (fmu_src/fmi2.c), so the
    logger undoes the doubling itself.  fmpy's C logger proxy is not used: it keeps one process-wide target,
    which would send every instance's messages to the newest one and call a freed callback once that is gone.
    """

    def logger(env: object, name: bytes, status: int, category: bytes, message: bytes) -> None:
        sink(_format_message(status, category, message.decode(errors="replace").replace("%%", "%")))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks


def make_log_message(sink: Callable[[str], None]) -> Callable[[object, int, bytes, bytes], None]:
    """An FMI 3.0 logMessage callback of one instance that hands each message to ``sink`` in the format of
    :func:`make_callbacks` (FMI 3.0 passes the message as is; fmpy's FMU3Slave.instantiate wraps it and keeps it
    alive with the instance)."""

    def log_message(env: object, status: int, category: bytes, message: bytes) -> None:
        sink(_format_message(status, category or b"", (message or b"").decode(errors="replace")))

    return log_message


class _Interface:
    """What differs between FMI 2.0 and FMI 3.0 for one plant: the fmpy class and how it is instantiated,
    set up and initialised, Float64 get and set by value reference, and the step loop's four functions."""

    version: ClassVar[int]
    functions: ClassVar[tuple[str, str, str, str]]
    """The C names of set_real, do_step, get_real and get_boolean, for error messages."""
    boolean: ClassVar[type]
    """The version's C Boolean type (of Plant.flags)."""

    def instantiate(self, md: ModelDescription, unzipdir: str, instance_name: str, sink: Callable[[str], None]) -> Any:
        """A new instance of the FMU unpacked in ``unzipdir`` whose log messages go to ``sink``."""
        raise NotImplementedError

    def setup(self, fmu: Any, start_time: float) -> None:
        """What comes before the parameters are set (FMI 2.0: the experiment's start time)."""

    def initialize(self, fmu: Any, start_time: float) -> None:
        """Enter and exit Initialization Mode."""
        raise NotImplementedError

    def get_float(self, fmu: Any, refs: list[int], n_values: int) -> list[float]:
        """The ``n_values`` Real / Float64 values of the variables ``refs``."""
        raise NotImplementedError

    def set_float(self, fmu: Any, refs: list[int], values: list[float]) -> None:
        """Set the Real / Float64 variables ``refs`` (every value of each)."""
        raise NotImplementedError

    def get_boolean(self, fmu: Any, refs: list[int], n_values: int) -> list[bool]:
        """The ``n_values`` Boolean values of the variables ``refs``."""
        raise NotImplementedError

    def do_step(self, fmu: Any, time: float, h: float) -> None:
        """fmpy's doStep from ``time`` over h."""
        fmu.doStep(time, h)

    def bind(self, dll: ctypes.CDLL, component: int, refs: tuple[ctypes.Array, ctypes.Array, ctypes.Array],
             n_values: tuple[int, int, int], fail: Callable[[str], NoReturn]) -> _IO:  # fmt: skip
        """The :class:`_IO` of an instance: ``refs`` the value references of inputs, Real outputs and flags,
        ``n_values`` the values they hold."""
        raise NotImplementedError


class _FMI2(_Interface):
    """FMI 2.0: the library's own functions, fmpy's FMU2Slave."""

    version = 2
    functions = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2GetBoolean")
    boolean = fmi2Boolean

    def instantiate(
        self, md: ModelDescription, unzipdir: str, instance_name: str, sink: Callable[[str], None]
    ) -> FMU2Slave:
        fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self._callbacks = make_callbacks(sink)  # alive as long as the instance
        fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        return fmu

    def setup(self, fmu: FMU2Slave, start_time: float) -> None:
        fmu.setupExperiment(startTime=start_time)

    def initialize(self, fmu: FMU2Slave, start_time: float) -> None:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

    def get_float(self, fmu: FMU2Slave, refs: list[int], n_values: int) -> list[float]:
        return list(fmu.getReal(refs))

    def set_float(self, fmu: FMU2Slave, refs: list[int], values: list[float]) -> None:
        fmu.setReal(refs, values)

    def get_boolean(self, fmu: FMU2Slave, refs: list[int], n_values: int) -> list[bool]:
        return list(fmu.getBoolean(refs))

    def bind(self, dll: ctypes.CDLL, component: int, refs: tuple[ctypes.Array, ctypes.Array, ctypes.Array],
             n_values: tuple[int, int, int], fail: Callable[[str], NoReturn]) -> _IO:  # fmt: skip
        # Fresh function pointers (dll[name], not dll.name: fmpy has set argtypes on those and keeps using them).
        set_real, do_step, get_real, get_boolean = (dll[name] for name in self.functions)
        counts = (ctypes.c_size_t(len(refs[0])), ctypes.c_size_t(len(refs[1])), ctypes.c_size_t(len(refs[2])))
        return _IO(set_real, do_step, get_real, get_boolean, ctypes.c_void_p(component), counts, self.functions)


class _FMI3(_Interface):
    """FMI 3.0: fmpy's FMU3Slave, and closures over the library's fmi3 functions for the step loop."""

    version = 3
    functions = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64", "fmi3GetBoolean")
    boolean = fmi3Boolean

    def instantiate(
        self, md: ModelDescription, unzipdir: str, instance_name: str, sink: Callable[[str], None]
    ) -> FMU3Slave:
        fmu = FMU3Slave(
            guid=md.instantiationToken,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        fmu.instantiate(loggingOn=False, logMessage=make_log_message(sink))
        return fmu

    def initialize(self, fmu: FMU3Slave, start_time: float) -> None:
        fmu.enterInitializationMode(startTime=start_time)
        fmu.exitInitializationMode()

    def get_float(self, fmu: FMU3Slave, refs: list[int], n_values: int) -> list[float]:
        return list(fmu.getFloat64(refs, nValues=n_values))

    def set_float(self, fmu: FMU3Slave, refs: list[int], values: list[float]) -> None:
        fmu.setFloat64(refs, values)

    def get_boolean(self, fmu: FMU3Slave, refs: list[int], n_values: int) -> list[bool]:
        return list(fmu.getBoolean(refs, nValues=n_values))

    def bind(self, dll: ctypes.CDLL, component: int, refs: tuple[ctypes.Array, ctypes.Array, ctypes.Array],
             n_values: tuple[int, int, int], fail: Callable[[str], NoReturn]) -> _IO:  # fmt: skip
        set_float64, do_step3, get_float64, get_boolean3 = (dll[name] for name in self.functions)
        counts = (ctypes.c_size_t(len(refs[0])), ctypes.c_size_t(len(refs[1])), ctypes.c_size_t(len(refs[2])))
        n_in, n_real, n_flags = (ctypes.c_size_t(n) for n in n_values)
        terminate = fmi3Boolean()
        event_handling, early_return, last_time = fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        p_event, p_terminate, p_early, p_last = (
            ctypes.pointer(event_handling), ctypes.pointer(terminate), ctypes.pointer(early_return),
            ctypes.pointer(last_time),
        )  # fmt: skip
        step_name = self.functions[1]

        # The FMI 2.0 signatures, the value counts added.
        def put(c: ctypes.c_void_p, vr: ctypes.Array, n_vr: ctypes.c_size_t, values: ctypes.Array) -> int:
            return set_float64(c, vr, n_vr, values, n_in)

        def step(c: ctypes.c_void_p, time: fmi3Float64, h: fmi3Float64, no_prior: int) -> int:
            status = do_step3(c, time, h, no_prior, p_event, p_terminate, p_early, p_last)
            if terminate.value and 0 <= status <= WARNING:  # an error status is the caller's to report
                fail(f"{step_name} asked to terminate the simulation (last successful time {last_time.value!r})")
            return status

        def get_real(c: ctypes.c_void_p, vr: ctypes.Array, n_vr: ctypes.c_size_t, values: ctypes.Array) -> int:
            return get_float64(c, vr, n_vr, values, n_real)

        def get_flags(c: ctypes.c_void_p, vr: ctypes.Array, n_vr: ctypes.c_size_t, values: ctypes.Array) -> int:
            return get_boolean3(c, vr, n_vr, values, n_flags)

        return _IO(put, step, get_real, get_flags, ctypes.c_void_p(component), counts, self.functions)


_INTERFACES: dict[int, type[_Interface]] = {2: _FMI2, 3: _FMI3}


def refused_parameter(parameters: Mapping[str, float], fmi_version: int = 2) -> tuple[str | None, str] | None:
    """The FMU's own check of parameter values, before any run: None if it initialises with them, else (the
    parameter its message names, or None, and the message).  The FMU is the one judge of what is valid (its
    fmi2EnterInitializationMode refuses what its equations cannot use), so the harness repeats no rule of it."""
    try:
        Plant(fmi_version=fmi_version, parameters=parameters).close()
    except FMUCallError as e:
        text = str(e)
        reason = text.partition("invalid parameter: ")[2] or text
        name = reason.split(" = ", 1)[0] if " = " in reason else None
        return (name if name in parameters else None), reason
    return None


class Plant:
    """One Co-Simulation instance of the arm, initialised and ready to step, on an FMI 2.0 or FMI 3.0 FMU.

    ``real`` and ``flags`` are ctypes arrays refreshed by :meth:`step` and :meth:`read`, laid out as REAL_OUTPUTS
    and BOOLEAN_OUTPUTS (``flags`` of the version's C Boolean, fmi2Boolean or fmi3Boolean); :meth:`output` reads
    one by name.  A step loop runs on a :class:`Stepper` of the plant, which brings ``time``, ``real`` and
    ``flags`` up to date when it is done (:meth:`Stepper.sync`).

    ``model_description`` and ``variables`` are the element view (FMI 2.0 names for either version; for FMI 2.0
    the FMU's description itself), ``fmu_description`` the description as the FMU has it and ``elements`` where
    each named value lives (:func:`element_view`).
    """

    def __init__(
        self,
        path: Path | str | None = None,
        fmi_version: int | None = None,
        parameters: Mapping[str, float] | None = None,
        start_time: float = 0.0,
        instance_name: str = "wallmo",
        logger: Callable[[str], None] | None = None,
    ) -> None:
        """Load, instantiate and initialise the FMU at ``path`` (default: :func:`fmu_path` of ``fmi_version``,
        FMI 2.0 if that is None too) with ``parameters`` set by name; ``logger`` also receives each message the
        FMU logs (they are kept in ``log``).  The FMI version is the FMU's ``fmiVersion``; a ``fmi_version`` that
        differs from it is refused."""
        self.path = Path(path) if path is not None else fmu_path(2 if fmi_version is None else fmi_version)
        self.fmu_description = read_model_description(str(self.path))
        self.fmi_version = fmi_major(self.fmu_description)
        if fmi_version is not None and fmi_version != self.fmi_version:
            raise ValueError(f"{self.path} is an FMI {self.fmu_description.fmiVersion} FMU, not FMI {fmi_version}")
        if self.fmi_version not in _INTERFACES:
            raise ValueError(f"{self.path}: FMI {self.fmu_description.fmiVersion} is not supported")
        self._fmi = _INTERFACES[self.fmi_version]()
        self.model_description, self.elements = element_view(self.fmu_description)
        self.variables = variables_by_name(self.model_description)
        self._parameter_values: dict[str, list[float]] = {}
        self.log: list[str] = []
        self._sink = logger
        self._unzipdir = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix="wallmo-fmu-"))
        self._fmu = self._fmi.instantiate(self.fmu_description, self._unzipdir, instance_name, self._record)
        self._closed = False
        self.time = float(start_time)
        try:
            self._fmi.setup(self._fmu, self.time)
            if parameters:
                self.set_parameters(parameters)
            self._fmi.initialize(self._fmu, self.time)
        except FMICallException as e:
            message = self._explain(e)  # before close(), whose fmiTerminate may log another message
            self.close()
            raise FMUCallError(message) from None
        except Exception:
            self.close()
            raise

        self.input_refs = self._vr_array(INPUTS, "input")
        """The value references of INPUTS: one per FMI 2.0 variable, one per FMI 3.0 array (tau_cmd)."""
        self.real_refs = self._vr_array(REAL_OUTPUTS, "output")
        """The value references of REAL_OUTPUTS (FMI 3.0: q, qd, tau, tau_hold, x, y, theta)."""
        self.flag_refs = self._vr_array(BOOLEAN_OUTPUTS, "output")
        """The value references of BOOLEAN_OUTPUTS (FMI 3.0: saturated, at_limit)."""
        self.tau_cmd = (fmi2Real * len(INPUTS))()
        self.real = (fmi2Real * len(REAL_OUTPUTS))()
        self.flags = (self._fmi.boolean * len(BOOLEAN_OUTPUTS))()
        self._io = self._fmi.bind(
            self._fmu.dll, self._fmu.component, (self.input_refs, self.real_refs, self.flag_refs),
            (len(INPUTS), len(REAL_OUTPUTS), len(BOOLEAN_OUTPUTS)), self._fail,
        )  # fmt: skip
        self._c_time = fmi2Real()
        self._c_h = fmi2Real()
        self.read()

    def reset(self, parameters: Mapping[str, float] | None = None, start_time: float = 0.0) -> None:
        """Start a new run on the same instance: fmi2Reset / fmi3Reset (every variable back to its start value),
        then ``parameters`` set and the instance initialised as in the constructor.  Loading an FMU costs about
        7 ms (unpacking, the library, the model description); a sweep's worker pays it once, not once a case.
        A reset also recovers an instance that an error left in the error state."""
        self._require_open()
        self._parameter_values = {}
        self.log.clear()
        self.time = float(start_time)
        try:
            self._fmu.reset()
            self._fmi.setup(self._fmu, self.time)
            if parameters:
                self.set_parameters(parameters)
            self._fmi.initialize(self._fmu, self.time)
        except FMICallException as e:
            raise FMUCallError(self._explain(e)) from None
        self.read()

    def _record(self, message: str) -> None:
        self.log.append(message)
        if self._sink is not None:
            self._sink(message)

    def _explain(self, error: FMICallException) -> str:
        """The failed call and the FMU's last message."""
        return f"{error} {self.log[-1] if self.log else ''}".strip()

    def _fail(self, message: str) -> NoReturn:
        """Raise FMUCallError with ``message`` and the FMU's last logged message."""
        raise FMUCallError(f"{message} {self.log[-1] if self.log else ''}".strip())

    def check(self, status: int, function: str) -> None:
        """Raise FMUCallError, with the FMU's last logged message, if ``status`` returned by ``function`` is worse
        than a warning."""
        if status > WARNING or status < 0:
            raise FMUCallError(self._explain(FMICallException(function=function, status=status)))

    def _require_open(self) -> None:
        if self._closed:
            raise ValueError(f"the plant {self.path.name} is closed")

    def _vr_array(self, names: Sequence[str], causality: str) -> ctypes.Array:
        """The value references of the variables holding ``names``, in order: one per FMI 2.0 variable, one per
        FMI 3.0 array (whose elements must all be there, one after the other in order)."""
        found = []
        for name in names:
            element = self.elements.get(name)
            if element is None or element.variable.causality != causality:
                raise ValueError(f"the FMU {self.path} has no {causality} named {name}")
            found.append(element)
        refs = []
        k = 0
        while k < len(found):
            first = found[k]
            run = found[k : k + first.size]
            if [(e.variable, e.index) for e in run] != [(first.variable, i) for i in range(first.size)]:
                raise ValueError(
                    f"{', '.join(names[k : k + first.size])}: not the array {first.variable.name} in order"
                )
            refs.append(first.variable.valueReference)
            k += first.size
        return (fmi2ValueReference * len(refs))(*refs)

    def set_parameters(self, parameters: Mapping[str, float]) -> None:
        """Set parameters by name before initialisation; unknown names and non-parameters are refused.  Setting
        one element of an FMI 3.0 array sets the array, its other elements as set before or at their start."""
        arrays: dict[str, tuple[ScalarVariable, list[float]]] = {}
        for name, value in parameters.items():
            var = self.variables.get(name)
            if var is None:
                raise ValueError(f"the FMU has no variable {name!r}")
            if var.causality != "parameter":
                raise ValueError(f"{name} is a {var.causality}, not a parameter")
            element = self.elements[name]
            base = element.variable
            if base.name not in arrays:
                values = self._parameter_values.get(base.name)
                if values is None:  # an array's other elements keep their start values (a scalar has none)
                    values = [float(s) for s in str(base.start).split()] if element.size > 1 else [0.0]
                arrays[base.name] = (base, list(values))
            arrays[base.name][1][element.index] = float(value)
        if not arrays:
            return
        refs = [base.valueReference for base, _ in arrays.values()]
        self._fmi.set_float(self._fmu, refs, [v for _, values in arrays.values() for v in values])
        for name, (_, values) in arrays.items():
            self._parameter_values[name] = values

    def geometry(self) -> Geometry:
        """The arm's kinematic parameters and joint limits as this instance has them (the parameters it was made or
        reset with, not the model description's start values)."""
        return Geometry.from_values(dict(zip(GEOMETRY_NAMES, self.get(GEOMETRY_NAMES), strict=True)).__getitem__)

    def get(self, names: Sequence[str]) -> list[float]:
        """Any Real variables by name (parameters, calculated parameters, outputs, locals); not for the step loop."""
        elements = [self.elements[n] for n in names]
        offsets: dict[int, int] = {}
        refs: list[int] = []
        n_values = 0
        for element in elements:
            vr = element.variable.valueReference
            if vr not in offsets:
                offsets[vr] = n_values
                refs.append(vr)
                n_values += element.size
        values = self._fmi.get_float(self._fmu, refs, n_values)
        return [values[offsets[e.variable.valueReference] + e.index] for e in elements]

    def set_tau_cmd(self, tau1: float, tau2: float, tau3: float) -> None:
        """Set the commanded joint efforts (N m, N, N m), held over the next step."""
        self._require_open()
        t = self.tau_cmd
        t[0] = tau1
        t[1] = tau2
        t[2] = tau3
        io = self._io
        status = io.put(io.component, self.input_refs, io.counts[0], t)
        if status:
            self.check(status, io.names[0])

    def step(self, h: float) -> None:
        """Advance the FMU by one communication step h and read its outputs.

        Raises FMUCallError with the FMU's message when the step is refused.
        """
        self._require_open()
        self._c_time.value = self.time
        self._c_h.value = h
        io = self._io
        status = io.step(io.component, self._c_time, self._c_h, 1)
        if status:
            self.check(status, io.names[1])
        self.time += h
        self.read()

    def read(self) -> None:
        """Refresh ``real`` and ``flags`` from the FMU."""
        self._require_open()
        io = self._io
        status = io.get_real(io.component, self.real_refs, io.counts[1], self.real)
        if status:
            self.check(status, io.names[2])
        status = io.get_flags(io.component, self.flag_refs, io.counts[2], self.flags)
        if status:
            self.check(status, io.names[3])

    @property
    def fmu(self) -> Any:
        """fmpy's instance (FMU2Slave or FMU3Slave), for comparing with fmpy's own methods (tests, benchmarks)."""
        return self._fmu

    def output(self, name: str) -> float:
        """The latest value of one output of REAL_OUTPUTS or BOOLEAN_OUTPUTS by name (from ``real``/``flags``,
        as the last :meth:`read` left them)."""
        if name in _REAL_INDEX:
            return self.real[_REAL_INDEX[name]]
        return float(self.flags[_FLAG_INDEX[name]])

    # -- the plain path through fmpy's own methods (harness.reference) ------------------------------------
    def set_inputs(self, values: Mapping[str, float]) -> None:
        """Set inputs by name through fmpy's list-taking method (fmi2SetReal / fmi3SetFloat64 of each array
        whole: every element of an FMI 3.0 array must be given)."""
        self._require_open()
        arrays: dict[int, list[float]] = {}
        for name, value in values.items():
            element = self.elements[name]
            if element.variable.causality != "input":
                raise ValueError(f"{name} is a {element.variable.causality}, not an input")
            arrays.setdefault(element.variable.valueReference, [math.nan] * element.size)[element.index] = value
        try:
            self._fmi.set_float(self._fmu, list(arrays), [v for vs in arrays.values() for v in vs])
        except FMICallException as e:
            raise FMUCallError(self._explain(e)) from None

    def do_step(self, time: float, h: float) -> None:
        """doStep from ``time`` over h through fmpy's method (it checks the status); ``time`` and the outputs are
        not read: see :meth:`outputs`."""
        self._require_open()
        try:
            self._fmi.do_step(self._fmu, time, h)
        except FMICallException as e:
            raise FMUCallError(self._explain(e)) from None

    def outputs(self) -> dict[str, float]:
        """Every output of REAL_OUTPUTS and BOOLEAN_OUTPUTS by name, read through fmpy's list-taking methods
        (the flags as 0.0 / 1.0)."""
        self._require_open()
        reals = self.get(REAL_OUTPUTS)
        flags = self._fmi.get_boolean(self._fmu, list(self.flag_refs), len(BOOLEAN_OUTPUTS))
        return {**dict(zip(REAL_OUTPUTS, reals, strict=True)),
                **{name: float(f) for name, f in zip(BOOLEAN_OUTPUTS, flags, strict=True)}}  # fmt: skip

    def close(self) -> None:
        """Terminate and free the instance and remove the unpacked FMU."""
        if self._closed:
            return
        self._closed = True
        try:
            self._fmu.terminate()
        except Exception:
            pass
        self._fmu.freeInstance()
        shutil.rmtree(self._unzipdir, ignore_errors=True)

    def __enter__(self) -> Plant:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


Measured = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float],
                 tuple[float, float, float], tuple[Any, Any, Any]]  # fmt: skip
"""What a step loop measures at t_k: (q, qd, tau, pose, saturated), each a triple in joint order (pose: x, y,
theta; tau: the effort applied over the step that ended at t_k; saturated: the flags of that step's command, ints
for FMI 2.0, bools for FMI 3.0)."""


class Stepper:
    """The FMU I/O of one run of ``steps`` communication steps of size h on an open plant, for a step loop.

    It owns the run's output buffers (row k: the outputs after k steps, row 0 the plant's current ones), so every
    step's outputs are recorded where the FMU writes them, with no Python work; :meth:`history` gives each output's
    column by name at the end.  :attr:`advance` is the step: ``advance(tau_cmd)`` sets the commands, calls doStep
    from the plant's time over h, reads the outputs into the next row, checks each status (an error raises
    FMUCallError with the FMI version's function name and the FMU's message) and returns the new
    :data:`Measured`.  It is a closure over prepared ctypes arguments (the cheap form of the four calls, see the
    module docstring), which is why it is an attribute and not a method.

    The plant's ``time``, ``real`` and ``flags`` are left alone while stepping; :meth:`sync` brings them up to
    the last step taken (a loop calls it when it is done, or after every step if something watches the plant).
    """

    def __init__(self, plant: Plant, steps: int, h: float) -> None:
        plant._require_open()
        self.plant, self.steps, self.h = plant, steps, h
        self._real = (fmi2Real * len(REAL_OUTPUTS) * (steps + 1))()
        self._flags = (plant.flags._type_ * len(BOOLEAN_OUTPUTS) * (steps + 1))()
        ctypes.memmove(self._real, plant.real, ctypes.sizeof(plant.real))
        ctypes.memmove(self._flags, plant.flags, ctypes.sizeof(plant.flags))
        self.advance: Callable[[tuple[float, float, float]], Measured]
        self.advance, self._position = self._bind(plant, h)

    def _bind(
        self, plant: Plant, h: float
    ) -> tuple[Callable[[tuple[float, float, float]], Measured], Callable[[], tuple[float, int]]]:
        """``advance`` and a reader of (time, steps taken), sharing the closure's cells."""
        put, do_step, get_real, get_flags, comp, (n_in, n_real, n_flags), names = plant._io
        put_name, step_name, real_name, flags_name = names
        in_refs, real_refs, flag_refs = plant.input_refs, plant.real_refs, plant.flag_refs
        check, tau_cmd, rows, flag_rows = plant.check, plant.tau_cmd, self._real, self._flags
        q1, q2, q3 = (_REAL_INDEX[f"q[{i}]"] for i in (1, 2, 3))
        v1, v2, v3 = (_REAL_INDEX[f"qd[{i}]"] for i in (1, 2, 3))
        t1, t2, t3 = (_REAL_INDEX[f"tau[{i}]"] for i in (1, 2, 3))
        x, y, theta = (_REAL_INDEX[name] for name in ("x", "y", "theta"))
        s1, s2, s3 = (_FLAG_INDEX[f"saturated[{i}]"] for i in (1, 2, 3))
        c_time, c_h = fmi2Real(), fmi2Real(h)
        t = plant.time
        k = 0

        def advance(u: tuple[float, float, float]) -> Measured:
            nonlocal t, k
            tau_cmd[0], tau_cmd[1], tau_cmd[2] = u
            status = put(comp, in_refs, n_in, tau_cmd)
            if status:
                check(status, put_name)
            c_time.value = t
            status = do_step(comp, c_time, c_h, 1)
            if status:
                check(status, step_name)
            t += h
            r = rows[k + 1]
            f = flag_rows[k + 1]
            status = get_real(comp, real_refs, n_real, r)
            if status:
                check(status, real_name)
            status = get_flags(comp, flag_refs, n_flags, f)
            if status:
                check(status, flags_name)
            k += 1
            return (r[q1], r[q2], r[q3]), (r[v1], r[v2], r[v3]), (r[t1], r[t2], r[t3]), (r[x], r[y], r[theta]), (
                f[s1], f[s2], f[s3])

        def position() -> tuple[float, int]:
            return t, k

        return advance, position

    @property
    def time(self) -> float:
        """The time the steps taken reached (each step adds h, as the FMU's communication points do)."""
        return self._position()[0]

    @property
    def taken(self) -> int:
        """The steps taken so far."""
        return self._position()[1]

    def measured(self) -> Measured:
        """What the last step measured (before the first: the plant's outputs), as :attr:`advance` returns it."""
        k = self.taken
        r, f = self._real[k], self._flags[k]

        def real(*names: str) -> tuple[float, float, float]:
            a, b, c = (r[_REAL_INDEX[name]] for name in names)
            return a, b, c

        s1, s2, s3 = (f[_FLAG_INDEX[f"saturated[{i}]"]] for i in (1, 2, 3))
        return (real("q[1]", "q[2]", "q[3]"), real("qd[1]", "qd[2]", "qd[3]"), real("tau[1]", "tau[2]", "tau[3]"),
                real("x", "y", "theta"), (s1, s2, s3))  # fmt: skip

    def history(self, name: str) -> np.ndarray:
        """Output ``name`` (of REAL_OUTPUTS or BOOLEAN_OUTPUTS) after 0, 1, .., :attr:`taken` steps (a copy)."""
        k = self.taken
        if name in _REAL_INDEX:
            table = np.frombuffer(self._real, dtype=np.float64).reshape(self.steps + 1, -1)
            return table[: k + 1, _REAL_INDEX[name]].copy()
        size = ctypes.sizeof(self._flags._type_._type_)
        table = np.frombuffer(self._flags, dtype=np.dtype(f"i{size}")).reshape(self.steps + 1, -1)
        return table[: k + 1, _FLAG_INDEX[name]].copy()

    def sync(self) -> None:
        """Bring the plant's ``time``, ``real`` and ``flags`` up to the last step taken."""
        t, k = self._position()
        plant = self.plant
        ctypes.memmove(plant.real, self._real[k], ctypes.sizeof(plant.real))
        ctypes.memmove(plant.flags, self._flags[k], ctypes.sizeof(plant.flags))
        plant.time = t
