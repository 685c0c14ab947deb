"""ParaView collection (.pvd) listing a time series of VTU files, rewritten atomically."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from xml.sax.saxutils import quoteattr

from tetcontact.io.atomic import atomic_write_text

__all__ = ["write_pvd"]


def write_pvd(path: str | Path, entries: Iterable[tuple[float, str]]) -> None:
    """Write ``path`` listing ``(time [s], file name relative to the .pvd)`` entries."""
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for time, name in entries:
        lines.append(f'    <DataSet timestep="{time!r}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    atomic_write_text(path, "\n".join(lines))
