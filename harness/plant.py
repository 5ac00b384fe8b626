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

The step loop's four calls go straight to the shared library with prepared ctypes arguments (:class:`StepCalls`):
fmpy's ``fmi2*``/``fmi3*`` methods are Python wrappers that look the function up, convert every argument through
``argtypes`` and check the status, which costs more than the C model's step itself.  Their status is checked here
instead (:meth:`Plant.check`).  For FMI 2.0 the StepCalls functions are the library's fmi2SetReal, fmi2DoStep,
fmi2GetReal and fmi2GetBoolean themselves.  For FMI 3.0 they are small closures with the same signatures that call
the library's fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64 and fmi3GetBoolean with prepared ctypes arguments (the
value counts, doStep's output flags) and check the status under the FMI 3.0 name; a loop written for FMI 2.0
(harness.master.simulate) runs unchanged on either, its flag buffers of the version's Boolean type
(Plant.flags' element type: fmi2Boolean, a C int, or fmi3Boolean, a C bool).
"""

from __future__ import annotations

import copy
import ctypes
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from types import TracebackType
from typing import Any, ClassVar, NamedTuple, NoReturn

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
    "Plant",
    "Q",
    "StepCalls",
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

# Offsets into Plant.real, for the step loop.
Q, QD, TAU, TAU_HOLD, POSE = 0, 3, 6, 9, 12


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


class StepCalls(NamedTuple):
    """The raw C functions of one FMU instance and their prepared arguments, for a step loop that calls them
    itself: ``set_real(component, input_vr, n_inputs, values)``, ``do_step(component, time, h, 1)`` (time and h
    as :data:`fmi2Real` objects), ``get_real(component, real_vr, n_real, values)`` and ``get_boolean(component,
    flag_vr, n_flags, values)``, ``values`` laid out (and typed) as Plant.tau_cmd, Plant.real and Plant.flags.
    Each returns the status as an int; pass a nonzero one to ``check``.  Step loops unpack the fields in their
    order (master.simulate, bench), so keep it.

    ``n_inputs``, ``n_real`` and ``n_flags`` count value references: for FMI 2.0 one per value (3, 15, 6), for
    FMI 3.0 one per variable, an array being one (tau_cmd; q, qd, tau, tau_hold, x, y, theta; saturated,
    at_limit: 1, 7, 2).  The FMI 3.0 functions supply the value counts themselves and check their status (an
    error raises FMUCallError naming the fmi3 function).

    The functions have no ``argtypes``: every argument must already be a ctypes object (or an int), which is what
    makes them cheap.  They are only valid while the plant is open.
    """

    component: ctypes.c_void_p
    set_real: Callable[..., int]
    do_step: Callable[..., int]
    get_real: Callable[..., int]
    get_boolean: Callable[..., int]
    input_vr: ctypes.Array
    n_inputs: ctypes.c_size_t
    real_vr: ctypes.Array
    n_real: ctypes.c_size_t
    flag_vr: ctypes.Array
    n_flags: ctypes.c_size_t
    check: Callable[[int, str], None]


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

    def step_functions(
        self, dll: ctypes.CDLL, n_values: tuple[int, int, int], check: Callable[[int, str], None],
        fail: Callable[[str], NoReturn],
    ) -> tuple[Callable[..., int], Callable[..., int], Callable[..., int], Callable[..., int]]:  # fmt: skip
        """set_real, do_step, get_real and get_boolean with the signatures of :class:`StepCalls`; ``n_values``
        counts the values of inputs, Real outputs and flags."""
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

    def step_functions(
        self, dll: ctypes.CDLL, n_values: tuple[int, int, int], check: Callable[[int, str], None],
        fail: Callable[[str], NoReturn],
    ) -> tuple[Callable[..., int], Callable[..., int], Callable[..., int], Callable[..., int]]:  # fmt: skip
        # Fresh function pointers (dll[name], not dll.name: fmpy has set argtypes on those and keeps using them).
        set_real, do_step, get_real, get_boolean = (dll[name] for name in self.functions)
        return set_real, do_step, get_real, get_boolean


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

    def step_functions(
        self, dll: ctypes.CDLL, n_values: tuple[int, int, int], check: Callable[[int, str], None],
        fail: Callable[[str], NoReturn],
    ) -> tuple[Callable[..., int], Callable[..., int], Callable[..., int], Callable[..., int]]:  # fmt: skip
        set_name, step_name, get_name, boolean_name = self.functions
        set_float64, do_step3, get_float64, get_boolean3 = (dll[name] for name in self.functions)
        n_in, n_real, n_flags = (ctypes.c_size_t(n) for n in n_values)
        terminate = fmi3Boolean()
        event_handling, early_return, last_time = fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        p_event, p_terminate, p_early, p_last = (
            ctypes.pointer(event_handling), ctypes.pointer(terminate), ctypes.pointer(early_return),
            ctypes.pointer(last_time),
        )  # fmt: skip

        def set_real(
            component: ctypes.c_void_p, refs: ctypes.Array, n_refs: ctypes.c_size_t, values: ctypes.Array
        ) -> int:
            status = set_float64(component, refs, n_refs, values, n_in)
            if status:
                check(status, set_name)
            return status

        def do_step(component: ctypes.c_void_p, time: fmi3Float64, h: fmi3Float64, no_prior: int) -> int:
            status = do_step3(component, time, h, no_prior, p_event, p_terminate, p_early, p_last)
            if status:
                check(status, step_name)
            if terminate.value:
                fail(f"{step_name} asked to terminate the simulation (last successful time {last_time.value!r})")
            return status

        def get_real(
            component: ctypes.c_void_p, refs: ctypes.Array, n_refs: ctypes.c_size_t, values: ctypes.Array
        ) -> int:
            status = get_float64(component, refs, n_refs, values, n_real)
            if status:
                check(status, get_name)
            return status

        def get_boolean(
            component: ctypes.c_void_p, refs: ctypes.Array, n_refs: ctypes.c_size_t, values: ctypes.Array
        ) -> int:
            status = get_boolean3(component, refs, n_refs, values, n_flags)
            if status:
                check(status, boolean_name)
            return status

        return set_real, do_step, get_real, get_boolean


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
    and BOOLEAN_OUTPUTS (``flags`` of the version's C Boolean, fmi2Boolean or fmi3Boolean); the step loop indexes
    them with the offsets Q, QD, TAU, TAU_HOLD, POSE.  ``calls`` holds the raw FMI functions for a loop that calls them
    itself (master.simulate); such a loop keeps ``time``, ``real`` and ``flags`` up to date when it is done.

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

        self._input_vr = self._vr_array(INPUTS, "input")
        self._real_vr = self._vr_array(REAL_OUTPUTS, "output")
        self._flag_vr = self._vr_array(BOOLEAN_OUTPUTS, "output")
        self.tau_cmd = (fmi2Real * len(INPUTS))()
        self.real = (fmi2Real * len(REAL_OUTPUTS))()
        self.flags = (self._fmi.boolean * len(BOOLEAN_OUTPUTS))()
        set_real, do_step, get_real, get_boolean = self._fmi.step_functions(
            self._fmu.dll, (len(INPUTS), len(REAL_OUTPUTS), len(BOOLEAN_OUTPUTS)), self.check, self._fail
        )
        self.calls = StepCalls(
            component=ctypes.c_void_p(self._fmu.component),
            set_real=set_real,
            do_step=do_step,
            get_real=get_real,
            get_boolean=get_boolean,
            input_vr=self._input_vr,
            n_inputs=ctypes.c_size_t(len(self._input_vr)),
            real_vr=self._real_vr,
            n_real=ctypes.c_size_t(len(self._real_vr)),
            flag_vr=self._flag_vr,
            n_flags=ctypes.c_size_t(len(self._flag_vr)),
            check=self.check,
        )
        self._names = self._fmi.functions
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
        c = self.calls
        status = c.set_real(c.component, c.input_vr, c.n_inputs, t)
        if status:
            self.check(status, self._names[0])

    def step(self, h: float) -> None:
        """Advance the FMU by one communication step h and read its outputs.

        Raises FMUCallError with the FMU's message when the step is refused.
        """
        self._require_open()
        c = self.calls
        self._c_time.value = self.time
        self._c_h.value = h
        status = c.do_step(c.component, self._c_time, self._c_h, 1)
        if status:
            self.check(status, self._names[1])
        self.time += h
        self.read()

    def read(self) -> None:
        """Refresh ``real`` and ``flags`` from the FMU."""
        self._require_open()
        c = self.calls
        status = c.get_real(c.component, c.real_vr, c.n_real, self.real)
        if status:
            self.check(status, self._names[2])
        status = c.get_boolean(c.component, c.flag_vr, c.n_flags, self.flags)
        if status:
            self.check(status, self._names[3])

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
