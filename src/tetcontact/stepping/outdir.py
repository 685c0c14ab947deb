"""The output folder of a run: created, locked and (with ``overwrite``) cleared of exactly
the files an earlier run wrote (docs/reliability.md)."""

from __future__ import annotations

from pathlib import Path

from tetcontact.errors import InputError
from tetcontact.io.lock import OutputLock
from tetcontact.io.manifest import (
    own_files_without_manifest,
    read_manifest,
    remove_listed,
    remove_temporaries,
)
from tetcontact.stepping.session import note

__all__ = ["prepare_output_dir"]


def _first_existing_parent(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def prepare_output_dir(out: Path, overwrite: bool, resume: bool) -> OutputLock | None:
    """Create ``out``, lock it for this run, and clear it when overwriting.

    The lock (``OUT/.tetcontact.lock``, :class:`~tetcontact.io.lock.OutputLock`) is held
    until the caller releases it; a second run on the same folder is refused. Leftover
    atomic-write temporaries of a killed run are removed. ``overwrite`` deletes exactly
    the files the manifest lists; a folder without a manifest is cleared only if it holds
    nothing but tetcontact's own file names (never a user's file).

    Returns:
        The held lock; ``None`` when resuming into a folder that does not exist (the
        caller then reports that there is nothing to resume).

    Raises:
        InputError: ``out`` is a file, is not empty (without ``overwrite``/``resume``),
            cannot be created, is not writable, is locked by another run, or (with
            ``overwrite``) holds files tetcontact did not write and has no manifest.
    """
    out = Path(out)
    from tetcontact.io.paths import name_too_long_reason

    if name_too_long_reason(out):  # else every call below fails with ENAMETOOLONG
        raise InputError(f"output directory {name_too_long_reason(out)} ({out})")
    if out.exists() and not out.is_dir():
        raise InputError(f"output path exists and is not a directory ({out})")
    if resume and not out.is_dir():
        return None
    if not out.is_dir():
        parent = _first_existing_parent(out)
        if not parent.is_dir():
            raise InputError(f"output directory cannot be created: {str(parent)!r} is a file, "
                             f"not a directory ({out})")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"output directory cannot be created: "
                         f"{exc.strerror or type(exc).__name__} ({out})") from None
    lock = OutputLock(out)  # creating its file is the first write into OUT
    try:
        try:  # after the lock: two runs starting together must not share the probe
            probe = out / ".write-test"
            probe.write_text("ok")
            probe.unlink()
        except OSError as exc:
            raise InputError(f"output directory is not writable: "
                             f"{exc.strerror or type(exc).__name__} ({out})") from None
        if lock.stale_pid is not None:  # a flock no one holds: its process ended
            note(f"took over the lock of {out}: process {lock.stale_pid}, which held it, "
                  "has ended (a run that was killed)")
        _clear_output_dir(out, overwrite, resume)
    except BaseException:
        lock.release()
        raise
    return lock


def _clear_output_dir(out: Path, overwrite: bool, resume: bool) -> None:
    listed = read_manifest(out)
    remove_temporaries(out, listed)  # left by a hard kill; no run holds the folder now
    others = [p for p in out.iterdir() if p.name != ".tetcontact.lock"]
    if not others or resume:
        return
    if not overwrite:
        raise InputError("output directory exists and is not empty; pass overwrite=True to "
                         f"replace its results or resume=True to continue the run ({out})")
    if listed is None:
        own, foreign = own_files_without_manifest(out)
        if foreign:
            names = ", ".join(str(p.relative_to(out)) for p in foreign[:3])
            more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
            raise InputError(f"overwrite=True refused: the output directory has no tetcontact "
                             f"manifest and holds files tetcontact did not write ({names}"
                             f"{more}); move them away or choose another output directory "
                             f"({out})")
        paths = [str(p.relative_to(out)) for p in own]
    else:
        paths = [*sorted(listed), ".state/manifest.txt"]
    remove_listed(out, [p for p in paths if p != ".tetcontact.lock"])
    for d in ("figures", ".state"):
        try:
            (out / d).rmdir()  # only if empty: a user's file keeps its folder
        except OSError:
            pass
