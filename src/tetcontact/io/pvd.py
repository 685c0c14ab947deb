"""ParaView collection (.pvd) listing a time series of VTU files, rewritten atomically."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

from tetcontact.io.atomic import atomic_write_text

__all__ = ["write_pvd"]


def write_pvd(path: str | Path, entries: Iterable[tuple[float, str]],
              static: Sequence[tuple[str, str]] = (), series_name: str = "source") -> None:
    """Write ``path`` listing ``(time [s], file name relative to the .pvd)`` entries.

    The series is part 0 (named ``series_name``, the deformable body's name). Each
    ``(name, file)`` of ``static`` (a body that does not change, e.g. ``("target",
    "target.vtu")``) is listed again at every time as part 1, 2, ..., so that ParaView
    shows every body at every time.
    """
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for time, name in entries:
        lines.append(f'    <DataSet timestep="{time!r}" group="" part="0" '
                     f'name={quoteattr(series_name)} file={quoteattr(name)}/>')
        for part, (body, file) in enumerate(static, start=1):
            lines.append(f'    <DataSet timestep="{time!r}" group="" part="{part}" '
                         f'name={quoteattr(body)} file={quoteattr(file)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    atomic_write_text(path, "\n".join(lines))
