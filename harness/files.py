"""Files written whole or not at all: each output goes to a temporary file beside its destination and is renamed
onto it when complete, so that an error or Ctrl-C never leaves a partial file where a result belongs."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["PART_SUFFIX", "replacing"]

PART_SUFFIX = ".part"
"""The suffix of a file being written (renamed away when it is complete)."""


@contextmanager
def replacing(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` when the block ends normally, removed
    when it raises (KeyboardInterrupt included).  A rename within one folder is atomic, so a reader sees the old
    file or the whole new one."""
    path = Path(path)
    tmp = path.with_name(path.name + PART_SUFFIX)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
