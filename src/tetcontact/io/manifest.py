"""The manifest of an output folder: every file a run wrote, so that ``--overwrite``
deletes exactly those and never a user's file.

``OUT/.state/manifest.txt`` holds one path per line, relative to OUT (``source_0003.vtu``,
``figures/force.png``, ``.state/state.npz``). A name is added *before* its file is
created (one appended line, flushed to the operating system), so a file of a run is
listed even after a hard kill in the middle of writing it. The line is not fsynced: a
power cut could lose it, which leaves a file of the run unlisted, and an unlisted file is
only ever kept, never deleted. At the start of every run the file is rewritten
atomically (fsynced) without duplicates or a torn last line.

A folder without a manifest (written by an older version, or its ``.state/`` deleted) is
recognised by tetcontact's own name patterns (:func:`is_own_name`) only.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

from tetcontact.io.atomic import atomic_write_text
from tetcontact.io.lock import LOCK_NAME

__all__ = ["MANIFEST_FILE", "Manifest", "read_manifest", "is_own_name",
           "own_files_without_manifest", "remove_temporaries", "remove_listed"]

MANIFEST_FILE = Path(".state") / "manifest.txt"
_HEADER = "# tetcontact manifest 1: files written by runs in this folder"
# the folders a run writes into; a manifest entry elsewhere is ignored
_FOLDERS = ("", "figures", ".state")
_SAFE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$")
# names tetcontact writes (for a folder without a manifest); by folder
_OWN = {
    "": re.compile(r"^(source_\d{4,}\.vtu|target\.vtu|results\.pvd|history\.csv|"
                   r"summary\.json|\.write-test|" + re.escape(LOCK_NAME) + r")$"),
    "figures": re.compile(r"^((state|section)_t\d{3}(\.\d+)?\.png|force\.png)$"),
    ".state": re.compile(r"^(state\.npz|manifest\.txt)$"),
}
# a temporary of atomic_write: ".<stem>.<8 characters of mkstemp><suffix>"
_TEMPORARY = re.compile(r"^\.(?P<stem>.+)\.[a-z0-9_]{8}(?P<suffix>\.[A-Za-z0-9]+)$")


def _folder_and_name(rel: str) -> tuple[str, str] | None:
    """``("figures", "force.png")`` for ``"figures/force.png"``; None if not a safe name
    in one of the folders a run writes."""
    parts = rel.split("/")
    if len(parts) == 1:
        folder, name = "", parts[0]
    elif len(parts) == 2 and parts[0] in _FOLDERS[1:]:
        folder, name = parts
    else:
        return None
    return (folder, name) if _SAFE.match(name) or name.startswith(".") and _SAFE.match(
        name[1:]) else None


def is_own_name(rel: str) -> bool:
    """Whether ``rel`` (relative to OUT) is a name tetcontact writes."""
    fn = _folder_and_name(rel)
    return fn is not None and bool(_OWN[fn[0]].match(fn[1]))


def read_manifest(out: Path) -> set[str] | None:
    """The paths listed in OUT's manifest (relative, safe names only); None if there is
    no manifest. A torn last line (a hard kill while appending) is ignored."""
    path = Path(out) / MANIFEST_FILE
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return None
    except IsADirectoryError:
        return None
    lines = text.split("\n")
    complete = lines[:-1]  # the part after the last newline is torn or empty
    return {ln for ln in complete if ln and not ln.startswith("#")
            and _folder_and_name(ln) is not None}


def own_files_without_manifest(out: Path) -> tuple[list[Path], list[Path]]:
    """For a folder without a manifest: (tetcontact's files, everything else), by the
    name patterns (temporaries of own names count as own); sub-folders other than
    ``figures/`` and ``.state/``, and anything in them that is not a regular file, are
    someone else's."""
    out = Path(out)
    own, other = [], []
    for entry in sorted(out.iterdir()):
        if entry.name in _FOLDERS[1:] and entry.is_dir() and not entry.is_symlink():
            for p in sorted(entry.iterdir()):
                mine = p.is_file() and is_own_name(f"{entry.name}/{_untemp(p.name)}")
                (own if mine else other).append(p)
            continue
        mine = (entry.is_file() or entry.is_symlink()) and is_own_name(_untemp(entry.name))
        (own if mine else other).append(entry)
    return own, other


def _untemp(name: str) -> str:
    """``summary.json`` for its temporary ``.summary.k2j_x9ab.json``; other names as they are."""
    m = _TEMPORARY.match(name)
    return m["stem"] + m["suffix"] if m else name


def remove_temporaries(out: Path, listed: set[str] | None) -> list[str]:
    """Delete the atomic-write temporaries a hard kill left in OUT, ``figures/`` and
    ``.state/``: dot files ``.<stem>.<random><suffix>`` whose ``<stem><suffix>`` is a
    listed file or one of tetcontact's own names (and ``.write-test``). Returns them."""
    out = Path(out)
    removed = []
    for folder in _FOLDERS:
        d = out / folder if folder else out
        if not d.is_dir() or d.is_symlink():
            continue
        for p in d.iterdir():
            if not p.name.startswith(".") or not p.is_file():
                continue
            base = _untemp(p.name)
            rel = f"{folder}/{base}" if folder else base
            leftover = (p.name == ".write-test" and not folder) or (
                base != p.name and (rel in (listed or set()) or is_own_name(rel)))
            if leftover:
                p.unlink(missing_ok=True)
                removed.append(p.name)
    return removed


def remove_listed(out: Path, paths: Iterable[str]) -> None:
    """Delete the listed files of OUT (missing ones are skipped; folders never)."""
    out = Path(out)
    for rel in paths:
        if _folder_and_name(rel) is None:
            continue
        p = out / rel
        if p.is_symlink() or p.is_file():
            p.unlink(missing_ok=True)


class Manifest:
    """The manifest of OUT, opened for adding names for the rest of a run.

    Args:
        out: The output folder; ``.state/`` is created if needed.
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        self.path = self.out / MANIFEST_FILE
        self.path.parent.mkdir(exist_ok=True)
        self.names: set[str] = read_manifest(self.out) or set()
        atomic_write_text(self.path, "".join(
            line + "\n" for line in [_HEADER, *sorted(self.names)]))
        self._f = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - kept open

    def add(self, rel: str | Path) -> None:
        """List ``rel`` (relative to OUT) before its file is written: one line, flushed."""
        rel = Path(rel).as_posix()
        if rel in self.names:
            return
        if _folder_and_name(rel) is None:
            raise ValueError(f"not a name a run writes: {rel!r}")
        self._f.write(rel + "\n")
        self._f.flush()
        self.names.add(rel)

    def close(self) -> None:
        self._f.close()
