"""The privileged expert: picks the best min-snap waypoint with the whole map in view.

Per decision (REFERENCE section 1): candidate waypoints are sampled around points of
the A* path ahead and kept where the camera sees them (the view cone); each is planned
from the current state with the batched min-snap and scored with

    J = l1 * J_obs + l2 * J_dist + l3 * J_angle

- ``J_obs = max_t relu(d_cutoff - c(t))``: how far the trajectory enters the cutoff
  distance of an obstacle (``c`` is the clearance of the vehicle's body);
- ``J_dist = d_goal(xi(T))^2 - d_goal(xi(0))^2``: negative progress in squared
  collision-free geodesic distance (Fast Marching);
- ``J_angle = mean_t |psi(t) - psi_opt(xi(t))|``: heading error against the steepest
  descent of the geodesic field.

Candidates whose trajectory comes closer to an obstacle than ``min_clearance_m`` are
infeasible; the lowest-cost feasible candidate wins. With ``preferred_clearance_m`` the
winner is drawn first from the roomy candidates, those that keep that clearance and
still make at least half the best feasible progress; only when there is none does the
tighter margin apply (a wide berth through doors, the narrow one under tables).
With ``max_path_slope_deg`` the path and the distance to the goal are those of
:mod:`planning.slope_paths`, which never climb or dive more steeply than the view cone
lets a waypoint lie (instead of A* and Fast Marching, which may lead straight down).
Staying put (braking to the current position) is always a candidate; if nothing is
feasible the clearest candidate wins.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from flight.frames import quat_to_yaw, world_to_heading, wrap_angle
from flight.types import FlatState, Observation, Waypoint
from planning.astar import NoPathError, astar
from planning.expert_config import ExpertConfig
from planning.fields import UNREACHABLE_M, GoalFieldCache, ScalarField, optimal_heading_rad
from planning.minsnap import EndCondition, MotionLimits, StartStates, plan_within_limits
from planning.occupancy import OccupancyGrid
from planning.polynomial import derivative_basis
from planning.slope_paths import SlopeLimitedPaths, slope_limited_paths
from planning.view_cone import ViewCone, in_view

NEAR_GOAL_M = 0.3  # within this geodesic distance the optimal heading is the goal bearing
DESCENT_STEP_M = 0.1
"""Step of :func:`descent_path` (a coarse field's voxel, see ``field_coarsening``)."""
MIN_DESCENT_GRADIENT = 0.1
"""A geodesic field's gradient is about 1 where it is defined; below this it has vanished."""


@dataclass(frozen=True)
class ExpertMaps:
    """What the expert knows of a scene.

    Attributes:
        planning_grid: occupancy inflated by the vehicle's radius (A* and FMM run here).
        obstacle_distance: signed distance (m) to the raw obstacles.
        goal_fields: geodesic distance fields per goal, on ``planning_grid``.
        vehicle_radius_m: the vehicle's radius; clearance = obstacle distance - radius.
    """

    planning_grid: OccupancyGrid
    obstacle_distance: ScalarField
    goal_fields: GoalFieldCache[ScalarField]
    vehicle_radius_m: float


@dataclass(frozen=True)
class CandidateScores:
    """The scored candidates of one decision (world frame), for inspection and tests."""

    targets: np.ndarray
    obstacle_cost: np.ndarray
    progress_cost: np.ndarray
    heading_cost: np.ndarray
    min_clearance_m: np.ndarray
    feasible: np.ndarray
    total: np.ndarray


@dataclass(frozen=True)
class _Candidates:
    """A decision's candidate targets ``[x, y, z, yaw]`` (N, 4), waiting to be scored."""

    position_m: np.ndarray
    yaw_rad: float
    start: FlatState
    targets: np.ndarray
    field: ScalarField


_START_FIELDS = (
    "position_m",
    "velocity_mps",
    "acceleration_mps2",
    "jerk_mps3",
    "yaw_rad",
    "yaw_rate_radps",
)


class ExpertPolicy:
    """The privileged expert of the paper, as a :class:`flight.interfaces.Policy`."""

    name = "expert"
    needs_image = False

    def __init__(
        self,
        maps: ExpertMaps,
        limits: MotionLimits,
        view_cone: ViewCone,
        config: ExpertConfig,
        seed: int = 0,
        end: EndCondition = EndCondition.REST,
    ) -> None:
        self._maps = maps
        self._end = end
        self._limits = limits
        self._cone = view_cone
        self._config = config
        self._rng = np.random.default_rng(seed)
        self._unit_times = np.linspace(0.0, 1.0, config.trajectory_samples)
        self.last_scores: CandidateScores | None = None
        self._slope_paths: GoalFieldCache[SlopeLimitedPaths] | None = None
        if config.max_path_slope_deg is not None:
            compute = partial(slope_limited_paths, max_slope_deg=config.max_path_slope_deg)
            self._slope_paths = GoalFieldCache(maps.planning_grid, compute=compute)

    @property
    def maps(self) -> ExpertMaps:
        """The maps the expert plans on."""
        return self._maps

    def propose(self, observation: Observation) -> Waypoint:
        """The lowest-cost waypoint, heading frame."""
        return self.propose_many([observation])[0]

    def propose_many(self, observations: Sequence[Observation]) -> list[Waypoint]:
        """:meth:`propose` for each of several observations of one goal, in order (the
        same random draws), their candidates planned and scored as one batch.

        Raises:
            ValueError: the observations do not share one goal.
        """
        goals = np.array([observation.goal_world_m for observation in observations])
        if not (goals == goals[0]).all():
            raise ValueError("propose_many takes observations of one goal")
        decisions = [self._candidates_of(observation) for observation in observations]
        pending = [decision for decision in decisions if isinstance(decision, _Candidates)]
        scores = self._score_batch(
            [decision.start for decision in pending],
            [decision.targets for decision in pending],
            pending[0].field if pending else None,
        )
        scored = iter(scores)  # in the order of the pending decisions
        waypoints = []
        for decision in decisions:
            if isinstance(decision, Waypoint):
                self.last_scores = None
                waypoints.append(decision)
                continue
            self.last_scores = next(scored)
            chosen = self.last_scores.targets[self._choose(self.last_scores)]
            offset = world_to_heading(chosen[:3] - decision.position_m, decision.yaw_rad)
            waypoints.append(Waypoint(offset, float(wrap_angle(chosen[3] - decision.yaw_rad))))
        return waypoints

    def _candidates_of(self, observation: Observation) -> _Candidates | Waypoint:
        """The visible candidate targets of a decision; or, where none is visible, the
        turn toward the path ("look before you leap")."""
        state = observation.state
        position = state.position_m
        yaw_rad = quat_to_yaw(state.quat_xyzw)
        goal = observation.goal_world_m
        field, path = self._route(position, goal)
        anchors = self._anchors(path, goal)
        candidates = self._candidates(anchors)
        offsets = world_to_heading(candidates - position, yaw_rad)
        visible = in_view(offsets, self._cone) & ~self._maps.planning_grid.is_occupied(candidates)
        toward = anchors[0] - position
        if not visible.any():
            bearing = float(wrap_angle(np.arctan2(toward[1], toward[0]) - yaw_rad))
            return Waypoint(np.zeros(3), bearing)
        targets = candidates[visible]
        headings = self._target_headings(field, position, targets)
        # Staying put (braking to the current position, turning toward the path) is
        # always a candidate: the choice when nothing ahead is feasible.
        stay = np.append(position, np.arctan2(toward[1], toward[0]))
        targets = np.vstack([np.column_stack([targets, headings]), stay])
        return _Candidates(position, yaw_rad, observation.plan_start, targets, field)

    def _choose(self, scores: CandidateScores) -> int:
        """Index of the winning candidate (see the module docstring)."""
        if not scores.feasible.any():
            return int(np.argmax(scores.min_clearance_m))
        allowed = scores.feasible
        preferred = self._config.preferred_clearance_m
        if preferred is not None:
            best_progress = scores.progress_cost[scores.feasible].min()
            roomy = (
                scores.feasible
                & (scores.min_clearance_m >= preferred)
                & (scores.progress_cost <= 0.5 * min(best_progress, 0.0))
            )
            if roomy.any():
                allowed = roomy
        return int(np.argmin(np.where(allowed, scores.total, np.inf)))

    def score(self, start: FlatState, targets: np.ndarray, field: ScalarField) -> CandidateScores:
        """Plan and score candidate targets ``[x, y, z, yaw]`` (N, 4), world frame."""
        return self._score_batch([start], [targets], field)[0]

    def _score_batch(
        self, starts: list[FlatState], targets: list[np.ndarray], field: ScalarField | None
    ) -> list[CandidateScores]:
        """:meth:`score` of each start's targets, planned and sampled as one batch."""
        if not starts:
            return []
        assert field is not None
        config = self._config
        sizes = [len(rows) for rows in targets]
        rows = np.vstack(targets)
        start: FlatState | StartStates = starts[0]
        if len(starts) > 1:
            start = StartStates(
                *(
                    np.repeat([getattr(s, name) for s in starts], sizes, axis=0)
                    for name in _START_FIELDS
                )
            )
        durations, coeffs = plan_within_limits(start, rows, self._limits, self._end)
        basis = derivative_basis(durations[:, None] * self._unit_times[None, :], 0)  # (N, K, 8)
        samples = np.einsum("nkc,nac->nka", basis, coeffs)  # (N, K, 4)
        points = samples[..., :3].reshape(-1, 3)
        shape = samples.shape[:2]
        clearance = (
            self._maps.obstacle_distance.sample(points).reshape(shape) - self._maps.vehicle_radius_m
        )
        obstacle_cost = np.maximum(config.cutoff_m - clearance, 0.0).max(axis=1)
        distance_start = np.repeat(field.sample(np.array([s.position_m for s in starts])), sizes)
        distance_end = field.sample(samples[:, -1, :3])
        progress_cost = distance_end**2 - distance_start**2
        optimal = optimal_heading_rad(field, points).reshape(shape)
        heading_cost = np.abs(wrap_angle(samples[..., 3] - optimal)).mean(axis=1)
        total = (
            config.obstacle_weight * obstacle_cost
            + config.progress_weight * progress_cost
            + config.heading_weight * heading_cost
        )
        min_clearance_m = clearance.min(axis=1)
        bounds = np.cumsum(sizes)[:-1]
        columns = zip(
            *(
                np.split(column, bounds)
                for column in (
                    rows,
                    obstacle_cost,
                    progress_cost,
                    heading_cost,
                    min_clearance_m,
                    min_clearance_m >= config.min_clearance_m,
                    total,
                )
            ),
            strict=True,
        )
        return [CandidateScores(*column) for column in columns]

    def _route(
        self, position: np.ndarray, goal: np.ndarray
    ) -> tuple[ScalarField, np.ndarray | None]:
        """The distance field to the goal and the path to it from here (None: no path)."""
        if self._slope_paths is not None:
            paths = self._slope_paths.get(goal)
            return paths.field, np.vstack([paths.path_from(position), goal])
        grid = self._maps.planning_grid
        field = self._maps.goal_fields.get(goal)
        if self._config.path_method == "descent":
            path = descent_path(field, position, goal, max(self._config.lookahead_m))
            if path is not None:
                return field, path
        try:
            return field, astar(grid, _free_near(grid, position), goal, heuristic=field)
        except NoPathError:
            return field, None

    def _anchors(self, path: np.ndarray | None, goal: np.ndarray) -> np.ndarray:
        """Points of the path at the configured arc lengths ahead (the goal if nearer)."""
        if path is None:
            return np.asarray(goal, dtype=float)[None]
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(steps)])
        lengths = np.minimum(np.asarray(self._config.lookahead_m), arc[-1])
        anchors = np.column_stack([np.interp(lengths, arc, path[:, i]) for i in range(3)])
        return np.vstack([anchors, goal]) if arc[-1] <= max(self._config.lookahead_m) else anchors

    def _candidates(self, anchors: np.ndarray) -> np.ndarray:
        config = self._config
        draws = self._rng.normal(
            0.0, config.sample_spread_m, (len(anchors), config.samples_per_anchor, 3)
        )
        return np.vstack([anchors, (anchors[:, None, :] + draws).reshape(-1, 3)])

    def _target_headings(
        self, field: ScalarField, position: np.ndarray, targets: np.ndarray
    ) -> np.ndarray:
        """Heading at each target: down the geodesic field, or toward it near the goal."""
        optimal = optimal_heading_rad(field, targets)
        toward = targets - position
        bearing = np.arctan2(toward[:, 1], toward[:, 0])
        return np.where(field.sample(targets) > NEAR_GOAL_M, optimal, bearing)


