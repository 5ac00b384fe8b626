"""Files written whole or not at all: each output goes to a temporary file beside its destination and is renamed
onto it when complete, so that an error or Ctrl-C never leaves a partial file where a result belongs."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = [
    "MAX_INPUT_BYTES", "PART_SUFFIX", "InputFileError", "Interrupted", "absolute", "read_text", "replacing",
    "shipped_file", "shipped_names", "write_text",
]  # fmt: skip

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


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` whole or not at all (:func:`replacing`); returns the path."""
    path = Path(path)
    with replacing(path) as tmp:
        tmp.write_text(text)
    return path


def shipped_names(folder: str) -> list[str]:
    """The names (without ``.toml``) of the TOML files shipped in the package's data folder ``folder``
    (``harness/<folder>/*.toml``), sorted."""
    from importlib import resources

    files = resources.files("harness").joinpath(folder)
    if not files.is_dir():
        return []
    return sorted(p.name[: -len(".toml")] for p in files.iterdir() if p.is_file() and p.name.endswith(".toml"))


def shipped_file(folder: str, name: str) -> Path:
    """The path of the shipped ``harness/<folder>/<name>.toml``."""
    from importlib import resources

    return Path(str(resources.files("harness").joinpath(folder).joinpath(f"{name}.toml")))


class Interrupted(Exception):  # noqa: N818 (Ctrl-C, not an error)
    """Ctrl-C while a command wrote its outputs: the files it had finished (the command line names them)."""

    def __init__(self, kept: list[Path]) -> None:
        super().__init__()
        self.kept = kept


def absolute(path: str | os.PathLike[str]) -> Path:
    """``path`` made absolute and normalised without following symbolic links (``Path.resolve`` raises on a link
    loop; the file's own check, :func:`read_text`, then names the problem)."""
    return Path(os.path.abspath(path))


MAX_INPUT_BYTES = 4 * 1024 * 1024
"""The largest input file read (scenario, gains, sweep, joystick CSV): 4 MiB, a hundred times the largest shipped
one; a larger file is refused before it is read."""


class InputFileError(ValueError):
    """An input file that cannot be read as text: the message names the file and why."""


def read_text(path: str | os.PathLike[str], label: str = "", limit: int = MAX_INPUT_BYTES) -> str:
    """The text of a regular UTF-8 file of at most ``limit`` bytes (a leading byte-order mark dropped).

    Anything else is refused with one line naming ``label`` (default: the path): a missing file, a folder, a device
    or a pipe (which would never end), a file too large, one that cannot be read, text that is not UTF-8."""
    where = label or str(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputFileError(f"{where}: no such file") from None
    except OSError as e:  # a symlink loop, a name too long, a folder without permission
        raise InputFileError(f"{where}: cannot be read: {e.strerror or e}") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputFileError(f"{where}: is a folder, expected a file")
    if not stat.S_ISREG(info.st_mode):
        raise InputFileError(f"{where}: not a regular file (a device, pipe or socket)")
    if info.st_size > limit:
        raise InputFileError(f"{where}: {info.st_size} bytes, more than the {limit} an input file may have")
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except OSError as e:
        raise InputFileError(f"{where}: cannot be read: {e.strerror or e}") from None
    if len(data) > limit:  # it grew after the size check
        raise InputFileError(f"{where}: more than the {limit} bytes an input file may have")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputFileError(f"{where}: not UTF-8 text (byte {e.start})") from None
