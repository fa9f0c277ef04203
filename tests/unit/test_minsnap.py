"""Tests of planning.minsnap: closed forms against the linear solve, boundary conditions,
yaw unwrapping and duration selection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight.types import FlatState
from planning.minsnap import (
    EndCondition,
    MotionLimits,
    StartStates,
    plan_segment,
    plan_segments,
    plan_within_limits,
    segment_duration_s,
    segment_durations_s,
    solve_segments_linear,
)
from planning.polynomial import Piece, PiecewisePolynomial, derivative_basis


def snap_cost(coeffs: np.ndarray, durations_s: np.ndarray | float) -> np.ndarray:
    """Integral over [0, T] of the squared snap, summed over x, y, z (m^2/s^7).

    Args:
        coeffs: shape (..., 4, 8), firmware layout.
        durations_s: durations T in s, broadcasting against ``coeffs.shape[:-2]``.

    Returns:
        The costs, shape ``coeffs.shape[:-2]``.
    """
    snap = np.asarray(coeffs, float)[..., :3, 4:] * np.array([24.0, 120.0, 360.0, 840.0])
    powers = np.arange(4)[:, None] + np.arange(4)[None, :] + 1
    gram = np.asarray(durations_s, float)[..., None, None] ** powers / powers
    return np.einsum("...am,...mn,...an->...", snap, gram, snap)


def _random_starts(rng: np.random.Generator, n: int) -> StartStates:
    return StartStates(
        position_m=rng.uniform(-2.0, 2.0, (n, 3)),
        velocity_mps=rng.normal(0.0, 1.0, (n, 3)),
        acceleration_mps2=rng.normal(0.0, 2.0, (n, 3)),
        jerk_mps3=rng.normal(0.0, 5.0, (n, 3)),
        yaw_rad=rng.uniform(-math.pi, math.pi, n),
        yaw_rate_radps=rng.normal(0.0, 1.0, n),
    )


def _random_state(rng: np.random.Generator) -> FlatState:
    return FlatState(
        rng.uniform(-2.0, 2.0, 3),
        rng.normal(0.0, 1.0, 3),
        rng.normal(0.0, 2.0, 3),
        rng.normal(0.0, 5.0, 3),
        float(rng.uniform(-math.pi, math.pi)),
        float(rng.normal()),
    )


@pytest.mark.parametrize("end", list(EndCondition))
def test_closed_form_matches_linear_solve(end: EndCondition) -> None:
    rng = np.random.default_rng(10)
    n = 500
    starts = _random_starts(rng, n)
    waypoints = np.column_stack([rng.uniform(-3.0, 3.0, (n, 3)), rng.uniform(-4.0, 4.0, n)])
    durations = rng.uniform(0.5, 3.0, n)
    closed = plan_segments(starts, waypoints, durations, end)
    linear = solve_segments_linear(starts, waypoints, durations, end)
    assert closed.shape == (n, 4, 8)
    scale = np.abs(linear).max(axis=(1, 2), keepdims=True)
    assert np.abs(closed - linear).max() / 1.0 <= 1e-8 * max(1.0, float(scale.max()))
    assert (np.abs(closed - linear) <= 1e-8 * np.maximum(scale, 1.0)).all()


@pytest.mark.parametrize("end", list(EndCondition))
def test_shared_start_batch_matches_single_segments(end: EndCondition) -> None:
    rng = np.random.default_rng(11)
    start = _random_state(rng)
    waypoints = rng.uniform(-3.0, 3.0, (20, 4))
    durations = rng.uniform(1.0, 3.0, 20)
    batch = plan_segments(start, waypoints, durations, end)
    for coeffs, waypoint, duration in zip(batch, waypoints, durations, strict=True):
        single = plan_segment(start, waypoint, float(duration), end).pieces[0].coeffs
        np.testing.assert_allclose(coeffs, single, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        solve_segments_linear(start, waypoints, durations, end), batch, rtol=1e-8, atol=1e-8
    )


@pytest.mark.parametrize("end", list(EndCondition))
def test_boundary_conditions_by_evaluation(end: EndCondition) -> None:
    rng = np.random.default_rng(12)
    for _ in range(10):
        start = _random_state(rng)
        waypoint = np.append(rng.uniform(-3.0, 3.0, 3), rng.uniform(-0.5, 0.5) + start.yaw_rad)
        duration_s = float(rng.uniform(0.8, 2.5))
        trajectory = plan_segment(start, waypoint, duration_s, end)
        assert trajectory.duration_s == duration_s
        at_start = trajectory.sample(0.0)
        np.testing.assert_allclose(at_start.position_m, start.position_m, atol=1e-12)
        np.testing.assert_allclose(at_start.velocity_mps, start.velocity_mps, atol=1e-12)
        np.testing.assert_allclose(at_start.acceleration_mps2, start.acceleration_mps2, atol=1e-12)
        np.testing.assert_allclose(at_start.jerk_mps3, start.jerk_mps3, atol=1e-12)
        assert at_start.yaw_rad == pytest.approx(start.yaw_rad)
        assert at_start.yaw_rate_radps == pytest.approx(start.yaw_rate_radps)
        np.testing.assert_allclose(trajectory.evaluate(duration_s), waypoint, atol=1e-9)
        coeffs = trajectory.pieces[0].coeffs
        if end is EndCondition.FREE:
            for order in (4, 5, 6):  # snap, crackle, pop
                np.testing.assert_allclose(
                    coeffs[:3] @ derivative_basis(duration_s, order), 0.0, atol=1e-8
                )
            assert trajectory.evaluate(duration_s, 2)[3] == pytest.approx(0.0, abs=1e-10)
        else:
            for order in (1, 2, 3):
                np.testing.assert_allclose(
                    trajectory.evaluate(duration_s, order)[:3], 0.0, atol=1e-8
                )
            assert trajectory.evaluate(duration_s, 1)[3] == pytest.approx(0.0, abs=1e-10)
        np.testing.assert_array_equal(coeffs[3, 4:], 0.0)  # yaw is a cubic


def test_rest_from_rest_is_the_go_to_polynomial() -> None:
    start = FlatState.at_rest([0.5, -1.0, 1.0], yaw_rad=0.2)
    waypoint = np.array([2.0, 1.0, 1.5, 1.0])
    duration_s = 2.0
    trajectory = plan_segment(start, waypoint, duration_s, EndCondition.REST)
    delta = waypoint - np.array([0.5, -1.0, 1.0, 0.2])
    for t_s in np.linspace(0.0, duration_s, 9):
        s = t_s / duration_s
        xyz = start.position_m + delta[:3] * (35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7)
        yaw = 0.2 + delta[3] * (3 * s**2 - 2 * s**3)
        np.testing.assert_allclose(trajectory.evaluate(float(t_s)), np.append(xyz, yaw), atol=1e-12)


@pytest.mark.parametrize("end", list(EndCondition))
def test_yaw_is_unwrapped_to_the_nearest_angle(end: EndCondition) -> None:
    start = FlatState.at_rest(np.zeros(3), yaw_rad=math.radians(170.0))
    waypoint = np.array([1.0, 0.0, 0.0, math.radians(-170.0)])
    trajectory = plan_segment(start, waypoint, 2.0, end)
    assert trajectory.evaluate(2.0)[3] == pytest.approx(math.radians(190.0))
    yaw_path = trajectory.sample_path(50)[:, 3]
    assert np.ptp(yaw_path) == pytest.approx(math.radians(20.0))
    far = np.array([1.0, 0.0, 0.0, math.radians(170.0) + 4 * math.pi + 0.1])
    batch = plan_segments(start, far[None], 2.0, end)
    assert batch[0, 3] @ derivative_basis(2.0, 0) == pytest.approx(math.radians(170.0) + 0.1)


def test_snap_cost_matches_closed_form_for_free_end() -> None:
    rng = np.random.default_rng(13)
    starts = _random_starts(rng, 30)
    waypoints = rng.uniform(-3.0, 3.0, (30, 4))
    durations = rng.uniform(0.5, 3.0, 30)
    coeffs = plan_segments(starts, waypoints, durations, EndCondition.FREE)
    t = durations[:, None]
    p0, v0, a0, j0 = (
        starts.position_m,
        starts.velocity_mps,
        starts.acceleration_mps2,
        starts.jerk_mps3,
    )
    error = waypoints[:, :3] - (p0 + v0 * t + a0 * t**2 / 2 + j0 * t**3 / 6)
    expected = (252.0 * error**2 / t**7).sum(axis=1)
    np.testing.assert_allclose(snap_cost(coeffs, durations), expected, rtol=1e-9)


def test_batch_input_validation() -> None:
    start = FlatState.at_rest(np.zeros(3))
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        plan_segments(start, np.zeros((5, 3)), 1.0, EndCondition.FREE)
    with pytest.raises(ValueError, match="positive"):
        plan_segments(start, np.zeros((2, 4)), np.array([1.0, 0.0]), EndCondition.FREE)
    with pytest.raises(ValueError, match="max_speed_mps"):
        MotionLimits(0.0, 1.0, 1.0, 0.5)


LIMITS = MotionLimits(
    max_speed_mps=1.0, max_accel_mps2=2.0, max_yaw_rate_radps=1.5, min_duration_s=0.5
)


def _dense_ratio(
    start: FlatState, waypoint: np.ndarray, duration_s: float, end: EndCondition
) -> float:
    """Peak speed, acceleration and yaw rate over the limits, sampled at 2001 times."""
    coeffs = plan_segment(start, waypoint, duration_s, end).pieces[0].coeffs
    times = np.linspace(0.0, duration_s, 2001)
    velocity = derivative_basis(times, 1) @ coeffs.T
    accel = derivative_basis(times, 2) @ coeffs.T
    return max(
        np.linalg.norm(velocity[:, :3], axis=1).max() / LIMITS.max_speed_mps,
        np.linalg.norm(accel[:, :3], axis=1).max() / LIMITS.max_accel_mps2,
        np.abs(velocity[:, 3]).max() / LIMITS.max_yaw_rate_radps,
    )


CASES = [
    (FlatState.at_rest(np.zeros(3)), np.array([3.0, 1.0, 0.5, 0.0]), EndCondition.REST),
    (FlatState.at_rest(np.zeros(3)), np.array([0.2, 0.0, 0.0, 2.5]), EndCondition.REST),
    (FlatState.at_rest(np.zeros(3)), np.array([0.3, 0.1, 0.0, 0.1]), EndCondition.FREE),
    (
        FlatState([0, 0, 1], [0.5, 0.2, 0.0], [0.3, -0.2, 0.1], [0.0, 0.5, 0.0], 0.3, 0.2),
        np.array([2.0, 1.0, 1.2, 0.8]),
        EndCondition.FREE,
    ),
    (
        FlatState([0, 0, 1], [0.6, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.0], 0.0, -0.3),
        np.array([1.5, -1.0, 1.0, -1.0]),
        EndCondition.REST,
    ),
]


@pytest.mark.parametrize(("start", "waypoint", "end"), CASES)
def test_duration_respects_limits_and_is_not_needlessly_long(
    start: FlatState, waypoint: np.ndarray, end: EndCondition
) -> None:
    duration_s = segment_duration_s(start, waypoint, LIMITS, end)
    assert duration_s >= LIMITS.min_duration_s
    assert _dense_ratio(start, waypoint, duration_s, end) <= 1.01  # 32-sample check
    grid = np.arange(LIMITS.min_duration_s, 1.1 * duration_s, 0.005)
    shortest = next(t for t in grid if _dense_ratio(start, waypoint, float(t), end) <= 1.0)
    assert duration_s <= 1.3 * shortest


def test_short_hop_gets_the_minimum_duration() -> None:
    start = FlatState.at_rest(np.zeros(3))
    assert segment_duration_s(
        start, np.array([0.01, 0.0, 0.0, 0.0]), LIMITS, EndCondition.REST
    ) == (LIMITS.min_duration_s)


def test_batched_durations_match_single_and_terminate_when_start_exceeds_limits() -> None:
    rng = np.random.default_rng(14)
    starts = _random_starts(rng, 64)  # many start above the limits
    waypoints = rng.uniform(-3.0, 3.0, (64, 4))
    for end in EndCondition:
        durations = segment_durations_s(starts, waypoints, LIMITS, end)
        assert durations.shape == (64,)
        assert np.isfinite(durations).all() and (durations >= LIMITS.min_duration_s).all()
        for i in range(0, 64, 16):
            single = FlatState(
                starts.position_m[i],
                starts.velocity_mps[i],
                starts.acceleration_mps2[i],
                starts.jerk_mps3[i],
                float(starts.yaw_rad[i]),
                float(starts.yaw_rate_radps[i]),
            )
            assert segment_duration_s(single, waypoints[i], LIMITS, end) == pytest.approx(
                durations[i]
            )


def _ratio_within(start: FlatState, waypoint: np.ndarray, end: EndCondition) -> tuple[float, Piece]:
    durations, coeffs = plan_within_limits(start, waypoint[None], LIMITS, end)
    piece = Piece(float(durations[0]), coeffs[0])
    times = np.linspace(0.0, piece.duration_s, 2001)
    velocity = derivative_basis(times, 1) @ piece.coeffs.T
    accel = derivative_basis(times, 2) @ piece.coeffs.T
    # Against the limits as the planner raises them to the start's own speed and acceleration.
    speed = max(LIMITS.max_speed_mps, float(np.linalg.norm(start.velocity_mps)))
    accel_limit = max(LIMITS.max_accel_mps2, float(np.linalg.norm(start.acceleration_mps2)))
    ratio = max(
        np.linalg.norm(velocity[:, :3], axis=1).max() / speed,
        np.linalg.norm(accel[:, :3], axis=1).max() / accel_limit,
        np.abs(velocity[:, 3]).max() / max(LIMITS.max_yaw_rate_radps, abs(start.yaw_rate_radps)),
    )
    return ratio, piece


def test_replanned_free_ends_keep_to_the_limits_wherever_a_rest_end_could() -> None:
    """Replanning every second from the plan being flown, as the loop does: a free end's
    natural velocity grows with the start's speed, so without a fallback the segments ran
    away (hundreds of times the speed limit within 300 segments)."""
    rng = np.random.default_rng(1)
    start = FlatState.at_rest(np.zeros(3))
    worst = 0.0
    for _ in range(300):
        heading = start.yaw_rad + rng.uniform(-0.8, 0.8)
        reach = rng.uniform(0.3, 1.3)
        offset = [reach * math.cos(heading), reach * math.sin(heading), rng.uniform(-0.2, 0.2)]
        waypoint = np.append(start.position_m + offset, heading)
        ratio, piece = _ratio_within(start, waypoint, EndCondition.FREE)
        rest_ratio, _ = _ratio_within(start, waypoint, EndCondition.REST)
        if rest_ratio <= 1.02:  # the start allows a segment within the limits
            assert ratio <= 1.02
        worst = max(worst, ratio)
        start = PiecewisePolynomial((piece,)).sample(min(1.0, piece.duration_s))
    assert worst < 2.0
