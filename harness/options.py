"""Value types of the ``wallmo`` command line's options: a bad value is a usage error naming the option and what
was typed (argparse prints it with the usage line and exits 2)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["between", "positive", "positive_int"]


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive(text: str) -> float:
    """A finite number > 0 (a step, a duration, a time limit)."""
    value = _number(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """A whole number >= 1 (a count)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return value


def between(lo: float, hi: float, unit: str) -> Callable[[str], float]:
    """A finite number in the open interval (lo, hi) (a margin: a phase margin in deg, a gain margin in dB)."""

    def parse(text: str) -> float:
        value = _number(text)
        if not lo < value < hi:
            below = f" and below {hi:g}" if math.isfinite(hi) else ""
            raise argparse.ArgumentTypeError(f"must be above {lo:g}{below} {unit}, got {text!r}")
        return value

    return parse
