"""Loop analysis and tuning of the joint velocity PIDs."""

__all__: list[str] = []  # the modules are imported by name (harness.tuning.loops, ...)
