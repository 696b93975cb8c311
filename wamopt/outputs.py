"""Where wamopt may write: the one output-safety rule of ``wamopt run``, ``demo``, ``sweep``
and ``view``.

wamopt never deletes or replaces anything it did not write:

* An **output folder** (``--out``) is used only if it is new, empty, or already holds a
  wamopt result of the same kind, recognised by the ``format`` field of its manifest
  (``result.json`` of a run, ``summary.json`` of the demo, ``sweep.json`` of a sweep). In
  such a folder only the files a result consists of are replaced; anything else in it is
  left alone.
* An **output file** (``view --html``, ``view --screenshot``) replaces an existing file only
  if wamopt wrote it (a ``generator`` meta tag in a page, a ``Generator`` text chunk in a PNG).
* Anything else — a non-empty foreign folder, a file where a folder is wanted, a place that
  cannot be written — is refused **before any work starts** with an :class:`OutputError`
  (exit status 2), and nothing is touched.

A result is written in two phases under an exclusive lock on the folder (``flock``): every
file is first staged under a temporary name (``.NAME.XXXX.tmp``) next to its final place,
then all are renamed into place, the manifest last, with SIGINT/SIGTERM held off for those
few renames. So concurrent writers to one folder serialise and the last one wins whole; a
run killed while staging leaves only temporary files of its own, which the next write into
the same place removes. Files get the user's umask (like any file a program creates).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
import signal
import struct
import tempfile
import threading
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from wamopt.errors import OutputError
from wamopt.io import stage_file

__all__ = [
    "DEMO",
    "RUN",
    "SWEEP",
    "OutputError",
    "ResultKind",
    "ResultWriter",
    "check_output_dir",
    "check_output_file",
    "mark_html",
    "mark_png",
    "open_result_dir",
    "signals_held",
]


@dataclass(frozen=True)
class ResultKind:
    """One kind of result folder.

    Attributes
    ----------
    label : str
        What the folder holds, for messages (``"a wamopt run result"``).
    manifest : str
        The JSON file whose ``format`` field marks the folder as this kind's.
    format_prefix : str
        Prefix of that ``format`` value (the version follows it).
    files : frozenset of str
        Every top-level file a result of this kind consists of (the manifest included);
        the only names a rewrite replaces or removes.
    """

    label: str
    manifest: str
    format_prefix: str
    files: frozenset[str]


RUN = ResultKind(
    "a wamopt run result",
    "result.json",
    "wamopt-result/",
    frozenset(
        {
            "result.json",
            "path_initial.csv",
            "path_collision_free_start.csv",
            "path_optimized.csv",
            "q_initial.csv",
            "q_optimized.csv",
            "optimization.png",
        }
    ),
)
DEMO = ResultKind(
    "a wamopt demo result",
    "summary.json",
    "wamopt-demo/",
    frozenset(
        {
            "summary.json",
            "path_lte.csv",
            "path_arap.csv",
            "path_multires.csv",
            "path_original.csv",
            "spatial_comparison.png",
        }
    ),
)
#: A sweep folder's records are written one by one as points finish (``wamopt.sweep``);
#: the folder rule here only decides whether the folder may be used at all.
SWEEP = ResultKind(
    "a wamopt sweep",
    "sweep.json",
    "wamopt-sweep/",
    frozenset({"sweep.json", "report.md", "report.html"}),
)

_TEMP = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]+\.tmp$")
_PROBE_PREFIX = ".wamopt-probe-"


def _own_temp(name: str, kind: ResultKind) -> bool:
    """A temporary file a (killed) write of ``kind`` left behind, or a writability probe."""
    m = _TEMP.match(name)
    return (m is not None and m["name"] in kind.files) or name.startswith(_PROBE_PREFIX)


def _holds(folder: Path, kind: ResultKind) -> bool:
    """Whether ``folder``'s manifest marks it as a result of ``kind``."""
    manifest = folder / kind.manifest
    try:
        if not manifest.is_file() or manifest.is_symlink():
            return False
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # unreadable or not JSON: not ours
        return False
    fmt = doc.get("format") if isinstance(doc, dict) else None
    return isinstance(fmt, str) and fmt.startswith(kind.format_prefix)


