"""One global DOF numbering over several bodies: per-body offsets."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["DofMap"]


@dataclass(frozen=True)
class DofMap:
    """Body ``b``'s local DOF ``i`` is global DOF ``offsets[b] + i``.

    Attributes:
        names: Body names, in numbering order ``shape=(b,)``.
        offsets: ``shape=(b + 1,)`` int64, ``offsets[0] = 0``, ``offsets[-1]`` the total.
    """

    names: tuple[str, ...]
    offsets: np.ndarray

    @classmethod
    def from_sizes(cls, names: Sequence[str], sizes: Sequence[int]) -> DofMap:
        """The numbering of bodies with ``sizes[b]`` DOFs each, in the given order."""
        if len(names) != len(sizes) or len(set(names)) != len(names):
            raise ValueError("DofMap needs one size per body and unique body names")
        if any(int(s) < 0 for s in sizes):
            raise ValueError("DofMap sizes must be >= 0")
        offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
        np.cumsum(np.asarray(sizes, dtype=np.int64), out=offsets[1:])
        return cls(tuple(names), offsets)

    @property
    def n_dofs(self) -> int:
        """The size of the global system."""
        return int(self.offsets[-1])

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no body {name!r} in the DOF map (bodies: "
                           f"{', '.join(self.names)})") from None

    def range_of(self, name: str) -> range:
        """Body ``name``'s global DOFs."""
        b = self.index(name)
        return range(int(self.offsets[b]), int(self.offsets[b + 1]))

    def to_global(self, name: str, local: np.ndarray) -> np.ndarray:
        """Global DOFs of body ``name``'s local DOFs ``shape=(k,)`` int."""
        r = self.range_of(name)
        local = np.asarray(local, dtype=np.int64)
        if local.size and (local.min() < 0 or local.max() >= len(r)):
            raise IndexError(f"local DOF out of range 0..{len(r) - 1} of body {name!r}")
        return local + r.start

    def to_local(self, dofs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(body index (k,), local DOF (k,))`` of global DOFs ``shape=(k,)`` int."""
        dofs = np.asarray(dofs, dtype=np.int64)
        if dofs.size and (dofs.min() < 0 or dofs.max() >= self.n_dofs):
            raise IndexError(f"global DOF out of range 0..{self.n_dofs - 1}")
        body = np.searchsorted(self.offsets, dofs, side="right") - 1
        return body, dofs - self.offsets[body]

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """A global vector ``shape=(n_dofs,)`` as views per body name."""
        return {n: x[self.offsets[b]:self.offsets[b + 1]] for b, n in enumerate(self.names)}

    def assemble_block_diagonal(self, blocks: Sequence[sp.spmatrix | None]) -> sp.csr_matrix:
        """One sparse system ``shape=(n_dofs, n_dofs)`` from each body's matrix, in
        numbering order (None or a 0x0 block for a body without DOFs)."""
        if len(blocks) != len(self.names):
            raise ValueError(f"{len(blocks)} blocks for {len(self.names)} bodies")
        sizes = np.diff(self.offsets)
        mats = []
        for name, size, block in zip(self.names, sizes, blocks, strict=True):
            block = sp.csr_matrix((size, size)) if block is None else sp.csr_matrix(block)
            if block.shape != (size, size):
                raise ValueError(f"block of body {name!r} has shape {block.shape}, expected "
                                 f"({size}, {size})")
            mats.append(block)
        if not mats:
            return sp.csr_matrix((0, 0))
        return sp.block_diag(mats, format="csr")
