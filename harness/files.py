"""Files written whole or not at all: each output goes to a temporary file beside its destination and is renamed
onto it when complete, so that an error or Ctrl-C never leaves a partial file where a result belongs."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["PART_SUFFIX", "Interrupted", "replacing"]

PART_SUFFIX = ".part"
"""Marks a file being written: ``run.part.csv`` becomes ``run.csv`` when it is complete (the real suffix stays last,
so writers that pick the format by it, such as Pillow's, still do)."""


@contextmanager
def replacing(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` when the block ends normally, removed
    when it raises (KeyboardInterrupt included).  A rename within one folder is atomic, so a reader sees the old
    file or the whole new one."""
    path = Path(path)
    tmp = path.with_name(f"{path.stem}{PART_SUFFIX}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class Interrupted(Exception):  # noqa: N818 (Ctrl-C, not an error)
    """Ctrl-C while a command wrote its outputs: the files it had finished (the command line names them)."""

    def __init__(self, kept: list[Path]) -> None:
        super().__init__()
        self.kept = kept