def _probe_writable(folder: Path, argument: str, shown: str) -> None:
    """Create and remove a temporary folder in ``folder``: the only sure test of writing
    (permission bits do not bind root, and read-only mounts ignore them)."""
    try:
        os.rmdir(tempfile.mkdtemp(dir=folder, prefix=_PROBE_PREFIX))
    except OSError as exc:
        raise OutputError(
            argument, "a place wamopt can write", shown, detail=exc.strerror or str(exc)
        ) from None


def _absolute(path: str | os.PathLike) -> Path:
    """``path`` with ``~`` expanded, made absolute without resolving symlinks."""
    return Path(os.path.abspath(Path(path).expanduser()))


def _existing_ancestor(path: Path) -> Path:
    for parent in path.parents:
        if parent.exists():
            return parent
    return Path("/")  # pragma: no cover - the root always exists


def check_output_dir(path: str | os.PathLike, kind: ResultKind, *, argument: str = "--out") -> Path:
    """Check, before any work, that a result of ``kind`` may be written into ``path``.

    Returns the absolute path. Raises :class:`OutputError` if ``path`` is a file, a
    non-empty folder that does not hold a result of ``kind``, or not writable. Nothing is
    created or changed.
    """
    shown = str(path)
    out = _absolute(path)
    if out.exists():
        if not out.is_dir():
            raise OutputError(argument, "a folder", shown, detail="it is an existing file")
        try:
            others = [e for e in os.listdir(out) if not _own_temp(e, kind)]
        except OSError as exc:
            raise OutputError(
                argument, "a folder wamopt can read", shown, detail=exc.strerror
            ) from None
        if others and not _holds(out, kind):
            raise OutputError(
                argument,
                f"a new or empty folder, or one holding {kind.label}",
                shown,
                detail=f"it holds {len(others)} other entries; wamopt replaces only its own "
                "results",
            )
        _probe_writable(out, argument, shown)
    else:
        parent = _existing_ancestor(out)
        if not parent.is_dir():
            raise OutputError(
                argument, "a path whose parents are folders", shown, detail=f"{parent} is a file"
            )
        _probe_writable(parent, argument, shown)
    return out


# --- files marked as wamopt's ---------------------------------------------------------------

_HTML_MARK = '<meta name="generator" content="wamopt">'
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_MARK = b"Generator\x00wamopt"


def mark_html(page: str) -> str:
    """``page`` with wamopt's generator tag in its head (so a rewrite knows it is ours)."""
    if _HTML_MARK in page:
        return page
    head = re.search(r"<head[^>]*>", page, flags=re.IGNORECASE)
    at = head.end() if head else 0
    return page[:at] + _HTML_MARK + page[at:]


def mark_png(data: bytes) -> bytes:
    """``data`` (a PNG file) with a ``Generator: wamopt`` tEXt chunk after its header."""
    if not data.startswith(_PNG_SIGNATURE):
        raise ValueError("not a PNG file")
    end_ihdr = len(_PNG_SIGNATURE) + 8 + struct.unpack(">I", data[8:12])[0] + 4
    chunk = b"tEXt" + _PNG_MARK
    packed = struct.pack(">I", len(_PNG_MARK)) + chunk + struct.pack(">I", zlib.crc32(chunk))
    return data[:end_ihdr] + packed + data[end_ihdr:]


