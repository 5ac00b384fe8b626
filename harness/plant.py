"""The arm FMU seen from Python: fmpy loads and initialises it, the step loop calls its C functions directly.

Every value reference comes from the FMU's modelDescription.xml, looked up by variable name; the names are the
FMU's interface (fmu_src/variables.h).

The step loop's four calls (fmi2SetReal, fmi2DoStep, fmi2GetReal, fmi2GetBoolean) go straight to the shared
library with prepared ctypes arguments (:class:`StepCalls`): fmpy's ``fmi2*`` methods are Python wrappers that
look the function up, convert every argument through ``argtypes`` and check the status, which costs more than the
C model's step itself.  Their status is checked here instead (:meth:`Plant.check`).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from types import TracebackType
from typing import NamedTuple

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
from fmpy.model_description import ModelDescription, ScalarVariable

FMU_ENV = "WALLMO_FMU"
"""Environment variable that points the harness at another build of the FMU."""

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


def fmu_path() -> Path:
    """The FMU file: $WALLMO_FMU if set, else the one built and installed with the package."""
    override = os.environ.get(FMU_ENV)
    if override:
        path = Path(override)
        if not path.is_file():
            raise FileNotFoundError(f"{FMU_ENV}={override} is not a file")
        return path
    path = Path(str(resources.files("harness").joinpath("WallMo.fmu")))
    if not path.is_file():
        raise FileNotFoundError(
            f"no WallMo.fmu beside the harness package ({path}); `pip install .` builds and installs it, "
            f"or point {FMU_ENV} at a build"
        )
    return path


def variables_by_name(md: ModelDescription) -> dict[str, ScalarVariable]:
    """The model description's variables keyed by name."""
    return {v.name: v for v in md.modelVariables}


def start_values(md: ModelDescription, causality: str = "parameter") -> dict[str, float]:
    """Start values of every variable of one causality (parameters by default) as floats."""
    return {v.name: float(v.start) for v in md.modelVariables if v.causality == causality and v.start is not None}


class FMUCallError(RuntimeError):
    """An FMI call returned an error status; the message carries what the FMU logged."""


_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
WARNING = 1
"""fmi2Warning: the highest status that is not an error (fmpy's rule too)."""


