"""The closed loop outside the Python master: the controller as a Co-Simulation FMU (:mod:`.fmu`, built with
pythonfmu from :class:`.controller.ControllerChain`) and the plant and controller as an SSP package
(:mod:`.ssp`).  Needs the ``[interop]`` extra (pythonfmu; libcosimpy to run the package in libcosim)."""
