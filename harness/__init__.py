"""WallMo co-simulation harness: the paper's controller (Sloth and Pedersen, IFAC 2017) as an FMI master.

The data flow of one communication step, module by module:
joystick -> generators (path parameter) -> primitives (reference) -> controllers (operational-space control and
joint PIDs) -> plant (the arm FMU through fmpy).
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
