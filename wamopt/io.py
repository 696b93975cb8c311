"""Atomic result writing: a file is either absent or complete, never half-written.

Every writer goes to a temporary file in the destination folder and renames it into place
(``os.replace`` is atomic on POSIX within one file system).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from wamopt.errors import InputError

__all__ = [
    "file_mode",
    "read_toml",
    "stage_file",
    "write_atomic",
    "write_csv",
    "write_csv_to",
    "write_json",
    "write_json_to",
    "write_text",
]


def read_toml(
    path: str | os.PathLike, *, what: str, error: type[InputError] = InputError
) -> dict[str, Any]:
    """Parse a TOML file; a missing file, a syntax error (with line and column) or bad
    encoding raises ``error`` naming the file (``what`` names the argument when missing)."""
    p = Path(path)
    if not p.is_file():
        raise error(what, "an existing TOML file", str(p), detail="not found")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise error(str(p), "valid TOML", detail=str(exc)) from None
    except UnicodeDecodeError:
        raise error(str(p), "a UTF-8 text file", detail="cannot decode") from None


def stage_file(
    path: str | os.PathLike, write: Callable[[IO[Any]], None], *, binary: bool = False
) -> Path:
    """Call ``write(fh)`` on a new temporary file next to ``path`` (``.NAME.XXXX.tmp``) and
    return its path; on an error it is removed. The file gets the mode of a plainly created
    one (0666 less the umask), not mkstemp's 0600."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, file_mode())
        with os.fdopen(
            fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})
        ) as fh:
            write(fh)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return Path(tmp)


def write_atomic(
    path: str | os.PathLike, write: Callable[[IO[Any]], None], *, binary: bool = False
) -> Path:
    """Call ``write(fh)`` on a temporary file next to ``path``, then rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = stage_file(path, write, binary=binary)
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` atomically."""
    return write_atomic(path, lambda fh: fh.write(text))


def _to_jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def file_mode(mode: int = 0o666) -> int:
    """``mode`` less the process umask: the mode a plainly created file gets."""
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


def write_json_to(fh: IO[str], data: Any) -> None:
    """Write ``data`` (numpy arrays allowed) to ``fh`` as indented JSON."""
    fh.write(json.dumps(data, indent=2, default=_to_jsonable) + "\n")


def write_csv_to(fh: IO[str], array: np.ndarray, header: list[str]) -> None:
    """Write a 2-D array with a header row to ``fh`` as CSV."""
    array = np.asarray(array, dtype=float)
    np.savetxt(fh, array, delimiter=",", header=",".join(header), comments="")


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` (numpy arrays allowed) as indented JSON, atomically."""
    return write_atomic(path, lambda fh: write_json_to(fh, data))


def write_csv(path: str | os.PathLike, array: np.ndarray, header: list[str]) -> Path:
    """Write a 2-D array with a header row as CSV, atomically."""
    return write_atomic(path, lambda fh: write_csv_to(fh, array, header))
