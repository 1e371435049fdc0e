"""The hand's path, p(r) and R(r) for r ∈ [0, 1], r the normalised weighted arc length.

A path generalises the straight line of :mod:`dpct.model.line` (issue 33): after the hand's
start and orientation come segments, each a ``line`` (to a point), an ``arc`` (about an axis,
the hand turning with it) or a ``spline`` (through points, with optional orientations).

**The parameter.** r is the weighted arc length s divided by the path's length L, where

    ds² = |dp|² + (ROTATION_SCALE · dθ)²,

dθ the hand's turn. So |dp/dr|² + ROTATION_SCALE² |ω_r|² = L² at every r: the planner's path
speed ṙ is the same fraction of the path per second everywhere, and a pure turn (the hand
rotating in place) still has a length, ROTATION_SCALE [m/rad] per radian.

**The pieces.** The compiled kernels take the path as K pieces on knots 0 = r_0 < … < r_K = 1.
On piece k, with u = r - r_k,

    p(r) = Σ_j position[k, j] u^j,
    R(r) = base[k] · expm(hat(φ_k(u))),  φ_k(u) = Σ_j rotation[k, j] u^j,

quintics in u. Each piece is the quintic Hermite interpolant of p, dp/dr, d²p/dr² (and of φ,
φ', φ'', from the body angular velocity and its derivative) at its two knots, on knots placed
until the position is within 1e-11 m of the exact curve, the rotation within 1e-11 rad and
the tangent (dp/dr, ROTATION_SCALE ω_r) within 2e-10 L: p, R and their first and second
derivatives are continuous at every knot (C²), and r stays arc length to 1e-9.

**The joins.** Segments must meet C² (position, tangent and curvature; ω and dω/dr). A join
that does not, a corner or a tangent join with a jump of curvature, needs ``blend`` [m] on
the later segment: ``blend``/2 of weighted arc length on each side of the join is replaced by
a quintic in a local parameter that matches position, tangent and curvature (rotation, ω,
dω/dr) at both ends, reparametrised by arc length, so the path is C² there too.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline, PPoly
from scipy.spatial.transform import Rotation

from dpct.arrays import frozen
from dpct.errors import InvalidScenario
from dpct.numbers import is_number, real_array, unit_norm_problem

#: The length of a turn [m/rad]: ds² = |dp|² + (ROTATION_SCALE · dθ)², so turning the hand by
#: 1 rad counts as far along the path as moving it by 0.1 m.
ROTATION_SCALE: float = 0.1

_POSITION_TOLERANCE = 1e-11  # [m]: a piece's position against the exact curve
_ROTATION_TOLERANCE = 1e-11  # [rad]: a piece's rotation against the exact one
_TANGENT_TOLERANCE = 2e-10  # [1]: (dp/dr, ROTATION_SCALE ω_r) against the exact one, per L
_JOIN_TOLERANCE = 1e-9  # [1] and [1/m]: tangent and curvature jumps of a C² join
_AXIS_TOLERANCE = 1e-9  # [1]: an arc's axis is of unit length
_GEOMETRY_TOLERANCE = 1e-9  # [m]: a zero length, a zero radius
_MAX_INTERVALS = 20000  # knots per segment before it is refused as too sharply curved
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(12)
# values at the Gauss nodes -> the Legendre coefficients of the polynomial through them
_LEGENDRE = (
    np.polynomial.legendre.legvander(_GAUSS_NODES, _GAUSS_NODES.size - 1) * _GAUSS_WEIGHTS[:, None]
).T * (np.arange(_GAUSS_NODES.size) + 0.5)[:, None]
_SUBDIVISIONS = 8  # Gauss-Legendre cells per interval of a curve's own parameter
_SLOWEST = 1e-3  # a curve's slowest weighted speed, per its mean, before it is refused
_SERIES_BELOW = 0.2  # [rad]: the SO(3) coefficients by their Taylor series below this angle
_FIELDS = {
    "line": ("kind", "to", "blend"),
    "arc": ("kind", "center", "axis", "angle", "blend"),
    "spline": ("kind", "points", "orientations", "blend"),
}
_REQUIRED = {"line": ("to",), "arc": ("center", "axis", "angle"), "spline": ("points",)}


# --- SO(3) -----------------------------------------------------------------------------------


def _hat(v: np.ndarray) -> np.ndarray:
    """The cross-product matrices of vectors (..., 3), shape (..., 3, 3)."""
    out = np.zeros((*v.shape, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _series_table() -> np.ndarray:
    """The Taylor coefficients of :func:`_so3_coefficients`' five functions in θ², (5, 9)."""
    f = math.factorial
    return np.array(
        [
            [
                (-1) ** n / f(2 * n + 1),
                (-1) ** n / f(2 * n + 2),
                (-1) ** n / f(2 * n + 3),
                (-1) ** (n + 1) * (2 * n + 2) / f(2 * n + 4),
                (-1) ** (n + 1) * (2 * n + 2) / f(2 * n + 5),
            ]
            for n in range(9)
        ]
    ).T


_SERIES = _series_table()


def _so3_coefficients(phi: np.ndarray) -> np.ndarray:
    """The five coefficients of SO(3)'s maps at the angle θ = |φ|, shape (5, ...).

    They are sin θ/θ, (1 - cos θ)/θ², (θ - sin θ)/θ³ and the last two's θ-derivatives over θ.

    For rotation vectors φ (..., 3); by their Taylor series below 0.2 rad, where the closed
    forms lose digits.
    """
    theta2 = np.einsum("...i,...i->...", phi, phi)
    theta = np.sqrt(theta2)
    small = theta < _SERIES_BELOW
    if np.all(small):
        table = _SERIES.reshape(*_SERIES.shape, *(1,) * theta2.ndim)
        total = table[:, -1] * np.ones_like(theta2)
        for n in range(_SERIES.shape[1] - 2, -1, -1):
            total = table[:, n] + theta2 * total
        return total
    out = np.empty((5, *theta.shape))
    if np.any(small):
        x = theta2[small]
        total = np.repeat(_SERIES[:, -1:], x.size, axis=1)
        for n in range(_SERIES.shape[1] - 2, -1, -1):
            total = _SERIES[:, n : n + 1] + x * total
        out[:, small] = total
    if not np.all(small):
        t = theta[~small]
        sin, cos = np.sin(t), np.cos(t)
        out[:, ~small] = (
            sin / t,
            (1.0 - cos) / t**2,
            (t - sin) / t**3,
            (t * sin - 2.0 * (1.0 - cos)) / t**4,
            ((1.0 - cos) * t - 3.0 * (t - sin)) / t**5,
        )
    return out


