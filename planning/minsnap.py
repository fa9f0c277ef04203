"""Single-segment minimum-snap planning from a full start state to a waypoint.

Flat outputs x, y, z (m) are degree-7 polynomials minimising the integral of snap
squared; yaw (rad) is a cubic minimising the integral of angular acceleration squared,
padded with zeros to the firmware's eight coefficients. The start fixes position,
velocity, acceleration and jerk (yaw and yaw rate); the end fixes position (yaw) and
either leaves the rest free (:attr:`EndCondition.FREE`, natural conditions) or brings the
vehicle to rest (:attr:`EndCondition.REST`).

With ``D = x0 - xf`` and ``s = [D, T v0, T^2 a0, T^3 j0]`` every closed form of
REFERENCE section 7 is ``c_k = (M s)_k / T^k`` for k = 4..7, with a constant 4x4 matrix
``M`` per end condition (and likewise for yaw with ``s = [D, T r0]``, k = 2..3).
:func:`plan_segments` evaluates that for a whole batch at once;
:func:`solve_segments_linear` is the independent reference that solves the 8x8
constraint systems.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from flight.frames import wrap_angle
from flight.types import FlatState
from planning.polynomial import N_AXES, N_COEFFS, Piece, PiecewisePolynomial, derivative_basis


class EndCondition(Enum):
    """What a segment leaves free at its end time T."""

    FREE = "free"
    """Natural end: snap = crackle = pop = 0 (xyz), yaw acceleration = 0 (receding horizon)."""
    REST = "rest"
    """At rest: v = a = j = 0 (xyz), yaw rate = 0 (the firmware's go_to when j0 = 0)."""


@dataclass(frozen=True)
class MotionLimits:
    """Limits a planned segment must respect.

    Attributes:
        max_speed_mps: largest 3D speed.
        max_accel_mps2: largest 3D acceleration (gravity excluded).
        max_yaw_rate_radps: largest absolute yaw rate.
        min_duration_s: shortest segment duration.
    """

    max_speed_mps: float
    max_accel_mps2: float
    max_yaw_rate_radps: float
    min_duration_s: float

    def __post_init__(self) -> None:
        for name in ("max_speed_mps", "max_accel_mps2", "max_yaw_rate_radps", "min_duration_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"MotionLimits.{name} must be finite and positive, got {value}")


@dataclass(frozen=True)
class StartStates:
    """Per-segment start states of a batch (each array's leading axis is the batch).

    Attributes:
        position_m: shape (N, 3), world frame.
        velocity_mps: shape (N, 3).
        acceleration_mps2: shape (N, 3).
        jerk_mps3: shape (N, 3).
        yaw_rad: shape (N,).
        yaw_rate_radps: shape (N,).
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray
    jerk_mps3: np.ndarray
    yaw_rad: np.ndarray
    yaw_rate_radps: np.ndarray

    def __post_init__(self) -> None:
        for name in ("position_m", "velocity_mps", "acceleration_mps2", "jerk_mps3"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim < 1 or value.shape[-1] != 3:
                raise ValueError(f"StartStates.{name} must have shape (N, 3), got {value.shape}")
            object.__setattr__(self, name, value)
        for name in ("yaw_rad", "yaw_rate_radps"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The broadcast batch shape of all fields."""
        return np.broadcast_shapes(
            self.position_m.shape[:-1],
            self.velocity_mps.shape[:-1],
            self.acceleration_mps2.shape[:-1],
            self.jerk_mps3.shape[:-1],
            self.yaw_rad.shape,
            self.yaw_rate_radps.shape,
        )


Start = FlatState | StartStates
"""A shared start state for every segment of a batch, or one start state per segment."""

# Every closed form is linear in u = [x0, T v0, T^2 a0, T^3 j0, xf] per axis:
# c_k T^k = (u @ map)_k, k = 0..7. Rows 4..7 of REFERENCE section 7 read, with
# s = [x0 - xf, T v0, T^2 a0, T^3 j0], c_k T^k = (M s)_k.
_FREE_XYZ = -np.outer([7 / 4, -21 / 20, 7 / 20, -1 / 20], [1.0, 1.0, 1 / 2, 1 / 6])
_REST_XYZ = np.array(
    [
        [-35.0, -20.0, -5.0, -2 / 3],
        [84.0, 45.0, 10.0, 1.0],
        [-70.0, -36.0, -7.5, -2 / 3],
        [20.0, 10.0, 2.0, 1 / 6],
    ]
)
# The yaw cubic, u = [yaw0, T r0, -, -, yawf], s = [yaw0 - yawf, T r0], k = 2..3.
_FREE_YAW = np.array([[-1.5, -1.5], [0.5, 0.5]])
_REST_YAW = np.array([[-3.0, -2.0], [2.0, 1.0]])


def _xyz_map(high: np.ndarray) -> np.ndarray:
    """The (5, 8) map of the xyz axes from the 4x4 matrix of their rows 4..7."""
    matrix = np.zeros((5, N_COEFFS))
    matrix[:4, :4] = np.diag([1.0, 1.0, 1 / 2, 1 / 6])
    matrix[:4, 4:] = high.T
    matrix[4, 4:] = -high[:, 0]
    return matrix


def _yaw_map(high: np.ndarray) -> np.ndarray:
    """The (5, 8) map of yaw from the 2x2 matrix of its rows 2..3."""
    matrix = np.zeros((5, N_COEFFS))
    matrix[0, 0] = matrix[1, 1] = 1.0
    matrix[:2, 2:4] = high.T
    matrix[4, 2:4] = -high[:, 0]
    return matrix


_MAPS = {
    EndCondition.FREE: (_xyz_map(_FREE_XYZ), _yaw_map(_FREE_YAW)),
    EndCondition.REST: (_xyz_map(_REST_XYZ), _yaw_map(_REST_YAW)),
}


def _start_matrix(start: Start) -> np.ndarray:
    """Start derivatives (..., 4, 4): rows x, y, z, yaw; columns p, v, a, j.

    Yaw's acceleration and jerk columns stay zero (the yaw cubic does not use them).
    """
    batch = start.batch_shape if isinstance(start, StartStates) else ()
    matrix = np.zeros((*batch, 4, 4))
    matrix[..., :3, 0] = start.position_m
    matrix[..., :3, 1] = start.velocity_mps
    matrix[..., :3, 2] = start.acceleration_mps2
    matrix[..., :3, 3] = start.jerk_mps3
    matrix[..., 3, 0] = start.yaw_rad
    matrix[..., 3, 1] = start.yaw_rate_radps
    return matrix


def _unwrapped_yaw(start_yaw_rad: np.ndarray, target_yaw_rad: np.ndarray) -> np.ndarray:
    """The angle equivalent to the target that is nearest to the start yaw (rad)."""
    return start_yaw_rad + wrap_angle(target_yaw_rad - start_yaw_rad)


def _powers(base: np.ndarray, count: int) -> np.ndarray:
    """``base**0 .. base**(count - 1)`` along a new last axis, by repeated multiplication."""
    powers = np.empty((*base.shape, count))
    powers[..., 0] = 1.0
    powers[..., 1] = base
    for k in range(2, count):
        np.multiply(powers[..., k - 1], base, out=powers[..., k])
    return powers


def _normalised_form(
    start: np.ndarray, waypoints: np.ndarray, duration_s: np.ndarray, end: EndCondition
) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form coefficients in normalised time s = t/T, and the powers T^-k.

    Args:
        start: (..., 4, 4) start matrices (see :func:`_start_matrix`).
        waypoints: (..., 4) targets.
        duration_s: (...) durations T.
        end: end condition.

    Returns:
        ``c_k T^k`` of shape (..., 4, 8), and ``T^-k`` of shape (..., 1, 8). Written with
        ``out=`` arguments and no float powers: at a batch of thousands the temporaries,
        not the arithmetic, dominate the time.
    """
    xyz_map, yaw_map = _MAPS[end]
    inverse_powers = _powers(1.0 / duration_s, N_COEFFS)[..., None, :]
    u = np.empty((*start.shape[:-1], 5))
    np.divide(start, inverse_powers[..., :4], out=u[..., :4])
    u[..., :3, 4] = waypoints[..., :3]
    u[..., 3, 4] = _unwrapped_yaw(start[..., 3, 0], waypoints[..., 3])
    normalised = np.empty((*start.shape[:-1], N_COEFFS))
    np.matmul(u.reshape(-1, 5), xyz_map, out=normalised.reshape(-1, N_COEFFS))
    np.matmul(u[..., 3, :], yaw_map, out=normalised[..., 3, :])
    return normalised, inverse_powers


def _closed_form(
    start: np.ndarray, waypoints: np.ndarray, duration_s: np.ndarray, end: EndCondition
) -> np.ndarray:
    """Closed-form coefficients (..., 4, 8); arguments as :func:`_normalised_form`."""
    coeffs, inverse_powers = _normalised_form(start, waypoints, duration_s, end)
    coeffs *= inverse_powers
    return coeffs


def plan_segment(
    start: FlatState, waypoint: np.ndarray, duration_s: float, end: EndCondition
) -> PiecewisePolynomial:
    """Plan one min-snap segment with the closed forms.

    Args:
        start: start state (position, velocity, acceleration, jerk, yaw, yaw rate), world frame.
        waypoint: target ``[x, y, z, yaw]`` (m, rad), world frame; yaw is unwrapped to the
            equivalent angle nearest to the start yaw.
        duration_s: segment duration in s (positive).
        end: end condition.

    Returns:
        A one-piece trajectory.
    """
    coeffs = _closed_form(
        _start_matrix(start), np.asarray(waypoint, float), np.asarray(duration_s, float), end
    )
    return PiecewisePolynomial((Piece(duration_s, coeffs),))


def _batch_inputs(
    start: Start, waypoints: np.ndarray, durations_s: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start matrices (N, 4, 4), waypoints (N, 4) and durations (N,) of a batch of N."""
    points = np.asarray(waypoints, dtype=float)
    if points.ndim != 2 or points.shape[1] != N_AXES:
        raise ValueError(f"waypoints must have shape (N, 4), got {points.shape}")
    n = points.shape[0]
    durations = np.broadcast_to(np.asarray(durations_s, dtype=float), (n,))
    if not (durations > 0.0).all():
        raise ValueError("durations_s must be positive")
    return np.broadcast_to(_start_matrix(start), (n, 4, 4)), points, durations


def plan_segments(
    start: Start,
    waypoints: np.ndarray,
    durations_s: np.ndarray | float,
    end: EndCondition,
) -> np.ndarray:
    """Plan a batch of min-snap segments with the vectorised closed forms.

    Args:
        start: one start state shared by all segments, or :class:`StartStates`.
        waypoints: shape (N, 4), targets ``[x, y, z, yaw]`` (m, rad), world frame; yaw is
            unwrapped to the equivalent angle nearest to the start yaw.
        durations_s: shape (N,) or a scalar, durations in s.
        end: end condition.

    Returns:
        Coefficients of shape (N, 4, 8) in the firmware layout of :class:`Piece`.
    """
    return _closed_form(*_batch_inputs(start, waypoints, durations_s), end)


def solve_segments_linear(
    start: Start,
    waypoints: np.ndarray,
    durations_s: np.ndarray | float,
    end: EndCondition,
) -> np.ndarray:
    """Reference solution of :func:`plan_segments` by stacked 8x8 linear solves.

    Each xyz axis has rows for p, v, a, j at 0, p at T and the three end conditions at T,
    all built from the polynomial derivative basis. Yaw has rows for yaw and yaw rate at
    0, yaw at T, its end condition at T and ``c4 = .. = c7 = 0``.

    Args:
        start: as :func:`plan_segments`.
        waypoints: as :func:`plan_segments`.
        durations_s: as :func:`plan_segments`.
        end: as :func:`plan_segments`.

    Returns:
        Coefficients of shape (N, 4, 8).
    """
    starts, points, durations = _batch_inputs(start, waypoints, durations_s)
    n = points.shape[0]
    end_orders = (4, 5, 6) if end is EndCondition.FREE else (1, 2, 3)
    yaw_end_order = 2 if end is EndCondition.FREE else 1
    start_rows = np.stack([derivative_basis(0.0, k) for k in range(4)])
    end_rows = np.stack([derivative_basis(durations, k) for k in (0, *end_orders)], axis=1)
    xyz_matrix = np.concatenate([np.broadcast_to(start_rows, (n, 4, N_COEFFS)), end_rows], axis=1)
    yaw_matrix = np.concatenate(
        [
            np.broadcast_to(start_rows[:2], (n, 2, N_COEFFS)),
            derivative_basis(durations, 0)[:, None],
            derivative_basis(durations, yaw_end_order)[:, None],
            np.broadcast_to(np.eye(N_COEFFS)[4:], (n, 4, N_COEFFS)),
        ],
        axis=1,
    )
    matrix = np.concatenate(
        [np.broadcast_to(xyz_matrix[:, None], (n, 3, N_COEFFS, N_COEFFS)), yaw_matrix[:, None]],
        axis=1,
    )
    rhs = np.zeros((n, N_AXES, N_COEFFS))
    rhs[:, :3, :4] = starts[:, :3]
    rhs[:, :3, 4] = points[:, :3]
    rhs[:, 3, :2] = starts[:, 3, :2]
    rhs[:, 3, 2] = _unwrapped_yaw(starts[:, 3, 0], points[:, 3])
    return np.linalg.solve(matrix, rhs[..., None])[..., 0]


# Peaks of the rest-to-rest polynomial 35s^4 - 84s^5 + 70s^6 - 20s^7 (s = t/T, distance 1):
# speed 35/16 at s = 1/2, acceleration at s = (5 - sqrt 5)/10; the yaw cubics peak at 3/2.
_PEAK_SPEED = 35.0 / 16.0
_PEAK_ACCEL = float(np.polyval([-840.0, 2100.0, -1680.0, 420.0, 0.0, 0.0], (5 - math.sqrt(5)) / 10))
_PEAK_YAW_RATE = 1.5
# Derivatives in normalised time s = t/T at the 32 check points: these (8, 32) maps take
# coefficients in s (c_i T^i) to T d/dt (velocity) and T^2 d^2/dt^2 (acceleration).
_CHECK_FRACTIONS = np.linspace(0.0, 1.0, 32)
_CHECK_VELOCITY = derivative_basis(_CHECK_FRACTIONS, 1).T.copy()
_CHECK_ACCEL = derivative_basis(_CHECK_FRACTIONS, 2).T.copy()
_BRACKET_STEPS = 12
_BISECTIONS = 4


def _limit_ratio(
    starts: np.ndarray,
    points: np.ndarray,
    durations: np.ndarray,
    limits: MotionLimits,
    end: EndCondition,
) -> np.ndarray:
    """Largest sampled speed, acceleration and yaw rate over their limits, per segment.

    A start value above its limit raises that limit to the start value: no duration can
    do better than the state the segment starts from.
    """
    normalised, _ = _normalised_form(starts, points, durations, end)
    velocity = (normalised.reshape(-1, N_COEFFS) @ _CHECK_VELOCITY).reshape(-1, N_AXES, 32)
    accel = (normalised[:, :3].reshape(-1, N_COEFFS) @ _CHECK_ACCEL).reshape(-1, 3, 32)
    speed_sq = np.einsum("nas,nas->ns", velocity[:, :3], velocity[:, :3]).max(axis=-1)
    accel_sq = np.einsum("nas,nas->ns", accel, accel).max(axis=-1)
    yaw_rate = np.abs(velocity[:, 3]).max(axis=-1)
    speed_limit = np.maximum(limits.max_speed_mps, np.linalg.norm(starts[:, :3, 1], axis=-1))
    accel_limit = np.maximum(limits.max_accel_mps2, np.linalg.norm(starts[:, :3, 2], axis=-1))
    yaw_rate_limit = np.maximum(limits.max_yaw_rate_radps, np.abs(starts[:, 3, 1]))
    return np.maximum.reduce(
        [
            np.sqrt(speed_sq) / (speed_limit * durations),
            np.sqrt(accel_sq) / (accel_limit * durations**2),
            yaw_rate / (yaw_rate_limit * durations),
        ]
    )


def segment_durations_s(
    start: Start, waypoints: np.ndarray, limits: MotionLimits, end: EndCondition
) -> np.ndarray:
    """Shortest durations (s) whose planned segments stay within ``limits``, batched
    (see :func:`_durations_within`)."""
    return _durations_within(start, waypoints, limits, end)[0]


def plan_within_limits(
    start: Start, waypoints: np.ndarray, limits: MotionLimits, end: EndCondition
) -> tuple[np.ndarray, np.ndarray]:
    """Durations (N,) and coefficients (N, 4, 8) of segments that keep to ``limits``.

    With a free end, a segment that no duration keeps within the limits (its natural end
    velocity grows with the start's speed, so from one replanned segment to the next it
    can run away) comes to rest at its waypoint instead.
    """
    durations, within = _durations_within(start, waypoints, limits, end)
    coeffs = plan_segments(start, waypoints, durations, end)
    if end is EndCondition.FREE and not within.all():
        rest_durations, _ = _durations_within(start, waypoints, limits, EndCondition.REST)
        rest = plan_segments(start, waypoints, rest_durations, EndCondition.REST)
        durations = np.where(within, durations, rest_durations)
        coeffs = np.where(within[:, None, None], coeffs, rest)
    return durations, coeffs


def _durations_within(
    start: Start, waypoints: np.ndarray, limits: MotionLimits, end: EndCondition
) -> tuple[np.ndarray, np.ndarray]:
    """Shortest durations (s) whose planned segments stay within ``limits``, batched, and
    whether each does.

    Approach, vectorised over the batch: an analytic first guess from the rest-to-rest
    peaks (speed 35/16 d/T, acceleration 7.51 d/T^2, yaw rate 1.5 |dyaw|/T), at least
    ``min_duration_s``. A guess is checked by planning the segment and sampling it at 32
    evenly spaced times. Feasible guesses halve and infeasible ones double until the
    check flips (or ``min_duration_s`` is reached), which brackets the boundary within a
    factor 2; four geometric bisections narrow it to a factor 2^(1/16) ~ 1.044, and the
    feasible end of the bracket is returned. A segment still infeasible after 12
    doublings (4096x) gets the least-violating duration tried. Peaks between the 32
    samples may exceed a limit by a fraction of a percent.

    Args:
        start: a shared start state or :class:`StartStates`.
        waypoints: shape (N, 4), targets ``[x, y, z, yaw]`` (m, rad), world frame.
        limits: motion limits.
        end: end condition.

    Returns:
        Durations, shape (N,), and whether each keeps to the limits.
    """
    starts, points, _ = _batch_inputs(start, waypoints, 1.0)
    distance_m = np.linalg.norm(points[:, :3] - starts[:, :3, 0], axis=-1)
    yaw_change_rad = np.abs(wrap_angle(points[:, 3] - starts[:, 3, 0]))
    guess = np.maximum.reduce(
        [
            np.full(points.shape[0], limits.min_duration_s),
            _PEAK_SPEED * distance_m / limits.max_speed_mps,
            np.sqrt(_PEAK_ACCEL * distance_m / limits.max_accel_mps2),
            _PEAK_YAW_RATE * yaw_change_rad / limits.max_yaw_rate_radps,
        ]
    )

    def feasible(index: np.ndarray, durations: np.ndarray) -> np.ndarray:
        ratio = _limit_ratio(starts[index], points[index], durations, limits, end)
        improved = ratio < best_ratio[index]
        best_ratio[index[improved]] = ratio[improved]
        best[index[improved]] = durations[improved]
        return ratio <= 1.0

    best_ratio = np.full(guess.shape, np.inf)
    best = guess.copy()
    at_guess = feasible(np.arange(guess.size), guess)
    high = np.where(at_guess, guess, np.nan)  # feasible end of the bracket (nan: none yet)
    low = np.where(at_guess, np.nan, guess)  # infeasible end (nan: none yet)
    active = np.flatnonzero(~at_guess | (guess > limits.min_duration_s))
    for _ in range(_BRACKET_STEPS):
        if active.size == 0:
            break
        # Feasible guesses halve until infeasible or at the minimum, others double.
        shrinking = at_guess[active]
        candidate = np.where(shrinking, high[active] / 2.0, low[active] * 2.0)
        candidate = np.maximum(candidate, limits.min_duration_s)
        ok = feasible(active, candidate)
        high[active[ok]] = candidate[ok]
        low[active[~ok]] = candidate[~ok]
        active = active[np.where(shrinking, ok & (candidate > limits.min_duration_s), ~ok)]
    bracketed = np.flatnonzero(np.isfinite(low) & np.isfinite(high))
    for _ in range(_BISECTIONS):
        candidate = np.sqrt(low[bracketed] * high[bracketed])
        ok = feasible(bracketed, candidate)
        high[bracketed[ok]] = candidate[ok]
        low[bracketed[~ok]] = candidate[~ok]
    within = np.isfinite(high)
    return np.where(within, high, best), within


def segment_duration_s(
    start: FlatState, waypoint: np.ndarray, limits: MotionLimits, end: EndCondition
) -> float:
    """Shortest duration (s) of one segment within ``limits``; see :func:`segment_durations_s`."""
    return float(segment_durations_s(start, np.asarray(waypoint, float)[None], limits, end)[0])
