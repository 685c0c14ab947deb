"""Anderson acceleration of a fixed-point iteration ``x_{k+1} = Phi(x_k)``.

The dual-mortar search with an unchanged active set (``stepping/mortar.py``) is such an
iteration: ``x`` is the displacement at which the mortar integrals are taken, ``Phi(x)``
the constrained solution with those integrals. Plain re-projection converges linearly
(measured on the two-balls example: the active-node gap falls by 0.6-0.85 per solve);
Anderson mixing (type II, Walker and Ni 2011) takes the next ``x`` as the combination of
the last ``depth + 1`` pairs ``(x_i, Phi(x_i))`` whose residuals ``f_i = Phi(x_i) - x_i``
combine to the smallest norm:

    gamma = argmin || f_k - dF gamma ||,   x_{k+1} = Phi(x_k) - dG gamma,

``dF``, ``dG`` the differences of successive residuals and images. With the first pair
alone (nothing to combine) the step is the plain ``x_{k+1} = Phi(x_k)``. It is a secant
method on ``Phi``: it changes the path only; the caller accepts a ``Phi(x)`` by its own
test.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Anderson"]


class Anderson:
    """Anderson mixing over the last ``depth`` differences (module text).

    Args:
        depth: Residual differences kept (at least 1).
    """

    def __init__(self, depth: int = 5):
        if depth < 1:
            raise ValueError("Anderson depth must be at least 1")
        self.depth = int(depth)
        self._g: list[np.ndarray] = []  # the images Phi(x_i), oldest first
        self._f: list[np.ndarray] = []  # the residuals Phi(x_i) - x_i

    def reset(self) -> None:
        """Forget the history (the map changed: another active set, another tolerance)."""
        self._g.clear()
        self._f.clear()

    @property
    def size(self) -> int:
        """Pairs held."""
        return len(self._g)

    def step(self, x: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Store the pair ``(x, g = Phi(x))`` ``(n,)`` each and return the next point
        ``(n,)`` (``g`` itself while there is a single pair)."""
        self._g.append(np.array(g, dtype=np.float64))
        self._f.append(np.asarray(g, dtype=np.float64) - x)
        if len(self._g) > self.depth + 1:
            del self._g[0], self._f[0]
        if len(self._g) == 1:
            return self._g[-1]
        dF = np.column_stack([b - a for a, b in zip(self._f[:-1], self._f[1:], strict=True)])
        dG = np.column_stack([b - a for a, b in zip(self._g[:-1], self._g[1:], strict=True)])
        # columns scaled to unit norm: the least squares is then well conditioned whatever
        # the residuals' size (they fall by orders of magnitude within a search)
        s = np.linalg.norm(dF, axis=0)
        ok = s > 0.0
        if not ok.any():
            return self._g[-1]
        gamma = np.linalg.lstsq(dF[:, ok] / s[ok], self._f[-1], rcond=1e-12)[0]
        return self._g[-1] - dG[:, ok] @ (gamma / s[ok])
