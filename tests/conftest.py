"""Shared fixtures: the FMU under test and its model description (the one source of names and defaults)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.model_description import ModelDescription

from harness.kinematics import Geometry
from harness.plant import fmu_path


@pytest.fixture(scope="session")
def fmu_file() -> Path:
    """The FMU the harness uses: the installed build, or $WALLMO_FMU."""
    return fmu_path()


@pytest.fixture(scope="session")
def model_description(fmu_file: Path) -> ModelDescription:
    """The FMU's parsed modelDescription.xml."""
    return read_model_description(str(fmu_file))


@pytest.fixture(scope="session")
def geom(model_description: ModelDescription) -> Geometry:
    """The arm's geometry and joint limits, read from the model description."""
    return Geometry.from_model_description(model_description)