def descent_path(
    field: ScalarField,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    length_m: float,
    step_m: float = DESCENT_STEP_M,
) -> np.ndarray | None:
    """The way down a geodesic field from ``start_m``: points ``step_m`` apart along the
    steepest descent until ``length_m`` of it, or until the goal is within a step (the
    goal is then the last point).

    None where the descent cannot start or stalls before ``length_m`` and the goal: the
    start is cut off from the goal (``UNREACHABLE_M``), or the gradient vanishes.
    """
    point = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    points = [point]
    for step in range(int(np.ceil(length_m / step_m))):
        if float(np.linalg.norm(goal - point)) <= step_m:
            points.append(goal)
            return np.array(points)
        value, gradient = field.value_and_gradient_at(point)
        if step == 0 and value >= 0.5 * UNREACHABLE_M:
            return None
        norm = float(np.linalg.norm(gradient))
        if norm < MIN_DESCENT_GRADIENT:
            return None
        point = point - (step_m / norm) * gradient
        points.append(point)
    return np.array(points)


def _free_near(grid: OccupancyGrid, point: np.ndarray, search_m: float = 0.3) -> np.ndarray:
    """``point`` if its voxel is free, else the nearest free voxel centre within ``search_m``."""
    if not grid.is_occupied(point[None])[0]:
        return point
    steps = int(np.ceil(search_m / grid.resolution_m))
    axis = np.arange(-steps, steps + 1) * grid.resolution_m
    offsets = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    offsets = offsets[np.argsort(np.linalg.norm(offsets, axis=1))]
    free = ~grid.is_occupied(point + offsets)
    return point + offsets[np.argmax(free)] if free.any() else point
