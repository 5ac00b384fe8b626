"""The controller FMU's model: a pythonfmu slave whose doStep is one step of harness.interop.ControllerChain.

pythonfmu copies this file into the FMU's resources and the FMU's binary imports it in the host's Python, so it
imports the harness by its absolute name: the host needs Python with the wallmo package installed.  The scenario
the FMU was exported for lies beside it in ``resources/scenario/scenario.toml`` (harness.interop.fmu).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from harness.interop.controller import (
    FLAG_INPUTS,
    REAL_INPUTS,
    ControllerChain,
    ControllerStep,
    StepRefusedError,
    tunable_parameters,
)
from harness.scenario import Scenario, installed_model_description

SCENARIO_RESOURCE = ("scenario", "scenario.toml")
"""Where the scenario lies inside the FMU's resources folder."""


class WallMoController(Fmi2Slave):
    """The paper's controller for the scenario in the resources: inputs the plant's outputs, outputs the command
    and the path, parameters the scenario's key settings (harness.interop.controller.tunable_parameters)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.scenario = Scenario.load(Path(self.resources).joinpath(*SCENARIO_RESOURCE))
        md = installed_model_description()
        plant_vars = {v.name: v for v in md.modelVariables}
        self.description = f"WallMo controller for the scenario {self.scenario.name!r} (step {self.scenario.step} s)"
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=self.scenario.duration, step_size=self.scenario.step
        )
        self.real_in = [0.0] * len(REAL_INPUTS)
        self.flags_in = [False] * len(FLAG_INPUTS)
        self.settings: dict[str, float | str] = tunable_parameters(self.scenario)
        self.chain: ControllerChain | None = None
        self.last: ControllerStep | None = None
        self.t0 = 0.0
        for j, name in enumerate(REAL_INPUTS):
            var = plant_vars[name]
            self.register_variable(Real(
                name, causality=Fmi2Causality.input, description=f"the plant's {name}: {var.description}",
                getter=lambda j=j: self.real_in[j], setter=lambda v, j=j: self.real_in.__setitem__(j, float(v)),
            ), nested=False)  # fmt: skip
        for j, name in enumerate(FLAG_INPUTS):
            self.register_variable(Boolean(
                name, causality=Fmi2Causality.input, variability=Fmi2Variability.discrete,
                description=f"the plant's {name}: {plant_vars[name].description}",
                getter=lambda j=j: self.flags_in[j], setter=lambda v, j=j: self.flags_in.__setitem__(j, bool(v)),
            ), nested=False)  # fmt: skip
        outputs = (
            *((f"tau_cmd[{i}]", f"command of joint {i} (before the first step: the holding effort tau_hold[{i}])",
               lambda i=i: self._output().tau_cmd[i - 1]) for i in (1, 2, 3)),
            ("s", "path parameter (m or rad)", lambda: self._output().s),
            ("sd", "path speed (m/s or rad/s)", lambda: self._output().sd),
            ("x_ref", "reference x = beta(s)[1], m", lambda: self._output().x_ref[0]),
            ("y_ref", "reference y = beta(s)[2], m", lambda: self._output().x_ref[1]),
            ("theta_ref", "reference theta = beta(s)[3], rad", lambda: self._output().x_ref[2]),
            *((f"qd_ref[{i}]", f"joint velocity reference of joint {i}", lambda i=i: self._output().qd_ref[i - 1])
              for i in (1, 2, 3)),
        )  # fmt: skip
        for name, text, getter in outputs:
            self.register_variable(Real(name, causality=Fmi2Causality.output, description=text, getter=getter),
                                   nested=False)  # fmt: skip
        self.register_variable(Integer(
            "i_star", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
            description="joint that sets the path speed (0: the joystick)",
            getter=lambda: self._output().i_star,
        ), nested=False)  # fmt: skip
        for name, value in self.settings.items():
            kind = String if isinstance(value, str) else Real
            self.register_variable(kind(
                name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                description=f"controller setting {name} (the scenario's: {value!r})",
                getter=lambda name=name: self.settings[name],
                setter=lambda v, name=name: self.settings.__setitem__(name, v),
            ), nested=False)  # fmt: skip

    def _output(self) -> ControllerStep:
        """The last step's result; before the first step: at rest, the reference at the tool, the holding effort
        commanded (what the PIDs start from)."""
        if self.last is not None:
            return self.last
        r = self.real_in
        pose = (r[REAL_INPUTS.index("x")], r[REAL_INPUTS.index("y")], r[REAL_INPUTS.index("theta")])
        hold = tuple(r[REAL_INPUTS.index(f"tau_hold[{i}]")] for i in (1, 2, 3))
        return ControllerStep(0.0, 0.0, 0, pose, (0.0, 0.0, 0.0), hold)  # type: ignore[arg-type]

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        self.t0 = float(start_time) if start_time is not None and math.isfinite(start_time) else 0.0

    def exit_initialization_mode(self) -> None:
        # The settings are final here: build the chain, which refuses an unusable one with a message.
        settings = {k: float(v) if not isinstance(v, str) else v for k, v in self.settings.items()}
        self.chain = ControllerChain(self.scenario, settings)

    def do_step(self, current_time: float, step_size: float) -> bool:
        chain = self.chain
        if chain is None:
            raise RuntimeError("doStep before the end of initialisation")
        try:
            chain.check_step(current_time, step_size, self.t0)
        except StepRefusedError as e:
            # An error (the importer may terminate and free the instance), not the fatal an exception becomes.
            self.log(str(e), status=Fmi2Status.error)
            return False
        self.last = chain.step(self.real_in, self.flags_in)
        return True
