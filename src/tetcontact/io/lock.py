"""One run per output folder: an exclusive lock file ``OUT/.tetcontact.lock``.

The lock is an ``fcntl.flock`` on the file, which holds the process id of its owner. The
kernel drops a flock when its process ends, however it ends (even ``kill -9``), so a lock
file left behind by a dead process is free and the next run takes it over (and says so).
A second run while the first is alive is refused, naming the first one's process id.
"""

from __future__ import annotations

import fcntl
import os
import stat
from pathlib import Path

from tetcontact.errors import InputError

__all__ = ["LOCK_NAME", "OutputLock"]

LOCK_NAME = ".tetcontact.lock"


class OutputLock:
    """An exclusive lock on an output folder, held until :meth:`release`.

    Args:
        out: The output folder (must exist).

    Attributes:
        stale_pid: The process id found in a lock file that no process held (a run that
            was killed), or ``None``.

    Raises:
        InputError: another process holds the lock (its id is in the message), or the
            lock file cannot be created.
    """

    def __init__(self, out: Path):
        self.path = Path(out) / LOCK_NAME
        self.stale_pid: int | None = None
        self._fd: int | None = None
        for _ in range(10):  # retried only when a releasing run unlinked the file under us
            fd = self._open(out)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _read_pid(fd)
                os.close(fd)
                who = f"process {owner}" if owner is not None else "another process"
                raise InputError(f"another tetcontact run ({who}) is writing to this output "
                                 f"folder; wait for it to end or choose another output "
                                 f"folder ({out})") from None
            except OSError as exc:  # e.g. a file system without locks
                os.close(fd)
                raise InputError(f"cannot lock the output folder: "
                                 f"{exc.strerror or type(exc).__name__} ({self.path})") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        else:  # pragma: no cover - ten releases racing one acquire
            raise InputError(f"cannot lock the output folder: the lock file keeps being "
                             f"replaced ({self.path})")
        self._fd = fd
        old = _read_pid(fd)
        if old is not None and old != os.getpid():
            self.stale_pid = old
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)

    def _open(self, out: Path) -> int:
        # never through a symbolic link (the process id would overwrite its target) nor
        # into a FIFO, device or folder put where the lock file goes
        if self.path.is_symlink() or (self.path.exists() and not self.path.is_file()):
            kind = ("a symbolic link" if self.path.is_symlink() else
                    "a directory" if self.path.is_dir() else "not a regular file")
            raise InputError(f"the lock file {LOCK_NAME} in the output folder is {kind}; "
                             f"remove it or choose another output folder ({self.path})")
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW
                         | os.O_NONBLOCK, 0o644)
        except OSError as exc:  # the first file a run creates in OUT
            raise InputError(f"output directory is not writable: "
                             f"{exc.strerror or type(exc).__name__} ({out})") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # replaced between the check and open
            os.close(fd)
            raise InputError(f"the lock file {LOCK_NAME} in the output folder is not a "
                             f"regular file; remove it or choose another output folder "
                             f"({self.path})")
        return fd

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # while still holding it: no one else can
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc) -> bool:
        self.release()
        return False


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None
