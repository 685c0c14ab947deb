"""Checks of user-given paths before they are opened: special files and over-long names.

A FIFO blocks a reader forever and ``/dev/zero`` never ends, so an input path must be a
regular file; a path component longer than the file system allows (usually 255 bytes)
makes every call fail with ``ENAMETOOLONG``. Both are the user's input, reported in one
line by the callers.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

__all__ = ["not_regular_file_reason", "name_too_long_reason"]

_KINDS = (
    (stat.S_ISDIR, "is a directory, not a file"),
    (stat.S_ISFIFO, "is a FIFO (named pipe), not a regular file"),
    (stat.S_ISCHR, "is a character device, not a regular file"),
    (stat.S_ISBLK, "is a block device, not a regular file"),
    (stat.S_ISSOCK, "is a socket, not a regular file"),
)


def name_too_long_reason(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot exist on this system because of its length, else None."""
    text = os.fsencode(os.fspath(path))
    for part in text.split(b"/"):
        if len(part) > 255:
            return (f"has a name that is too long (a path component of {len(part)} bytes; "
                    "the limit is 255)")
    if len(text) >= 4096:
        return f"has a name that is too long ({len(text)} bytes; the limit is 4095)"
    return None


def not_regular_file_reason(path: str | os.PathLike) -> str | None:
    """Why ``path`` is not a readable regular file (``"does not exist"``, ``"is a
    directory, not a file"``, ``"is a FIFO (named pipe), ..."``, ...), else None.

    Symbolic links are followed (a link to a regular file is fine).
    """
    too_long = name_too_long_reason(path)
    if too_long:
        return too_long
    try:
        mode = Path(path).stat().st_mode
    except FileNotFoundError:
        return "does not exist"
    except NotADirectoryError:
        return "does not exist (a parent is a file)"
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            return "has a name that is too long for the file system"
        return f"cannot be read: {exc.strerror or type(exc).__name__}"
    except ValueError as exc:  # a NUL byte
        return f"is not a valid path: {exc}"
    for test, reason in _KINDS:
        if test(mode):
            return reason
    return None if stat.S_ISREG(mode) else "is not a regular file"