def _is_marked(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    if head.startswith(_PNG_SIGNATURE):
        return b"tEXt" + _PNG_MARK in head
    return _HTML_MARK.encode() in head


def check_output_file(path: str | os.PathLike, *, argument: str) -> Path:
    """Check, before any work, that a single output file may be written at ``path``: it is
    new, or a file wamopt wrote (:func:`mark_html`, :func:`mark_png`), and its folder is
    writable. Returns the absolute path; raises :class:`OutputError` otherwise."""
    shown = str(path)
    out = _absolute(path)
    if out.is_dir():
        raise OutputError(argument, "a file name", shown, detail="it is an existing folder")
    if out.exists() and not (out.is_file() and _is_marked(out)):
        raise OutputError(
            argument,
            "a new file or one wamopt wrote",
            shown,
            detail="it exists and wamopt did not write it",
        )
    parent = out.parent if out.parent.exists() else _existing_ancestor(out)
    if not parent.is_dir():
        raise OutputError(
            argument, "a path whose parents are folders", shown, detail=f"{parent} is a file"
        )
    _probe_writable(parent, argument, shown)
    return out


# --- writing a result folder ------------------------------------------------------------------


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold off SIGINT and SIGTERM (delivered right after) while the block runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class ResultWriter:
    """Stages the files of one result; see :func:`open_result_dir`."""

    def __init__(self, folder: Path, kind: ResultKind) -> None:
        self.folder = folder
        self.kind = kind
        self._staged: dict[str, Path] = {}  # final name -> temporary path

    def write(self, name: str, write: Callable[[IO[Any]], None], *, binary: bool = False) -> None:
        """Stage ``name`` (one of the kind's files) by calling ``write(fh)``."""
        if name not in self.kind.files:
            raise ValueError(f"{name!r} is not a file of {self.kind.label}")
        self._staged[name] = stage_file(self.folder / name, write, binary=binary)

    def _commit(self) -> None:
        names = sorted(self._staged, key=lambda n: n == self.kind.manifest)  # manifest last
        with signals_held():
            for name in names:
                os.replace(self._staged.pop(name), self.folder / name)
            for stale in self.kind.files - set(names):  # e.g. the plot of an earlier run
                p = self.folder / stale
                if p.is_file() and not p.is_symlink():
                    p.unlink()

    def _discard(self) -> None:
        for tmp in self._staged.values():
            tmp.unlink(missing_ok=True)
        self._staged.clear()


@contextlib.contextmanager
def open_result_dir(
    path: str | os.PathLike, kind: ResultKind, *, argument: str = "--out"
) -> Iterator[ResultWriter]:
    """Write a result of ``kind`` into the folder ``path`` under the output-safety rule.

    Stage the files with ``writer.write(name, fn)`` inside the ``with`` block; on a normal
    exit they all replace their predecessors (the manifest last) and files of an earlier
    result that this one lacks are removed; on an exception nothing in the folder changes.
    Raises :class:`OutputError` if the folder (re-checked under the lock) may not be written.
    """
    out = _absolute(path)
    created = not out.exists()
    if created or not out.is_dir():
        check_output_dir(out, kind, argument=argument)  # parents, writable; or: a file
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # concurrent writers of one folder take turns
        # the folder's contents are judged only under the lock: outside it, another writer's
        # half-committed new result (its files before its manifest) looks like foreign files
        try:
            check_output_dir(out, kind, argument=argument)
        except OutputError:
            if created:
                with contextlib.suppress(OSError):
                    out.rmdir()
            raise
        for entry in os.listdir(out):  # under the lock, temporary files are a dead run's
            if _own_temp(entry, kind) and (out / entry).is_file():
                with contextlib.suppress(FileNotFoundError):
                    (out / entry).unlink()
        _remove_legacy_temp_folders(out)
        writer = ResultWriter(out, kind)
        try:
            yield writer
            writer._commit()
        except BaseException:
            writer._discard()
            if created:  # a folder this write made stays only with a result in it
                with contextlib.suppress(OSError):
                    out.rmdir()
            raise
    finally:
        os.close(fd)  # releases the lock


def _remove_legacy_temp_folders(out: Path) -> None:
    """Remove the sibling temporary folders that earlier wamopt versions left when killed
    while writing ``out`` (``.NAME.XXXX.tmp/``, ``.NAME.old-PID/``)."""
    parent = out.parent
    if not parent.is_dir():
        return
    pattern = re.compile(rf"^\.{re.escape(out.name)}\.(old-\d+|[A-Za-z0-9_]+\.tmp)$")
    for entry in os.listdir(parent):
        p = parent / entry
        if pattern.match(entry) and p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
