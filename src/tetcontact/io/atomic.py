"""Atomic file writes: write to a temporary file in the same folder, fsync, rename.

Whatever stops the process (even ``kill -9``), ``path`` is either the old complete file
or the new complete file, never a partial one. A leftover temporary file (``.name.*``)
may remain after a hard kill; readers ignore dot files and the next run removes them.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["atomic_write", "atomic_write_text", "fsync_dir"]


def _file_mode() -> int:
    """Mode of a newly created file under the current umask (mkstemp would give 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_MODE = _file_mode()


def fsync_dir(path: str | Path) -> None:
    """fsync a directory so a rename inside it survives a power loss (best effort)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems do not support fsync on directories
    finally:
        os.close(fd)


def atomic_write(path: str | Path, write: Callable[[Path], None], *, fsync: bool = True) -> None:
    """Call ``write(tmp_path)`` and move the result onto ``path`` in one rename.

    ``tmp_path`` is in the same folder and has the same suffix as ``path`` (so writers
    that infer the format from the suffix, like matplotlib, work).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        os.chmod(tmp_path, _MODE)
        if fsync:
            with open(tmp_path, "rb+") as f:
                os.fsync(f.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    if fsync:
        fsync_dir(path.parent)


def atomic_write_text(path: str | Path, text: str, *, fsync: bool = True) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"), fsync=fsync)
