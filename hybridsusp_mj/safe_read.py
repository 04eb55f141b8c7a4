"""Reading the files a user names (scenarios, fronts, report folders, road profiles, controller
files) without hanging or filling memory: only regular files are read, and only up to a stated
size. A FIFO would block ``open`` until a writer comes, ``/dev/zero`` (or a link to it) never
ends; both are refused in one line before any read.

The check is a ``stat`` after resolving links; the file is then opened with ``O_NONBLOCK`` (which
cannot block on a FIFO swapped in meanwhile) and checked again on the open descriptor.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["MAX_IMAGE_BYTES", "MAX_JSON_BYTES", "MAX_MEDIA_BYTES", "MAX_SOURCE_BYTES", "ReadError",
           "check_regular_file", "read_bytes", "read_text"]

MAX_JSON_BYTES = 64 * 2**20
"""Largest JSON or TOML input (scenario, fronts, metrics, parameters) and CSV road profile."""
MAX_IMAGE_BYTES = 64 * 2**20
"""Largest PNG a report embeds."""
MAX_MEDIA_BYTES = 1024 * 2**20
"""Largest video a report embeds (``report --video-limit`` sets a lower limit)."""
MAX_SOURCE_BYTES = 16 * 2**20
"""Largest Python controller file."""


class ReadError(ValueError):
    """A named input is missing, not a regular file, too large or unreadable: the message is
    ``WHAT PATH REASON`` in one line; ``reason`` alone (e.g. ``is a FIFO (named pipe), not a
    regular file``) serves callers that phrase their own."""

    def __init__(self, what: str, path: Path, reason: str) -> None:
        super().__init__(f"{what} {path} {reason}")
        self.what, self.path, self.reason = what, path, reason

    def __reduce__(self):  # from a pool's worker back to its parent
        return ReadError, (self.what, self.path, self.reason)


_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"))


def _size(n_bytes: int) -> str:
    return f"{n_bytes / 2**20:.0f} MiB" if n_bytes >= 2**20 else f"{n_bytes} bytes"


def _check(path: Path, info: os.stat_result, what: str, limit: int) -> None:
    link = f"is a link to {os.path.realpath(path)}, " if os.path.islink(path) else "is "
    for test, kind in _KINDS:
        if test(info.st_mode):
            raise ReadError(what, path, f"{link}{kind}, not a regular file: refused")
    if not stat.S_ISREG(info.st_mode):
        raise ReadError(what, path, f"{link}not a regular file: refused")
    if info.st_size > limit:
        raise ReadError(what, path, f"has {info.st_size} bytes, above the limit of {_size(limit)}")


def _os_error(path: Path, what: str, exc: OSError) -> ReadError:
    if isinstance(exc, FileNotFoundError):
        return ReadError(what, path, "does not exist")
    return ReadError(what, path, f"cannot be read ({exc.strerror or ' '.join(str(exc).split())})")


def check_regular_file(path: str | os.PathLike, what: str = "file", limit: int = MAX_JSON_BYTES) -> os.stat_result:
    """``os.stat`` of ``path`` (links followed); ReadError unless it is a regular file of at most
    ``limit`` bytes."""
    path = Path(path)
    try:
        info = os.stat(path)
    except OSError as exc:
        raise _os_error(path, what, exc) from None
    _check(path, info, what, limit)
    return info


def read_bytes(path: str | os.PathLike, what: str = "file", limit: int = MAX_JSON_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; ReadError (one line) otherwise."""
    path = Path(path)
    check_regular_file(path, what, limit)
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise _os_error(path, what, exc) from None
    try:
        _check(path, os.fstat(descriptor), what, limit)
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(descriptor, min(2**20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as exc:
        raise _os_error(path, what, exc) from None
    finally:
        os.close(descriptor)
    if total > limit:  # it grew while being read
        raise ReadError(what, path, f"has more than {limit} bytes, above the limit of {_size(limit)}")
    return b"".join(chunks)


def read_text(path: str | os.PathLike, what: str = "file", limit: int = MAX_JSON_BYTES,
              encoding: str = "utf-8-sig") -> str:
    """:func:`read_bytes` decoded (a leading byte-order mark dropped); ReadError if it is not
    text in ``encoding``."""
    data = read_bytes(path, what, limit)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise ReadError(what, path, f"is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