def _expm(phi: np.ndarray) -> np.ndarray:
    """expm(hat(φ)) for rotation vectors (..., 3) [rad], shape (..., 3, 3) (Rodrigues)."""
    sinc, a, _, _, _ = _so3_coefficients(phi)
    hat = _hat(phi)
    return np.eye(3) + sinc[..., None, None] * hat + a[..., None, None] * (hat @ hat)


def _jr(phi: np.ndarray) -> np.ndarray:
    """The right Jacobian J_r(φ): d/dt expm(hat φ) = expm(hat φ) hat(J_r(φ) φ̇), (..., 3, 3)."""
    _, a, b, _, _ = _so3_coefficients(phi)
    hat = _hat(phi)
    return np.eye(3) - a[..., None, None] * hat + b[..., None, None] * (hat @ hat)


def _jr_apply(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    """J_r(φ) v, the body angular velocity of expm(hat φ) for φ̇ = v, shape (..., 3)."""
    _, a, b, _, _ = _so3_coefficients(phi)
    across = _cross(phi, v)
    return v - a[..., None] * across + b[..., None] * _cross(phi, across)


def _jr_dot(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(d/dt J_r(φ)) v for φ̇ = v: the term of the body angular acceleration without φ̈."""
    _, _, b, alpha, beta = _so3_coefficients(phi)
    along = np.einsum("...i,...i->...", phi, v)[..., None]
    across = _cross(phi, v)
    return (
        -alpha[..., None] * along * across
        + beta[..., None] * along * _cross(phi, across)
        + b[..., None] * _cross(v, across)
    )


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The cross products a × b over leading axes, (..., 3) (np.cross without its overhead)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _log(rotation: np.ndarray) -> np.ndarray:
    """The rotation vectors (..., 3) [rad] of rotation matrices (..., 3, 3), angles in [0, π]."""
    shape = rotation.shape[:-2]
    vectors = Rotation.from_matrix(rotation.reshape(-1, 3, 3)).as_rotvec()
    return vectors.reshape(*shape, 3)


def _apply(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """The products matrix @ vector over leading axes: (..., 3, 3) and (..., 3) to (..., 3)."""
    return np.einsum("...ij,...j->...i", matrix, vector)


# --- quintics --------------------------------------------------------------------------------


def _polynomial(coefficients: np.ndarray, u: np.ndarray, nu: int = 0) -> np.ndarray:
    """The nu-th u-derivative of Σ_j coefficients[..., j, :] u^j, by Horner.

    For nu = 0 it is exactly ``c0 + u*(c1 + u*(c2 + ...))``, so a line's pieces (c2..c5 = 0)
    give ``c0 + u*c1`` bit for bit.
    """
    degree = coefficients.shape[-2] - 1
    u = np.asarray(u, dtype=float)[..., None]

    def term(j: int) -> np.ndarray:
        c = coefficients[..., j, :]
        return c if nu == 0 else c * float(math.perm(j, nu))

    result = term(degree)
    for j in range(degree - 1, nu - 1, -1):
        result = term(j) + u * result
    return result


def _quintic(h: np.ndarray, y0, d0, dd0, y1, d1, dd1) -> np.ndarray:
    """Coefficients (n, 6, 3) of the quintic on [0, h] with these values and derivatives.

    Args:
        h: the intervals' widths, shape (n,).
        y0: the value at u = 0, shape (n, 3).
        d0: the first derivative there, shape (n, 3).
        dd0: the second derivative there, shape (n, 3).
        y1: the value at u = h, shape (n, 3).
        d1: the first derivative there, shape (n, 3).
        dd1: the second derivative there, shape (n, 3).
    """
    h = np.asarray(h, dtype=float)[:, None]
    c2 = 0.5 * dd0
    delta = y1 - (y0 + h * (d0 + h * c2))
    delta1 = (d1 - (d0 + 2.0 * h * c2)) * h
    delta2 = (dd1 - dd0) * (h * h)
    c3 = (10.0 * delta - 4.0 * delta1 + 0.5 * delta2) / h**3
    c4 = (-15.0 * delta + 7.0 * delta1 - delta2) / h**4
    c5 = (6.0 * delta - 3.0 * delta1 + 0.5 * delta2) / h**5
    return np.stack(np.broadcast_arrays(y0, d0, c2, c3, c4, c5), axis=-2)


def _rotation_ends(psi: np.ndarray, rate: np.ndarray, acceleration: np.ndarray):
    """φ' and φ'' at the end of a piece whose rotation vector there is ψ.

    Args:
        psi: φ at the end, shape (n, 3) [rad].
        rate: the body angular velocity there, shape (n, 3).
        acceleration: its derivative, shape (n, 3).
    """
    jacobian = _jr(psi)
    first = np.linalg.solve(jacobian, rate[..., None])[..., 0]
    second = acceleration - _jr_dot(psi, first)
    return first, np.linalg.solve(jacobian, second[..., None])[..., 0]


# --- the exact geometry, in each segment's own weighted arc length s ----------------------------


class _Jet(NamedTuple):
    """The exact path at points of a segment, derivatives in its weighted arc length s."""

    position: np.ndarray  # (n, 3) [m]
    tangent: np.ndarray  # dp/ds (n, 3) [1]
    curvature: np.ndarray  # d²p/ds² (n, 3) [1/m]
    rotation: np.ndarray  # (n, 3, 3)
    angular: np.ndarray  # body ω_s, R^T dR/ds = hat(ω_s) (n, 3) [rad/m]
    angular_rate: np.ndarray  # dω_s/ds, body (n, 3) [rad/m²]

    def take(self, index: np.ndarray) -> _Jet:
        """The jets of the points ``index``."""
        return _Jet(*(field[index] for field in self))

    @staticmethod
    def joined(jets: Sequence[_Jet]) -> _Jet:
        """The jets of several batches of points, one after the other."""
        return _Jet(*(np.concatenate(fields) for fields in zip(*jets, strict=True)))


class _Piece(Protocol):
    """A stretch of the exact path, evaluated in its own weighted arc length s ∈ [0, length]."""

    length: float  # [m]
    linear: bool  # a straight line without a turn: one knot interval
    turns: bool  # whether the hand's orientation changes on it
    rotation: np.ndarray  # the orientation where it does not turn (3, 3)
    key: str  # the scenario key to name

    def jet(self, s: np.ndarray) -> _Jet:
        """The path at s, shape (n,) [m]."""
        ...

    def initial(self) -> np.ndarray:
        """The knots [m] to start the fit with: 0, any s where a third derivative jumps, length."""
        ...


def _still(n: int, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A fixed orientation at n points: rotation, angular velocity and its rate."""
    return np.broadcast_to(rotation, (n, 3, 3)).copy(), np.zeros((n, 3)), np.zeros((n, 3))


class _LinePiece:
    """A straight segment from ``start`` to ``end`` at the fixed ``rotation``."""

    linear, turns = True, False

    def __init__(self, start: np.ndarray, end: np.ndarray, rotation: np.ndarray, key: str):
        self.start, self.delta, self.rotation, self.key = start, end - start, rotation, key
        self.length = float(np.linalg.norm(self.delta))

    def jet(self, s: np.ndarray) -> _Jet:
        """The line at s [m]."""
        s = np.asarray(s, dtype=float)
        fraction = s / self.length
        direction = np.broadcast_to(self.delta / self.length, (s.size, 3))
        return _Jet(
            self.start + fraction[:, None] * self.delta,
            direction.copy(),
            np.zeros((s.size, 3)),
            *_still(s.size, self.rotation),
        )

    def initial(self) -> np.ndarray:
        """One knot interval [m]."""
        return np.array([0.0, self.length])


class _ArcPiece:
    """A circular arc about the axis ``axis`` through ``center``; the hand turns with it."""

    linear, turns = False, True

    def __init__(
        self, start: np.ndarray, rotation: np.ndarray, center, axis, angle: float, key: str
    ) -> None:
        offset = start - center
        self.axial = center + axis * float(axis @ offset)
        self.across = offset - axis * float(axis @ offset)
        self.ring = _cross(axis, offset)
        self.radius = float(np.linalg.norm(self.across))
        self.axis, self.angle, self.start_rotation, self.key = axis, angle, rotation, key
        self.rotation = rotation
        self.length = abs(angle) * math.hypot(self.radius, ROTATION_SCALE)

    def jet(self, s: np.ndarray) -> _Jet:
        """The arc at s [m]."""
        s = np.asarray(s, dtype=float)
        rate = self.angle / self.length  # dθ/ds [rad/m]
        theta = (rate * s)[:, None]
        cos, sin = np.cos(theta), np.sin(theta)
        rotation = _expm(theta * self.axis) @ self.start_rotation
        body = np.einsum("nji,j->ni", rotation, rate * self.axis)
        return _Jet(
            self.axial + cos * self.across + sin * self.ring,
            rate * (cos * self.ring - sin * self.across),
            -(rate**2) * (cos * self.across + sin * self.ring),
            rotation,
            body,
            np.zeros_like(body),
        )

    def initial(self) -> np.ndarray:
        """Knots 0.1 rad apart [m]."""
        return np.linspace(0.0, self.length, max(2, math.ceil(abs(self.angle) / 0.1)) + 1)


class _Curve:
    """A curve given in a parameter t of its own, reparametrised by weighted arc length.

    The position is a piecewise polynomial p(t); the rotation is ``base · expm(hat φ(t))`` for
    a piecewise polynomial φ(t) of rotation vectors, or ``base`` when there is none. The
    weighted speed ds/dt is a Legendre polynomial through its values at 12 Gauss nodes on
    each of 8 cells per interval of p and φ (exact to rounding there), so that s(t) is its
    integral and t(s) follows by Newton's method on it.
    """

    linear = False

    def __init__(
        self, position: PPoly, phi: PPoly | None, base: np.ndarray, breaks, key: str
    ) -> None:
        self.position, self.phi, self.rotation, self.key = position, phi, base, key
        self.turns = phi is not None
        breaks = np.asarray(breaks, dtype=float)
        cells = np.linspace(0.0, 1.0, _SUBDIVISIONS + 1)[:-1]
        grid = (breaks[:-1, None] + np.diff(breaks)[:, None] * cells).ravel()
        self.grid = np.append(grid, breaks[-1])
        a, b = self.grid[:-1], self.grid[1:]
        speeds = self._speed(a[:, None] + (b - a)[:, None] * (0.5 * (_GAUSS_NODES + 1.0)))
        self.half = 0.5 * (b - a)
        self.speed = speeds @ _LEGENDRE.T  # (cells, 12) Legendre coefficients in x ∈ [-1, 1]
        self.integral = np.polynomial.legendre.legint(self.speed, lbnd=-1.0, axis=1)
        pieces = self.half * (speeds @ _GAUSS_WEIGHTS)
        self.cumulative = np.concatenate([[0.0], np.cumsum(pieces)])
        self.length = float(self.cumulative[-1])
        self.breaks = self.cumulative[::_SUBDIVISIONS]
        slowest = float(np.min(speeds)) if self.length > 0 else 0.0
        self.slow = slowest < _SLOWEST * self.length / (breaks[-1] - breaks[0])

    def _derivatives(self, t: np.ndarray):
        """p, p_t, p_tt, R, the body angular velocity w_t and its t-derivative at t."""
        p, p1, p2 = (self.position(t, nu) for nu in (0, 1, 2))
        if self.phi is None:
            return (p, p1, p2, *_still(t.size, self.rotation))
        phi, phi1, phi2 = (self.phi(t, nu) for nu in (0, 1, 2))
        w = _jr_apply(phi, phi1)
        w1 = _jr_apply(phi, phi2) + _jr_dot(phi, phi1)
        return p, p1, p2, self.rotation @ _expm(phi), w, w1

    def _speed(self, t: np.ndarray) -> np.ndarray:
        p1 = self.position(t, 1)
        speed2 = np.einsum("...i,...i->...", p1, p1)
        if self.phi is not None:
            phi = self.phi(t)
            w = _jr_apply(phi, self.phi(t, 1))
            speed2 = speed2 + ROTATION_SCALE**2 * np.einsum("...i,...i->...", w, w)
        return np.sqrt(speed2)

    def parameter(self, s: np.ndarray) -> np.ndarray:
        """The parameter t at weighted arc length s [m], by Newton on s(t)."""
        s = np.asarray(s, dtype=float)
        t = np.interp(s, self.cumulative, self.grid)
        span = self.grid[-1] - self.grid[0]
        legval = np.polynomial.legendre.legval
        for _ in range(30):
            cell = np.clip(np.searchsorted(self.grid, t, side="right") - 1, 0, self.grid.size - 2)
            x = (t - self.grid[cell]) / self.half[cell] - 1.0
            arc = self.cumulative[cell] + self.half[cell] * legval(
                x, self.integral[cell].T, tensor=False
            )
            step = (arc - s) / legval(x, self.speed[cell].T, tensor=False)
            t = np.clip(t - step, self.grid[0], self.grid[-1])
            if np.max(np.abs(step), initial=0.0) <= 1e-15 * span:
                break
        return t

    def jet(self, s: np.ndarray) -> _Jet:
        """The curve at s [m], derivatives by the chain rule through t(s)."""
        p, p1, p2, rotation, w, w1 = self._derivatives(self.parameter(s))
        speed = np.sqrt(
            np.einsum("ni,ni->n", p1, p1) + ROTATION_SCALE**2 * np.einsum("ni,ni->n", w, w)
        )[:, None]
        accel = (
            np.einsum("ni,ni->n", p1, p2)[:, None]
            + ROTATION_SCALE**2 * np.einsum("ni,ni->n", w, w1)[:, None]
        ) / speed
        tangent, angular = p1 / speed, w / speed
        return _Jet(
            p,
            tangent,
            (p2 - tangent * accel) / speed**2,
            rotation,
            angular,
            (w1 - angular * accel) / speed**2,
        )

    def initial(self) -> np.ndarray:
        """The breaks of p(t) and φ(t), where the third derivatives jump, and their middles."""
        middles = 0.5 * (self.breaks[:-1] + self.breaks[1:])
        return np.sort(np.concatenate([self.breaks, middles]))


class _Trimmed:
    """A piece without ``head`` [m] at its start and ``tail`` [m] at its end (for blends)."""

    def __init__(self, piece: _Piece, head: float, tail: float) -> None:
        self.piece, self.head = piece, head
        self.length = piece.length - head - tail
        self.linear, self.turns, self.rotation = piece.linear, piece.turns, piece.rotation
        self.key = piece.key

    def jet(self, s: np.ndarray) -> _Jet:
        """The piece at s from the trimmed start [m]."""
        return self.piece.jet(np.asarray(s, dtype=float) + self.head)

    def initial(self) -> np.ndarray:
        """The piece's own initial knots within the trimmed stretch [m]."""
        inner = self.piece.initial() - self.head
        inner = inner[(inner > 0.0) & (inner < self.length)]
        return np.concatenate([[0.0], inner, [self.length]])


# --- fitting the quintic pieces --------------------------------------------------------------


class _Fit(NamedTuple):
    position: np.ndarray  # (n, 6, 3)
    base: np.ndarray  # (n, 3, 3)
    rotation: np.ndarray  # (n, 6, 3)


def _coefficients(piece: _Piece, a: _Jet, b: _Jet, h: np.ndarray, length: float) -> _Fit:
    """The quintic Hermite pieces from jets ``a`` to jets ``b``, h apart in r."""
    n = h.size
    if piece.linear:
        position = np.zeros((n, 6, 3))
        position[:, 0] = a.position
        position[:, 1] = (b.position - a.position) / h[:, None]
    else:
        position = _quintic(
            h,
            a.position,
            length * a.tangent,
            length**2 * a.curvature,
            b.position,
            length * b.tangent,
            length**2 * b.curvature,
        )
    if not piece.turns:
        base, _, _ = _still(n, piece.rotation)
        return _Fit(position, base, np.zeros((n, 6, 3)))
    psi = _log(np.swapaxes(a.rotation, -1, -2) @ b.rotation)
    first, second = _rotation_ends(psi, length * b.angular, length**2 * b.angular_rate)
    rotation = _quintic(
        h, np.zeros((n, 3)), length * a.angular, length**2 * a.angular_rate, psi, first, second
    )
    return _Fit(position, a.rotation, rotation)


def _fitted_rotation(fit: _Fit, k: np.ndarray, u: np.ndarray):
    """R and the world ω_r of the fitted pieces k at u."""
    phi = _polynomial(fit.rotation[k], u)
    rotation = fit.base[k] @ _expm(phi)
    body = _jr_apply(phi, _polynomial(fit.rotation[k], u, 1))
    return rotation, _apply(rotation, body)


_FRACTIONS = np.array([0.25, 0.5, 0.75])  # where a knot interval is checked


def _checked(s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """The points [m] at which the knot intervals [s0, s1] are checked, (n * 3,)."""
    return (s0[:, None] + (s1 - s0)[:, None] * _FRACTIONS).ravel()


def _misfit(piece: _Piece, h: np.ndarray, fit: _Fit, exact: _Jet) -> np.ndarray:
    """How far each knot interval (h in s) misses the piece, per the tolerances, (n,) [1].

    ``exact`` is the piece at :func:`_checked` points; the fit is in s (derivatives in s).
    """
    k = np.repeat(np.arange(h.size), _FRACTIONS.size)
    u = (h[:, None] * _FRACTIONS).ravel()
    position = _polynomial(fit.position[k], u)
    ratio = np.linalg.norm(position - exact.position, axis=-1) / _POSITION_TOLERANCE
    along = _polynomial(fit.position[k], u, 1) - exact.tangent
    turning = np.zeros(k.size)
    if piece.turns:
        rotation, world = _fitted_rotation(fit, k, u)
        angle = np.linalg.norm(rotation - exact.rotation, axis=(-2, -1)) / math.sqrt(2.0)
        ratio = np.maximum(ratio, angle / _ROTATION_TOLERANCE)
        exact_world = _apply(exact.rotation, exact.angular)
        turning = ROTATION_SCALE * np.linalg.norm(world - exact_world, axis=-1)
    tangent = np.hypot(np.linalg.norm(along, axis=-1), turning)
    ratio = np.maximum(ratio, tangent / _TANGENT_TOLERANCE)
    return ratio.reshape(h.size, _FRACTIONS.size).max(axis=1)


def _split(lo: np.ndarray, hi: np.ndarray, parts: np.ndarray, sigma: np.ndarray):
    """Intervals lo..hi (knot indices) each split into ``parts``: the new knots and intervals.

    Returns the new knots' s [m] and the new intervals' (lo, hi), the new knots numbered on
    from ``sigma.size``.
    """
    owner = np.repeat(np.arange(lo.size), parts - 1)
    offsets = np.concatenate([np.arange(1, m) / m for m in parts])
    new = sigma[lo[owner]] + (sigma[hi[owner]] - sigma[lo[owner]]) * offsets
    inner = np.split(sigma.size + np.arange(new.size), np.cumsum(parts - 1)[:-1])
    chains = [np.concatenate([[a], i, [b]]) for a, i, b in zip(lo, inner, hi, strict=True)]
    return new, np.concatenate([c[:-1] for c in chains]), np.concatenate([c[1:] for c in chains])


def _knots(piece: _Piece, end: _Jet | None) -> tuple[np.ndarray, _Jet]:
    """Knots s [m] on which the quintics follow the piece, and the jets there.

    The intervals that miss are split, into as many parts as the tangent's error (of order
    h⁵) asks for, until none misses. The last jet is ``end`` where given.
    """
    sigma = piece.initial()
    if piece.linear:
        jets = piece.jet(sigma)
        return sigma, jets if end is None else _Jet.joined([jets.take(np.arange(1)), end])
    lo, hi = np.arange(sigma.size - 1), np.arange(1, sigma.size)
    both = piece.jet(np.concatenate([sigma, _checked(sigma[lo], sigma[hi])]))
    jets, exact = both.take(np.arange(sigma.size)), both.take(np.arange(sigma.size, len(both[0])))
    if end is not None:
        jets = _Jet.joined([jets.take(np.arange(sigma.size - 1)), end])
    done: list[np.ndarray] = [np.zeros(1, dtype=int)]
    while True:
        h = sigma[hi] - sigma[lo]  # the fit in s itself: derivatives in s, L = 1
        ratio = _misfit(piece, h, _coefficients(piece, jets.take(lo), jets.take(hi), h, 1.0), exact)
        done.append(hi[ratio <= 1.0])
        bad = ratio > 1.0
        if not bad.any():
            break
        parts = np.clip(np.ceil(1.2 * ratio[bad] ** 0.2), 2, 64).astype(int)
        if sigma.size + parts.sum() > _MAX_INTERVALS:
            raise InvalidScenario(
                piece.key,
                "the segment is too sharply curved to follow to 1e-10 m",
                "smooth it: fewer or more widely spaced points, or a longer blend",
            )
        new, lo, hi = _split(lo[bad], hi[bad], parts, sigma)
        count = new.size
        sigma = np.concatenate([sigma, new])
        both = piece.jet(np.concatenate([new, _checked(sigma[lo], sigma[hi])]))
        jets = _Jet.joined([jets, both.take(np.arange(count))])
        exact = both.take(np.arange(count, len(both[0])))
    order = np.concatenate(done)
    order = order[np.argsort(sigma[order])]
    return sigma[order], jets.take(order)


def _assemble(pieces: list[_Piece]) -> tuple[Pieces, float]:
    """The quintic pieces of a chain of exact pieces, and the path's length L [m].

    Each piece's last jet is the next one's first, so that the quintics meet exactly.
    """
    lengths = np.array([piece.length for piece in pieces])
    length = float(lengths.sum())
    ends = np.concatenate([[0.0], np.cumsum(lengths)]) / length
    ends[-1] = 1.0
    knots, fits = [np.zeros(1)], []
    for i, piece in enumerate(pieces):
        following = pieces[i + 1].jet(np.zeros(1)) if i + 1 < len(pieces) else None
        sigma, jets = _knots(piece, following)
        r = ends[i] + (ends[i + 1] - ends[i]) * (sigma / piece.length)
        r[0], r[-1] = ends[i], ends[i + 1]
        index = np.arange(sigma.size - 1)
        fits.append(
            _coefficients(piece, jets.take(index), jets.take(index + 1), np.diff(r), length)
        )
        knots.append(r[1:])
    position, base, rotation = (np.concatenate(parts) for parts in zip(*fits, strict=True))
    turns = bool(np.any(rotation != 0.0))
    return Pieces(np.concatenate(knots), position, base, rotation, turns), length


# --- the value objects -----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Pieces:
    """The path as the compiled kernels take it: K quintic pieces in r.

    On piece k, for r in [knots[k], knots[k+1]] and u = r - knots[k],
    p(r) = Σ_j position[k, j] u^j and R(r) = base[k] · expm(hat(φ_k(u))) with
    φ_k(u) = Σ_j rotation[k, j] u^j, φ_k(0) = 0 (the rotation vector relative to base[k],
    in the hand's frame at knots[k]).

    Attributes:
        knots: 0 = knots[0] < … < knots[K] = 1, shape (K + 1,) [1].
        position: the position's coefficients, shape (K, 6, 3) [m].
        base: the orientation at each piece's start, shape (K, 3, 3).
        rotation: the rotation vector's coefficients, shape (K, 6, 3) [rad].
        turns: whether R(r) changes anywhere (a rotation coefficient is not 0).
    """

    knots: np.ndarray
    position: np.ndarray
    base: np.ndarray
    rotation: np.ndarray
    turns: bool

    def __post_init__(self) -> None:
        knots = frozen(self.knots, contiguous=True)
        if knots.ndim != 1 or knots.size < 2:
            raise ValueError(f"Pieces.knots has shape {knots.shape}, expected (K + 1,), K >= 1")
        if knots[0] != 0.0 or knots[-1] != 1.0 or not np.all(np.diff(knots) > 0.0):
            raise ValueError("Pieces.knots must increase strictly from 0 to 1")
        object.__setattr__(self, "knots", knots)
        count = knots.size - 1
        for name, shape in (
            ("position", (count, 6, 3)),
            ("base", (count, 3, 3)),
            ("rotation", (count, 6, 3)),
        ):
            value = frozen(getattr(self, name), contiguous=True)
            if value.shape != shape:
                raise ValueError(f"Pieces.{name} has shape {value.shape}, expected {shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"Pieces.{name} is not finite")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "turns", bool(self.turns))

    @property
    def count(self) -> int:
        """K, the number of pieces."""
        return self.knots.size - 1


@dataclass(frozen=True, eq=False)
class HandPath:
    """The hand's path p(r), R(r) for r ∈ [0, 1], r the normalised weighted arc length.

    |dp/dr|² + ROTATION_SCALE² |ω_r|² = L² everywhere (to 1e-9 relative), and p, R and their
    first and second r-derivatives are continuous. Evaluation takes a scalar r or an array of
    any shape; an r outside [0, 1] extends the first or last piece.

    Attributes:
        pieces: the quintic pieces.
        length: L, the weighted arc length [m].
    """

    pieces: Pieces
    length: float

    def __post_init__(self) -> None:
        if not isinstance(self.pieces, Pieces):
            raise TypeError(f"HandPath.pieces takes a Pieces, got {type(self.pieces).__name__}")
        length = float(self.length)
        if not (math.isfinite(length) and length > 0.0):
            raise ValueError(f"HandPath.length must be finite and positive, got {length}")
        object.__setattr__(self, "length", length)

    @classmethod
    def line(cls, start: ArrayLike, end: ArrayLike, rotation: ArrayLike) -> HandPath:
        """The straight line of :class:`dpct.model.line.Line`: one piece, start + r (end - start).

        Args:
            start: hand position at r = 0, shape (3,) [m].
            end: hand position at r = 1, shape (3,) [m].
            rotation: the fixed hand orientation, shape (3, 3).
        """
        start, end, rotation = (np.asarray(v, dtype=float) for v in (start, end, rotation))
        if start.shape != (3,) or end.shape != (3,) or rotation.shape != (3, 3):
            raise ValueError("HandPath.line takes start (3,), end (3,) and rotation (3, 3)")
        position = np.zeros((1, 6, 3))
        position[0, 0], position[0, 1] = start, end - start
        length = float(np.linalg.norm(end - start))
        if length <= 0.0:
            raise ValueError("HandPath.line: start and end coincide")
        pieces = Pieces(np.array([0.0, 1.0]), position, rotation[None], np.zeros((1, 6, 3)), False)
        return cls(pieces, length)

    @classmethod
    def from_segments(
        cls,
        start: ArrayLike,
        rotation: ArrayLike,
        segments: Sequence[dict[str, Any]],
        key: str = "hand.path",
    ) -> HandPath:
        """The path of ``[[hand.path]]`` segments, from ``start`` at ``rotation``.

        Each segment is a table with a ``kind``:

        - ``"line"``, ``to`` [m]: straight to a point; the orientation stays.
        - ``"arc"``, ``center`` [m], ``axis`` (unit), ``angle`` [rad]: from where the path is,
          right-handed about the axis through the center; the orientation turns with it.
        - ``"spline"``, ``points`` [m], optional ``orientations`` (quaternions [x, y, z, w],
          one per point): from where the path is through the points (at least 2), a natural
          cubic spline in the weighted chord length (straight through collinear points),
          with the orientation a natural cubic spline of rotation vectors relative to the
          incoming orientation (consecutive orientations less than 180° apart), or constant.

        Any segment after the first may give ``blend`` [m]: the weighted arc length around its
        join with the one before that is replaced by a C² transition. A join that is not C²
        needs one; a blend may be at most half of either neighbouring segment.

        Args:
            start: where the path starts, shape (3,) [m].
            rotation: the hand's orientation there, shape (3, 3).
            segments: the segments, as read from the scenario.
            key: the segments' scenario key, for the messages.

        Raises:
            InvalidScenario: a segment is malformed, degenerate, or joins the path before it
                with a corner or a jump of curvature and no blend.
        """
        parent = key.rpartition(".")[0] or key
        start = _vector(start, f"{parent}.start", (3,), "[x, y, z] in m")
        rotation = _rotation_matrix(rotation, f"{parent}.orientation")
        if isinstance(segments, str | bytes | dict) or not isinstance(segments, Sequence):
            raise InvalidScenario(key, "expected a list of segments", "give [[hand.path]] tables")
        if not segments:
            raise InvalidScenario(key, "the path has no segments", "give at least one segment")
        built: list[_Piece] = []
        blends: list[float | None] = []
        point, orientation = start, rotation
        for i, segment in enumerate(segments):
            piece, blend = _segment(segment, f"{key}[{i}]", point, orientation, i == 0)
            end = piece.jet(np.array([piece.length]))
            point, orientation = end.position[0], end.rotation[0]
            built.append(piece)
            blends.append(blend)
        pieces, length = _assemble(_chain(built, blends, key))
        return cls(pieces, length)

    # --- evaluation --------------------------------------------------------------------------

    def _locate(self, r: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        r = np.asarray(r, dtype=float)
        knots = self.pieces.knots
        k = np.clip(np.searchsorted(knots, r, side="right") - 1, 0, knots.size - 2)
        return k, r - knots[k]

    def point(self, r: ArrayLike) -> np.ndarray:
        """Hand position p(r), shape (3,) for a scalar, (..., 3) for an array [m]."""
        k, u = self._locate(r)
        return _polynomial(self.pieces.position[k], u)

    def tangent(self, r: ArrayLike) -> np.ndarray:
        """dp/dr, shape (..., 3) [m]."""
        k, u = self._locate(r)
        return _polynomial(self.pieces.position[k], u, 1)

    def curvature(self, r: ArrayLike) -> np.ndarray:
        """d²p/dr², shape (..., 3) [m]."""
        k, u = self._locate(r)
        return _polynomial(self.pieces.position[k], u, 2)

    def rotation_at(self, r: ArrayLike) -> np.ndarray:
        """Hand orientation R(r) in the world, shape (3, 3) or (..., 3, 3)."""
        k, u = self._locate(r)
        base = self.pieces.base[k]
        if not self.pieces.turns:
            return base.copy()
        return base @ _expm(_polynomial(self.pieces.rotation[k], u))

    def angular(self, r: ArrayLike) -> np.ndarray:
        """World-frame ω_r with dR/dr = hat(ω_r) R, shape (..., 3) [rad]."""
        k, u = self._locate(r)
        if not self.pieces.turns:
            return np.zeros((*np.shape(u), 3))
        coefficients = self.pieces.rotation[k]
        phi = _polynomial(coefficients, u)
        rotation = self.pieces.base[k] @ _expm(phi)
        return _apply(rotation, _jr_apply(phi, _polynomial(coefficients, u, 1)))

    def angular_rate(self, r: ArrayLike) -> np.ndarray:
        """dω_r/dr in the world frame, shape (..., 3) [rad]."""
        k, u = self._locate(r)
        if not self.pieces.turns:
            return np.zeros((*np.shape(u), 3))
        coefficients = self.pieces.rotation[k]
        phi = _polynomial(coefficients, u)
        rate, accel = (_polynomial(coefficients, u, nu) for nu in (1, 2))
        body = _jr_apply(phi, accel) + _jr_dot(phi, rate)
        return _apply(self.pieces.base[k] @ _expm(phi), body)

    @functools.cached_property
    def start(self) -> np.ndarray:
        """p(0), shape (3,) [m]."""
        return frozen(self.point(0.0))

    @functools.cached_property
    def end(self) -> np.ndarray:
        """p(1), shape (3,) [m]."""
        return frozen(self.point(1.0))

    @property
    def turns(self) -> bool:
        """Whether the hand's orientation changes along the path."""
        return self.pieces.turns

    @property
    def is_line(self) -> bool:
        """Whether the path is one straight piece without a turn (what :meth:`line` builds)."""
        return (
            self.pieces.count == 1
            and not self.pieces.turns
            and not np.any(self.pieces.position[0, 2:])
        )

    def nearest(self, point: ArrayLike) -> float:
        """The r of the path's point nearest to ``point`` [m] (orientation aside), to 1e-9.

        Every piece is sampled, then refined by Newton's method on (p(r) - point)·p'(r) = 0
        within the piece; the nearest of all candidates wins.
        """
        target = np.asarray(point, dtype=float)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ValueError(f"HandPath.nearest takes a finite point (3,), got {target.shape}")
        knots, coefficients = self.pieces.knots, self.pieces.position
        width = np.diff(knots)
        samples = np.linspace(0.0, 1.0, 9)
        u_all = width[:, None] * samples  # (K, 9)
        distance = np.linalg.norm(_polynomial(coefficients[:, None], u_all) - target, axis=-1)
        best = np.argmin(distance, axis=1)
        u = u_all[np.arange(width.size), best]
        for _ in range(50):
            offset = _polynomial(coefficients, u) - target
            first, second = _polynomial(coefficients, u, 1), _polynomial(coefficients, u, 2)
            slope = np.einsum("ki,ki->k", offset, first)
            bend = np.einsum("ki,ki->k", first, first) + np.einsum("ki,ki->k", offset, second)
            bend = np.where(bend > 0.0, bend, np.einsum("ki,ki->k", first, first) + 1e-300)
            step = np.clip(slope / bend, u - width, u)
            u = u - step
            if np.max(np.abs(step)) <= 1e-15:
                break
        candidates = np.concatenate([knots[:-1] + u, (knots[:-1, None] + u_all).ravel()])
        distances = np.linalg.norm(self.point(candidates) - target, axis=-1)
        return float(np.clip(candidates[np.argmin(distances)], 0.0, 1.0))


# --- reading the segments --------------------------------------------------------------------


def _vector(value: object, key: str, shape: tuple[int, ...], form: str) -> np.ndarray:
    """``value`` as a finite float array of ``shape``, or an InvalidScenario on ``key``."""
    array = real_array(value)
    if array is None:
        raise InvalidScenario(key, "expected numbers", f"give {form}")
    if array.shape != shape and not (shape[0] == -1 and array.shape[1:] == shape[1:]):
        raise InvalidScenario(key, f"expected {form}, got shape {array.shape}", f"give {form}")
    if not np.all(np.isfinite(array)):
        raise InvalidScenario(key, "not finite (NaN or infinity)", f"give {form}, finite")
    return array


def _rotation_matrix(value: object, key: str) -> np.ndarray:
    rotation = _vector(value, key, (3, 3), "a 3 × 3 rotation matrix")
    if np.max(np.abs(rotation.T @ rotation - np.eye(3))) > 1e-9 or np.linalg.det(rotation) < 0:
        raise InvalidScenario(key, "not a rotation", "give a unit quaternion [x, y, z, w]")
    return rotation


def _quaternions(value: object, key: str, count: int) -> list[np.ndarray]:
    quaternions = _vector(value, key, (-1, 4), "quaternions [[x, y, z, w], ...]")
    if quaternions.shape[0] != count:
        raise InvalidScenario(
            key,
            f"{quaternions.shape[0]} orientations for {count} points",
            "give one orientation per point, or none",
        )
    matrices = []
    for j, quaternion in enumerate(quaternions):
        problem = unit_norm_problem(quaternion)
        if problem:
            raise InvalidScenario(f"{key}[{j}]", problem, "give a unit quaternion [x, y, z, w]")
        matrices.append(Rotation.from_quat(quaternion).as_matrix())
    return matrices


def _segment(
    segment: object, key: str, point: np.ndarray, rotation: np.ndarray, first: bool
) -> tuple[_Piece, float | None]:
    """The exact piece of one segment from ``point`` at ``rotation``, and its blend [m]."""
    if not isinstance(segment, dict):
        raise InvalidScenario(key, "expected a table", 'give kind = "line", "arc" or "spline"')
    kind = segment.get("kind")
    if kind not in _FIELDS:
        what = "no kind" if kind is None else f"unknown kind {kind!r}"
        raise InvalidScenario(f"{key}.kind", what, 'use "line", "arc" or "spline"')
    for name in segment:
        if name not in _FIELDS[kind]:
            raise InvalidScenario(
                f"{key}.{name}",
                f"unknown key in a{'n' if kind == 'arc' else ''} {kind} segment",
                f"use only {', '.join(_FIELDS[kind])}",
            )
    for name in _REQUIRED[kind]:
        if name not in segment:
            raise InvalidScenario(f"{key}.{name}", f"missing in a {kind} segment", "give it")
    blend = _blend_length(segment, key, first)
    if kind == "line":
        return _line(segment, key, point, rotation), blend
    if kind == "arc":
        return _arc(segment, key, point, rotation), blend
    return _spline(segment, key, point, rotation), blend


def _blend_length(segment: dict[str, Any], key: str, first: bool) -> float | None:
    if "blend" not in segment:
        return None
    value = segment["blend"]
    if first:
        raise InvalidScenario(f"{key}.blend", "the first segment has no join to blend", "remove it")
    if not is_number(value) or not math.isfinite(value) or value <= 0.0:
        raise InvalidScenario(
            f"{key}.blend", f"expected a positive length, got {value!r}", "give [m]"
        )
    return float(value)


def _line(segment: dict[str, Any], key: str, point: np.ndarray, rotation: np.ndarray) -> _Piece:
    to = _vector(segment["to"], f"{key}.to", (3,), "[x, y, z] in m")
    if np.linalg.norm(to - point) < _GEOMETRY_TOLERANCE:
        raise InvalidScenario(
            f"{key}.to",
            "the line has zero length: it ends where the path already is",
            "give another point, or remove the segment",
        )
    return _LinePiece(point, to, rotation, key)


def _arc(segment: dict[str, Any], key: str, point: np.ndarray, rotation: np.ndarray) -> _Piece:
    center = _vector(segment["center"], f"{key}.center", (3,), "[x, y, z] in m")
    axis = _vector(segment["axis"], f"{key}.axis", (3,), "a unit vector [x, y, z]")
    norm = float(np.linalg.norm(axis))
    if abs(norm - 1.0) > _AXIS_TOLERANCE:
        raise InvalidScenario(
            f"{key}.axis",
            f"the axis has length {norm:.12g}, not 1 (within {_AXIS_TOLERANCE:g})",
            "give a unit vector",
        )
    angle = segment["angle"]
    if not is_number(angle) or not math.isfinite(angle):
        raise InvalidScenario(f"{key}.angle", f"expected a number, got {angle!r}", "give [rad]")
    if angle == 0.0:
        raise InvalidScenario(f"{key}.angle", "the arc has zero angle", "give a nonzero angle")
    piece = _ArcPiece(point, rotation, center, axis / norm, float(angle), key)
    if piece.radius < _GEOMETRY_TOLERANCE:
        raise InvalidScenario(
            f"{key}.center",
            "the arc starts on its axis (zero radius)",
            "move the center or tilt the axis so that the path's current point is off the axis",
        )
    return piece


def _spline(segment: dict[str, Any], key: str, point: np.ndarray, rotation: np.ndarray) -> _Piece:
    points = _vector(segment["points"], f"{key}.points", (-1, 3), "points [[x, y, z], ...] in m")
    if points.shape[0] < 2:
        raise InvalidScenario(
            f"{key}.points",
            f"{points.shape[0]} point(s): a spline needs 2 or more",
            'give more points, or use kind = "line"',
        )
    nodes = np.vstack([point, points])
    orientations = [rotation]
    if "orientations" in segment:
        orientations += _quaternions(segment["orientations"], f"{key}.orientations", len(points))
    else:
        orientations *= nodes.shape[0]
    steps = [np.linalg.norm(_log(a.T @ b)) for a, b in itertools.pairwise(orientations)]
    for j, step in enumerate(steps):
        if step >= math.pi * (1.0 - 1e-9):
            raise InvalidScenario(
                f"{key}.orientations[{j}]",
                f"the orientation turns by {math.degrees(step):.6g}° from the one before",
                "turn by less than 180° between consecutive points: add points between",
            )
    chords = np.hypot(
        np.linalg.norm(np.diff(nodes, axis=0), axis=1), ROTATION_SCALE * np.array(steps)
    )
    for j, chord in enumerate(chords):
        if chord < _GEOMETRY_TOLERANCE:
            raise InvalidScenario(
                f"{key}.points[{j}]",
                "the point (and its orientation) repeats the one before it",
                "remove it, or move or turn it",
            )
    t = np.concatenate([[0.0], np.cumsum(chords)])
    position = CubicSpline(t, nodes, bc_type="natural")
    phi = _unwrapped([rotation.T @ r for r in orientations])
    turning = CubicSpline(t, phi, bc_type="natural") if np.any(phi) else None
    curve = _Curve(position, turning, rotation, t, key)
    if curve.slow:
        raise InvalidScenario(
            f"{key}.points",
            "the spline nearly stops between its points (a cusp)",
            "space the points more evenly",
        )
    return curve


def _unwrapped(relative: list[np.ndarray]) -> np.ndarray:
    """Rotation vectors of the relative rotations, each the nearest of its kind to the last."""
    vectors = [np.zeros(3)]
    for matrix in relative[1:]:
        vector = _log(matrix)
        angle = float(np.linalg.norm(vector))
        if angle > 0.0:
            turns = np.arange(-3, 4)[:, None] * (2.0 * math.pi) * (vector / angle)
            options = vector + turns
            vector = options[np.argmin(np.linalg.norm(options - vectors[-1], axis=1))]
        vectors.append(vector)
    return np.array(vectors)


# --- joins -----------------------------------------------------------------------------------


def _join_problem(before: _Jet, after: _Jet) -> str | None:
    """What makes a join not C² (a corner, a curvature jump, ...), or None for a C² join."""
    ta, tb = before.tangent[0], after.tangent[0]
    wa = ROTATION_SCALE * before.rotation[0] @ before.angular[0]
    wb = ROTATION_SCALE * after.rotation[0] @ after.angular[0]
    if np.linalg.norm(ta - tb) > _JOIN_TOLERANCE:
        na, nb = np.linalg.norm(ta), np.linalg.norm(tb)
        if min(na, nb) > _JOIN_TOLERANCE:
            angle = math.degrees(math.acos(float(np.clip(ta @ tb / (na * nb), -1.0, 1.0))))
            if angle > 1e-6:
                return f"a corner of {angle:.4g}°"
        return "a kink between moving and turning (the tangent's split changes)"
    if np.linalg.norm(wa - wb) > _JOIN_TOLERANCE:
        jump = np.linalg.norm(wa - wb) / ROTATION_SCALE
        return f"a jump of the turning rate by {jump:.4g} rad/m"
    jump = float(np.linalg.norm(before.curvature[0] - after.curvature[0]))
    if jump > _JOIN_TOLERANCE:
        return f"a curvature jump of {jump:.4g} 1/m"
    ra = before.rotation[0] @ before.angular_rate[0]
    rb = after.rotation[0] @ after.angular_rate[0]
    if ROTATION_SCALE * np.linalg.norm(ra - rb) > _JOIN_TOLERANCE:
        return f"a jump of the turning rate's derivative by {np.linalg.norm(ra - rb):.4g} rad/m²"
    return None


def _transition(before: _Piece, after: _Piece, blend: float, key: str) -> _Piece:
    """The C² transition replacing blend/2 of path on each side of a join.

    A quintic in τ ∈ [0, 1] from the point A blend/2 before the join to the point B blend/2
    after it, with the derivatives in τ those in s times λ (and λ²), λ the weighted chord
    from A to B: at both ends ds/dτ = λ and d²s/dτ² = 0, so that after reparametrising by
    arc length its tangent and curvature are those of the segments. Likewise the rotation,
    a quintic rotation vector relative to A's orientation.
    """
    a = before.jet(np.array([before.length - 0.5 * blend]))
    b = after.jet(np.array([0.5 * blend]))
    base = a.rotation[0]
    turns = before.turns or after.turns
    psi = _log(base.T @ b.rotation[0])[None] if turns else np.zeros((1, 3))
    chord = float(np.linalg.norm(b.position - a.position))
    scale = math.hypot(chord, ROTATION_SCALE * float(np.linalg.norm(psi)))
    if scale < _SLOWEST * blend:
        raise InvalidScenario(
            key,
            "the blend doubles back on itself (a corner of 180°)",
            "turn the path less sharply at this join, or add a segment between",
        )
    one = np.ones(1)
    position = _quintic(
        one,
        a.position,
        scale * a.tangent,
        scale**2 * a.curvature,
        b.position,
        scale * b.tangent,
        scale**2 * b.curvature,
    )[0]
    position_poly = PPoly(position[::-1, None, :], np.array([0.0, 1.0]))
    phi_poly = None
    if turns:
        first, second = _rotation_ends(psi, scale * b.angular, scale**2 * b.angular_rate)
        rotation = _quintic(
            one,
            np.zeros((1, 3)),
            scale * a.angular,
            scale**2 * a.angular_rate,
            psi,
            first,
            second,
        )[0]
        phi_poly = PPoly(rotation[::-1, None, :], np.array([0.0, 1.0]))
    curve = _Curve(position_poly, phi_poly, base, [0.0, 1.0], key)
    if curve.slow:
        raise InvalidScenario(
            key,
            "the blend doubles back on itself (a corner of nearly 180°)",
            "turn the path less sharply at this join, or add a segment between",
        )
    return curve


def _chain(segments: list[_Piece], blends: list[float | None], key: str) -> list[_Piece]:
    """The segments, trimmed, with a transition at every blended join; unblended joins C²."""
    heads = [0.5 * (blend or 0.0) for blend in blends]
    tails = [*heads[1:], 0.0]
    chain: list[_Piece] = []
    for i, piece in enumerate(segments):
        if i > 0:
            blend, blend_key = blends[i], f"{key}[{i}].blend"
            if blend is None:
                end = segments[i - 1].jet(np.array([segments[i - 1].length]))
                problem = _join_problem(end, piece.jet(np.zeros(1)))
                if problem:
                    raise InvalidScenario(
                        blend_key,
                        f"the join with segment {i - 1} is not C²: {problem}",
                        "give a blend length [m] on this segment",
                    )
            else:
                shortest = min(segments[i - 1].length, piece.length)
                if blend > 0.5 * shortest:
                    raise InvalidScenario(
                        blend_key,
                        f"the blend of {blend:.6g} m is longer than half a neighbouring "
                        f"segment ({0.5 * shortest:.6g} m)",
                        "give a shorter blend",
                    )
                chain.append(_transition(segments[i - 1], piece, blend, blend_key))
        chain.append(_Trimmed(piece, heads[i], tails[i]) if heads[i] or tails[i] else piece)
    return chain
