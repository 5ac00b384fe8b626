"""A sweep's results folder: ``results.csv`` written a whole row at a time, and what a resumed sweep finds there.

Each finished case is appended as one line in one ``write`` to a file opened for appending, and flushed to the
disk, so a kill (of the sweep, a worker, the machine) leaves at most the last line torn.  Reading the file back
(:meth:`ResultsFile.open`) drops a torn or malformed last line, so that case runs again; ``manifest.json`` records
which sweep the folder belongs to (its file's digest and its columns), so a folder is never resumed with another
sweep's cases.  When the sweep is complete the file is rewritten in case order (to a temporary file, then renamed),
so an interrupted and resumed sweep ends with the same file as one that ran straight through.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..files import replacing
from ..scenario import ScenarioError

__all__ = ["ResultsFile", "format_value", "parse_value"]

RESULTS = "results.csv"
MANIFEST = "manifest.json"


def format_value(v: Any) -> str:
    """A value as results.csv holds it: floats exactly (repr), booleans as true / false, None as empty."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def parse_value(text: str) -> Any:
    """The inverse of :func:`format_value` for the metric columns (numbers, booleans, empty)."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


def _line(columns: list[str], row: Mapping[str, Any]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([format_value(row.get(c)) for c in columns])
    return buf.getvalue()


class ResultsFile:
    """``DIR/results.csv`` of one sweep (module docstring); ``done`` maps case index to its row (strings)."""

    def __init__(self, folder: Path, columns: list[str], done: dict[int, dict[str, str]]) -> None:
        self.folder = folder
        self.path = folder / RESULTS
        self.columns = columns
        self.done = done
        self._fd: int | None = None

    @classmethod
    def open(cls, folder: Path, columns: list[str], identity: Mapping[str, Any]) -> ResultsFile:
        """The results of ``folder``, for a sweep of ``identity`` (name, digest, cases): created if absent; if it
        holds another sweep's results, ScenarioError."""
        if folder.exists() and not folder.is_dir():
            raise ScenarioError(f"--out {folder}: exists and is not a folder")
        folder.mkdir(parents=True, exist_ok=True)
        manifest = folder / MANIFEST
        mine = {**identity, "columns": columns}
        if manifest.is_file():
            try:
                theirs = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                theirs = None
            if theirs != mine:
                raise ScenarioError(
                    f"--out {folder}: holds the results of another sweep (or another version of this one); "
                    "give another --out, or remove the folder to start again"
                )
        else:
            with replacing(manifest) as tmp:
                tmp.write_text(json.dumps(mine, indent=1), encoding="utf-8")
        done: dict[int, dict[str, str]] = {}
        path = folder / RESULTS
        if path.is_file():
            text = path.read_text(encoding="utf-8")
            lines = text.splitlines(keepends=True)
            if lines and not lines[-1].endswith("\n"):
                lines.pop()  # torn by a kill: that case runs again
            rows = list(csv.reader(lines))
            if rows and rows[0] != columns:
                raise ScenarioError(f"{path}: its header is not this sweep's columns; give another --out")
            good = lines[:1]
            for line, fields in zip(lines[1:], rows[1:], strict=True):
                if len(fields) != len(columns) or not fields[0].isdigit():
                    break  # a malformed row can only be the last one written: drop it and what follows
                done[int(fields[0])] = dict(zip(columns, fields, strict=True))
                good.append(line)
            if len(good) != len(lines) or text != "".join(good):
                with replacing(path) as tmp:
                    tmp.write_text("".join(good), encoding="utf-8")
        results = cls(folder, columns, done)
        results._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        if os.fstat(results._fd).st_size == 0:
            results._write(_line(columns, {c: c for c in columns}))
        return results

    def _write(self, line: str) -> None:
        assert self._fd is not None
        data = line.encode("utf-8")
        os.write(self._fd, data)
        os.fsync(self._fd)

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one finished case as one whole line."""
        line = _line(self.columns, row)
        self._write(line)
        self.done[int(row["case"])] = dict(zip(self.columns, next(csv.reader([line])), strict=True))

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def finish(self) -> None:
        """Rewrite the file in case order (atomically) and close it."""
        self.close()
        with replacing(self.path) as tmp, tmp.open("w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(self.columns)
            for k in sorted(self.done):
                w.writerow([self.done[k][c] for c in self.columns])
            f.flush()
            os.fsync(f.fileno())


def rows_equal(a: Mapping[str, str], b: Mapping[str, str], ignore: tuple[str, ...] = ("wall_time",)) -> bool:
    """Two results rows equal in every column but ``ignore``."""
    return all(a[k] == b[k] for k in a if k not in ignore) and a.keys() == b.keys()


def finite(text: str) -> float:
    """A metric column as a float (NaN for empty or text)."""
    v = parse_value(text)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan
