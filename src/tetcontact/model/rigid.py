"""A rigid body's six degrees of freedom: prescribed motion, carried load, or fixed.

The body's surface is frozen in its own frame (its reference placement). At time t the
body is placed by

    x = Q(t) (X - c) + c + d(t),     Q = exp([theta(t)]_x),

c the reference point (``center``), d the translation [m] and theta the rotation vector
[rad]. A component prescribed by ``motion`` follows the integral of its velocity
(``velocity`` [m/s], ``angular_velocity`` [rad/s]; a table is integrated as
:class:`~tetcontact.model.motion.VelocityProfile`), so theta = int omega dt: exact for a
rotation about a fixed axis (for an axis that turns, it is the rotation vector of the
integrated angular velocity, not the composed rotation). A component carried by ``load``
(``force`` [N], ``moment`` [N m] about the current reference point c + d) is an unknown
of the problem, found by the stepper; a component given by neither stays 0 (fixed).

Generalised coordinates ``q = (d_x, d_y, d_z, theta_x, theta_y, theta_z)``: index k < 3
is a translation, k >= 3 a rotation component.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tetcontact.model.load import value_at
from tetcontact.model.motion import VelocityProfile

__all__ = ["COMPONENT_NAMES", "Placement", "RigidMotion", "fit_placement",
           "rotation_matrix", "rotation_vector"]

#: The six components in the order of q (history columns NAME_ux ... NAME_rz).
COMPONENT_NAMES = ("ux", "uy", "uz", "rx", "ry", "rz")


def rotation_matrix(theta: np.ndarray) -> np.ndarray:
    """Q = exp([theta]_x) ``(3, 3)`` of a rotation vector ``theta`` ``(3,)`` [rad]
    (Rodrigues; the identity exactly for theta = 0)."""
    theta = np.asarray(theta, dtype=float)
    a = float(np.linalg.norm(theta))
    if a == 0.0:
        return np.eye(3)
    k = theta / a
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def rotation_vector(Q: np.ndarray) -> np.ndarray:
    """The rotation vector [rad] ``(3,)`` of a rotation matrix ``Q`` ``(3, 3)`` (angle in
    [0, pi])."""
    c = np.clip(0.5 * (np.trace(Q) - 1.0), -1.0, 1.0)
    a = float(np.arccos(c))
    w = np.array([Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]])
    if a < 1e-8:
        return 0.5 * w
    if np.pi - a < 1e-6:  # near pi: from the symmetric part
        B = 0.5 * (Q + np.eye(3))
        k = np.sqrt(np.maximum(np.diag(B), 0.0))
        i = int(np.argmax(k))
        k = B[i] / k[i]
        return a * k / np.linalg.norm(k)
    return a / (2.0 * np.sin(a)) * w


@dataclass(frozen=True)
class Placement:
    """A rigid placement x = Q (X - c) + c + d.

    Attributes:
        Q: Rotation ``(3, 3)``; c: reference point [m] ``(3,)``; d: translation [m]
            ``(3,)``.
    """

    Q: np.ndarray
    c: np.ndarray
    d: np.ndarray

    @property
    def point(self) -> np.ndarray:
        """The reference point's current position c + d [m] ``(3,)``."""
        return self.c + self.d

    def to_world(self, X: np.ndarray) -> np.ndarray:
        """Body-frame points ``(k, 3)`` [m] at their current positions."""
        return (X - self.c) @ self.Q.T + self.c + self.d

    def to_body(self, x: np.ndarray) -> np.ndarray:
        """Current positions ``(k, 3)`` [m] in the body frame (the inverse placement)."""
        return (x - self.c - self.d) @ self.Q + self.c

    def rotate(self, v: np.ndarray) -> np.ndarray:
        """Body-frame vectors ``(k, 3)`` (normals) in the current frame."""
        return v @ self.Q.T

    def unrotate(self, v: np.ndarray) -> np.ndarray:
        """Current-frame vectors ``(k, 3)`` in the body frame."""
        return v @ self.Q


