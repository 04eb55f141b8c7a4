"""Files written whole or not at all: a temporary file in the target's folder, flushed to disk,
then renamed over the target (``os.replace`` is atomic on one file system), so an interrupted or
failed write never leaves a truncated file that a later command misreads.

:func:`atomic_path` serves writers that want a file name (matplotlib's ``savefig``, numpy,
ffmpeg): they write the temporary name, which keeps the target's suffix so that they pick the
same format. A failed write raises :class:`WriteError`, whose message names the target
(``cannot write results/x/metrics.json: No space left on device``).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

__all__ = ["WriteError", "atomic_open", "atomic_path", "atomic_paths", "make_folder", "save_figure",
           "write_bytes_atomic", "write_marker", "write_text_atomic"]


class WriteError(OSError):
    """A file or folder could not be written; the message names it and says why."""

    def __init__(self, path: str | os.PathLike, cause: BaseException, verb: str = "write") -> None:
        reason = getattr(cause, "strerror", None) or " ".join(str(cause).split()) or type(cause).__name__
        super().__init__(f"cannot {verb} {path}: {reason}")
        self.errno = getattr(cause, "errno", None)
        self.path, self.reason, self.verb = Path(path), reason, verb

    def __reduce__(self):  # from a pool's worker back to its parent
        return _rebuilt, (self.path, self.reason, self.verb, self.errno)


def _rebuilt(path: Path, reason: str, verb: str, code: int | None) -> WriteError:
    return WriteError(path, OSError(code, reason), verb)


def _default_mode(path: Path) -> int:
    if path.exists():
        return path.stat().st_mode & 0o7777
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_paths() -> Iterator[Callable[[str | os.PathLike], Path]]:
    """Files that land together: the block calls the yielded ``stage(target)`` for a temporary
    name beside each target (same suffix) and writes it; on leaving the block every file is
    flushed to disk and renamed to its target, so a set of outputs (a front's JSON, CSV and PNG)
    is either all new or all as it was. On any error every temporary file is removed; an OSError
    is raised as :class:`WriteError` naming the target being written (the last one staged)."""
    staged: list[tuple[Path, Path]] = []

    def stage(target: str | os.PathLike) -> Path:
        target = Path(target)
        try:
            descriptor, name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}",
                                                dir=target.parent)
        except OSError as exc:
            raise WriteError(target, exc) from exc
        os.close(descriptor)
        staged.append((target, Path(name)))
        return Path(name)

    current = None
    try:
        yield stage
        for current, temporary in staged:
            with open(temporary, "rb+") as file:
                os.fsync(file.fileno())
            os.chmod(temporary, _default_mode(current))
        for current, temporary in staged:
            os.replace(temporary, current)
    except OSError as exc:
        if isinstance(exc, WriteError):
            raise
        target = current if current is not None else staged[-1][0] if staged else Path(".")
        raise WriteError(target, exc) from exc
    finally:
        for _, temporary in staged:
            temporary.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary name beside ``path`` (same suffix) for the block to write; on leaving it
    the file is flushed to disk and renamed to ``path`` (see :func:`atomic_paths`)."""
    with atomic_paths() as stage:
        yield stage(path)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **options) -> Iterator[IO]:
    """``open(path, mode)`` for a streamed write (a CSV row by row) that lands atomically
    (see :func:`atomic_path`); ``mode`` is ``"w"`` or ``"wb"``."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes a new file (mode 'w' or 'wb'), not mode {mode!r}")
    with atomic_path(path) as temporary:
        try:
            with open(temporary, mode, **options) as file:
                yield file
        except OSError as exc:
            raise WriteError(path, exc) from exc


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Replace ``path`` by ``data`` atomically (see :func:`atomic_path`)."""
    with atomic_open(path, "wb") as file:
        file.write(data)


def write_text_atomic(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    """:func:`write_bytes_atomic` of ``text`` encoded."""
    write_bytes_atomic(path, text.encode(encoding))


def make_folder(path: str | os.PathLike, exist_ok: bool = True) -> Path:
    """``mkdir -p path``; an OSError is raised as :class:`WriteError` naming the folder."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=exist_ok)
    except FileExistsError:
        raise
    except OSError as exc:
        raise WriteError(path, exc, verb="create the folder") from exc
    return path


def write_marker(path: str | os.PathLike, text: str) -> None:
    """Write a marker file such as a partial folder's ``ERROR.txt``: atomically where the disk
    allows, else as much of ``text`` as fits (an empty marker still marks), never raising."""
    try:
        write_text_atomic(path, text)
        return
    except OSError:
        pass
    with contextlib.suppress(OSError), open(path, "w", encoding="utf-8") as file:
        with contextlib.suppress(OSError):
            file.write(text)
            file.flush()


def save_figure(figure, path: str | os.PathLike, **options) -> None:
    """``figure.savefig(path, **options)`` atomically (matplotlib reads the format from the
    temporary name's suffix, which is the target's)."""
    with atomic_path(path) as temporary:
        figure.savefig(temporary, **options)