class StepCalls(NamedTuple):
    """The raw C functions of one FMU instance and their prepared arguments, for a step loop that calls them
    itself: ``set_real(component, input_vr, n_inputs, values)``, ``do_step(component, time, h, 1)`` (time and h
    as :data:`fmi2Real` objects), ``get_real(component, real_vr, n_real, values)`` and ``get_boolean(component,
    flag_vr, n_flags, values)``.  Each returns the fmi2Status as an int; pass a nonzero one to ``check``.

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


def make_callbacks(sink: Callable[[str], None]) -> fmi2CallbackFunctions:
    """FMI 2.0 callbacks of one instance whose logger hands each message to ``sink``; keep the result alive as
    long as the instance.

    The WallMo FMU passes every message as a format without arguments, its '%' doubled (fmu_src/fmi2.c), so the
    logger undoes the doubling itself.  fmpy's C logger proxy is not used: it keeps one process-wide target,
    which would send every instance's messages to the newest one and call a freed callback once that is gone.
    """

    def logger(env: object, name: bytes, status: int, category: bytes, message: bytes) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        text = message.decode(errors="replace").replace("%%", "%")
        sink(f"[{label}] {category.decode(errors='replace')}: {text}")

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks


class Plant:
    """One Co-Simulation instance of the arm, initialised and ready to step.

    ``real`` and ``flags`` are ctypes arrays refreshed by :meth:`step` and :meth:`read`, laid out as REAL_OUTPUTS
    and BOOLEAN_OUTPUTS; the step loop indexes them with the offsets Q, QD, TAU, TAU_HOLD, POSE.  ``calls`` holds
    the raw FMI functions for a loop that calls them itself (master.simulate); such a loop keeps ``time``,
    ``real`` and ``flags`` up to date when it is done.
    """

    def __init__(
        self,
        path: Path | str | None = None,
        parameters: Mapping[str, float] | None = None,
        start_time: float = 0.0,
        instance_name: str = "wallmo",
        logger: Callable[[str], None] | None = None,
    ) -> None:
        """Load, instantiate and initialise the FMU at ``path`` (default: :func:`fmu_path`) with ``parameters``
        set by name; ``logger`` also receives each message the FMU logs (they are kept in ``log``)."""
        self.path = Path(path) if path is not None else fmu_path()
        self.model_description = read_model_description(str(self.path))
        self.variables = variables_by_name(self.model_description)
        self.log: list[str] = []
        self._sink = logger
        self._callbacks = make_callbacks(self._record)
        self._unzipdir = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix="wallmo-fmu-"))
        self._fmu = FMU2Slave(
            guid=self.model_description.guid,
            unzipDirectory=self._unzipdir,
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self._closed = False
        self._fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        self.time = float(start_time)
        try:
            self._fmu.setupExperiment(startTime=self.time)
            if parameters:
                self.set_parameters(parameters)
            self._fmu.enterInitializationMode()
            self._fmu.exitInitializationMode()
        except FMICallException as e:
            self.close()
            raise FMUCallError(self._explain(e)) from None
        except Exception:
            self.close()
            raise

        self._input_vr = self._vr_array(INPUTS, "input")
        self._real_vr = self._vr_array(REAL_OUTPUTS, "output")
        self._flag_vr = self._vr_array(BOOLEAN_OUTPUTS, "output")
        self.tau_cmd = (fmi2Real * len(INPUTS))()
        self.real = (fmi2Real * len(REAL_OUTPUTS))()
        self.flags = (fmi2Boolean * len(BOOLEAN_OUTPUTS))()
        # Fresh function pointers from the library (dll[name], not dll.name: fmpy has set argtypes on those and
        # keeps using them), called with ctypes objects only.
        dll = self._fmu.dll
        self.calls = StepCalls(
            component=ctypes.c_void_p(self._fmu.component),
            set_real=dll["fmi2SetReal"],
            do_step=dll["fmi2DoStep"],
            get_real=dll["fmi2GetReal"],
            get_boolean=dll["fmi2GetBoolean"],
            input_vr=self._input_vr,
            n_inputs=ctypes.c_size_t(len(INPUTS)),
            real_vr=self._real_vr,
            n_real=ctypes.c_size_t(len(REAL_OUTPUTS)),
            flag_vr=self._flag_vr,
            n_flags=ctypes.c_size_t(len(BOOLEAN_OUTPUTS)),
            check=self.check,
        )
        self._c_time = fmi2Real()
        self._c_h = fmi2Real()
        self.read()

    def _record(self, message: str) -> None:
        self.log.append(message)
        if self._sink is not None:
            self._sink(message)

    def _explain(self, error: FMICallException) -> str:
        """The failed call and the FMU's last message."""
        return f"{error} {self.log[-1] if self.log else ''}".strip()

    def check(self, status: int, function: str) -> None:
        """Raise FMUCallError, with the FMU's last logged message, if ``status`` returned by ``function`` is worse
        than fmi2Warning."""
        if status > WARNING or status < 0:
            raise FMUCallError(self._explain(FMICallException(function=function, status=status)))

    def _require_open(self) -> None:
        if self._closed:
            raise ValueError(f"the plant {self.path.name} is closed")

    def _vr_array(self, names: Sequence[str], causality: str) -> ctypes.Array:
        refs = []
        for name in names:
            var = self.variables.get(name)
            if var is None or var.causality != causality:
                raise ValueError(f"the FMU {self.path} has no {causality} named {name}")
            refs.append(var.valueReference)
        return (fmi2ValueReference * len(refs))(*refs)

    def set_parameters(self, parameters: Mapping[str, float]) -> None:
        """Set parameters by name before initialisation; unknown names and non-parameters are refused."""
        for name, value in parameters.items():
            var = self.variables.get(name)
            if var is None:
                raise ValueError(f"the FMU has no variable {name!r}")
            if var.causality != "parameter":
                raise ValueError(f"{name} is a {var.causality}, not a parameter")
            self._fmu.setReal([var.valueReference], [float(value)])

    def get(self, names: Sequence[str]) -> list[float]:
        """Any Real variables by name (parameters, calculated parameters, outputs, locals); not for the step loop."""
        return self._fmu.getReal([self.variables[n].valueReference for n in names])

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
            self.check(status, "fmi2SetReal")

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
            self.check(status, "fmi2DoStep")
        self.time += h
        self.read()

    def read(self) -> None:
        """Refresh ``real`` and ``flags`` from the FMU."""
        self._require_open()
        c = self.calls
        status = c.get_real(c.component, c.real_vr, c.n_real, self.real)
        if status:
            self.check(status, "fmi2GetReal")
        status = c.get_boolean(c.component, c.flag_vr, c.n_flags, self.flags)
        if status:
            self.check(status, "fmi2GetBoolean")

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
