"""Anderson acceleration of a fixed-point iteration ``x_{k+1} = Phi(x_k)``.

The dual-mortar search with an unchanged active set (``stepping/mortar.py``) is such an
iteration: ``x`` is the displacement at which the mortar integrals are taken, ``Phi(x)``
the constrained solution with those integrals. Plain re-projection converges linearly
(measured on the two-balls example: the active-node gap falls by 0.6-0.85 per solve);
Anderson mixing (type II, Walker and Ni 2011) takes the next ``x`` as the combination of
the last pairs ``(x_i, Phi(x_i))`` whose residuals ``f_i = Phi(x_i) - x_i`` combine to
the smallest norm:

    gamma = argmin || f_k - dF gamma ||,   x_{k+1} = Phi(x_k) - dG gamma,

``dF``, ``dG`` the differences of successive residuals and images (at most ``depth``).
With no difference yet the step is the plain ``x_{k+1} = Phi(x_k)``. It is a
multisecant quasi-Newton method on ``Phi``: it changes the path only; the caller accepts
a ``Phi(x)`` by its own test.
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
        self._dF: list[np.ndarray] = []  # residual differences, oldest first
        self._dG: list[np.ndarray] = []  # image differences
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # (Phi(x), residual)

    def reset(self, keep_secants: bool = False) -> None:
        """Another map: no difference is taken across this point; ``keep_secants``: the
        differences already held stay (the map changed little), else all is forgotten."""
        self._last = None
        if not keep_secants:
            self._dF.clear()
            self._dG.clear()

    def secants(self) -> tuple[np.ndarray, np.ndarray]:
        """The differences held, ``dF`` and ``dG`` ``(n, size)`` each (a saved state)."""
        n = 0 if self._last is None else self._last[0].size
        if not self._dF:
            return np.zeros((n, 0)), np.zeros((n, 0))
        return np.column_stack(self._dF), np.column_stack(self._dG)

    def load_secants(self, dF: np.ndarray, dG: np.ndarray) -> None:
        """Hold the differences ``dF``, ``dG`` ``(n, m)`` (:meth:`secants`), nothing
        else."""
        self._last = None
        self._dF = [np.array(c, dtype=np.float64) for c in np.asarray(dF).T]
        self._dG = [np.array(c, dtype=np.float64) for c in np.asarray(dG).T]
        del self._dF[:-self.depth], self._dG[:-self.depth]

    def copy(self) -> Anderson:
        """An independent copy (the arrays are never changed in place: shared)."""
        other = Anderson(self.depth)
        other._dF, other._dG, other._last = list(self._dF), list(self._dG), self._last
        return other

    @property
    def size(self) -> int:
        """Differences held."""
        return len(self._dF)

    def step(self, x: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Store the pair ``(x, g = Phi(x))`` ``(n,)`` each and return the next point
        ``(n,)`` (``g`` itself while no difference is held: :attr:`size` 0)."""
        g = np.array(g, dtype=np.float64)
        f = g - x
        if self._last is not None:
            self._dG.append(g - self._last[0])
            self._dF.append(f - self._last[1])
            if len(self._dF) > self.depth:
                del self._dF[0], self._dG[0]
        self._last = (g, f)
        if not self._dF:
            return g
        dF, dG = np.column_stack(self._dF), np.column_stack(self._dG)
        # columns scaled to unit norm: the least squares is then well conditioned whatever
        # the residuals' size (they fall by orders of magnitude within a search)
        s = np.linalg.norm(dF, axis=0)
        ok = s > 0.0
        if not ok.any():
            return g
        gamma = np.linalg.lstsq(dF[:, ok] / s[ok], f, rcond=1e-12)[0]
        return g - dG[:, ok] @ (gamma / s[ok])
