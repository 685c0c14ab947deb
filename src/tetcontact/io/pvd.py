"""ParaView collection (.pvd) listing a time series of VTU files, rewritten atomically."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

from tetcontact.io.atomic import atomic_write_text

__all__ = ["write_pvd"]


def write_pvd(path: str | Path, entries: Iterable[tuple[float, Sequence[str]]],
              series_names: Sequence[str] = ("source",),
              static: Sequence[tuple[str, str]] = ()) -> None:
    """Write ``path`` listing ``(time [s], files)`` entries, ``files`` relative to the .pvd.

    At every time, ``files[i]`` is part ``i``, named ``series_names[i]`` (the deformable
    bodies, one VTU each per listed time); then each ``(name, file)`` of ``static`` (a body
    that does not change, e.g. ``("target", "target.vtu")``) is listed again as the next
    part, so that ParaView shows every body at every time.
    """
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for time, files in entries:
        parts = [*zip(series_names, files, strict=True), *static]
        for part, (body, file) in enumerate(parts):
            lines.append(f'    <DataSet timestep="{time!r}" group="" part="{part}" '
                         f'name={quoteattr(body)} file={quoteattr(file)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    atomic_write_text(path, "\n".join(lines))