def fit_placement(X: np.ndarray, x: np.ndarray) -> Placement:
    """The placement that carries the points ``X`` ``(k, 3)`` [m] to ``x`` ``(k, 3)``:
    exact when x is a rigid motion of X (least squares otherwise; Kabsch, a proper
    rotation), about the centroid of X. For what has only a body's placed points (its
    VTU), e.g. the snapshot figures redrawn from the files."""
    X, x = np.asarray(X, dtype=float), np.asarray(x, dtype=float)
    c, cx = X.mean(axis=0), x.mean(axis=0)
    U, _, Vt = np.linalg.svd((x - cx).T @ (X - c))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return Placement(U @ D @ Vt, c, cx - c)


@dataclass(frozen=True)
class RigidMotion:
    """The six components of a rigid body: each prescribed (``motion``), carried
    (``load``) or fixed.

    Attributes:
        center: The reference point c [m] ``(3,)``.
        motion: ``(6,)`` entries: a velocity [m/s, rad/s] (float), a
            :class:`VelocityProfile`, or None (not prescribed).
        load: ``(6,)`` entries: a load [N, N m] (float), a :class:`LoadTable`, or None
            (not carried); never both an entry here and in ``motion``.
    """

    center: tuple[float, float, float]
    motion: tuple = (None,) * 6
    load: tuple = (None,) * 6

    def __post_init__(self) -> None:
        if len(self.motion) != 6 or len(self.load) != 6:
            raise ValueError("RigidMotion needs six motion and six load entries")
        both = [COMPONENT_NAMES[k] for k in range(6)
                if self.motion[k] is not None and self.load[k] is not None]
        if both:
            raise ValueError(f"components {both} are both prescribed and loaded")

    @property
    def loaded(self) -> np.ndarray:
        """The load-controlled components (indices into q) ``(m,)`` int, sorted."""
        return np.array([k for k in range(6) if self.load[k] is not None], dtype=np.int64)

    @property
    def is_fixed(self) -> bool:
        """Nothing moves it: no load, and every prescribed velocity is zero at all times."""
        if self.loaded.size:
            return False
        for m in self.motion:
            if isinstance(m, VelocityProfile):
                if any(m.values):
                    return False
            elif m:
                return False
        return True

    @classmethod
    def translating(cls, velocity, center=(0.0, 0.0, 0.0)) -> RigidMotion:
        """A body translating at the constant ``velocity`` ``(3,)`` [m/s] (no rotation, no
        load); ``center`` [m] is its reference point (a translation does not depend on
        it)."""
        return cls(tuple(float(c) for c in center),
                   tuple(float(v) for v in velocity) + (None,) * 3)

    @property
    def rotates(self) -> bool:
        """Whether a rotation component may be nonzero."""
        return any(self.motion[k] is not None or self.load[k] is not None
                   for k in range(3, 6))

    def prescribed(self, t: float) -> np.ndarray:
        """q of the prescribed components at time ``t`` [s] ``(6,)`` (0 elsewhere): each
        velocity's integral from 0."""
        q = np.zeros(6)
        for k, m in enumerate(self.motion):
            if isinstance(m, VelocityProfile):
                q[k] = m.displacement(t)
            elif m is not None:
                q[k] = t * m
        return q

    def loads(self, t: float) -> np.ndarray:
        """The applied loads of the load-controlled components at time ``t`` [s]
        ``(m,)`` [N, N m] (the order of :attr:`loaded`)."""
        out = []
        for k in self.loaded:
            v = self.load[k]
            out.append(value_at(v, t))
        return np.array(out, dtype=float)

    def max_speed(self) -> tuple[float, float]:
        """The largest prescribed translation speed [m/s] and angular speed [rad/s] (each
        component's bound, summed as a vector norm bound)."""
        def bound(m) -> float:
            if m is None:
                return 0.0
            return m.max_speed() if isinstance(m, VelocityProfile) else abs(float(m))
        v = [bound(m) for m in self.motion]
        return float(np.linalg.norm(v[:3])), float(np.linalg.norm(v[3:]))

    def placement(self, q: np.ndarray) -> Placement:
        """The placement of the generalised coordinates ``q`` ``(6,)``."""
        return Placement(rotation_matrix(q[3:]), np.asarray(self.center, dtype=float),
                         np.asarray(q[:3], dtype=float))
