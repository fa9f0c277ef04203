"""Seeded (start, goal) episodes in a scene, each tagged with what makes it hard.

Categories, each decided by the geometry of the collision-free geodesic path (found by
A* on the planning grid, with the start's Fast Marching field as its heuristic):

- ``doorway``: start and goal lie in different rooms and the path goes through a doorway;
- ``under``: the path passes beneath an obstacle (not the ceiling);
- ``over``: the path rises above both the start and the goal by ``RISE_M``, and its
  highest stretch passes over an obstacle;
- ``corner``: the path stays near the start and goal heights and turns by at least
  ``CORNER_TURN_DEG`` around something in the way.

Every episode's straight line from start to goal is blocked, so none is solved by
flying straight. The same seed gives the same episodes.

With ``coarse`` (data generation's episodes) the start's field is marched on the coarser
grid of the expert (:func:`planning.fields.coarse_geodesic_distance`) and the path is its
steepest descent from the goal (:func:`planning.expert.descent_path`) instead of A*: the
same categories, decided on a smoother path, at a fraction of the cost (the evaluation's
episodes keep A*, so its reports stay comparable).
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from functools import partial

import numpy as np
from scipy import ndimage

from flight.sim_profile import SimProfile
from planning.astar import NoPathError, astar, path_length_m
from planning.expert import ExpertMaps, descent_path
from planning.fields import UNREACHABLE_M, GoalFieldCache, ScalarField, coarse_geodesic_distance
from planning.occupancy import OccupancyGrid
from sim.expert_maps import maps_dir, profile_maps
from sim.room_map import RoomMap, room_map
from sim.scene import Scene, Vec3
from sim.scene_content import scene_sha256
from sim.scene_files import load_scene
from sim.vehicle_params import load_vehicle

CATEGORIES = ("corner", "over", "under", "doorway")
RISE_M = 0.25
DIP_M = 0.15
CORNER_TURN_DEG = 45.0
LEVEL_BAND_M = 0.3
MIN_SEPARATION_M = 1.5
WALL_MARGIN_M = 0.35  # starts and goals keep this clearance from every obstacle
END_MARGIN_M = 0.3  # over and under ends keep this clearance (they stand near furniture)
STRADDLE_DIRECTIONS = 12
GOALS_PER_START = 200  # one Fast Marching field serves this many goals
ATTEMPTS_PER_EPISODE = 40
REUSE_START_PROBABILITY = 0.5
FIELD_CACHE_STARTS = 16
SAMPLER_VERSION = 7  # bump when sampling changes, to invalidate cached episodes
COARSE_FACTOR = 2  # a coarse sampler's fields are marched on a grid this many times coarser
FLOOR_CONTACT_M = 0.05  # a solid whose bottom is this low stands on the floor
PAIR_MARGIN_M = 2.0  # a coarse sampler marches an over or under pair's field this far round it


@dataclass(frozen=True)
class Episode:
    """One evaluation episode.

    Attributes:
        scene: scene name.
        seed: the seed the episode was drawn with.
        index: its position in the drawn list.
        category: one of :data:`CATEGORIES`.
        start_m: start position (hovering), world frame.
        start_yaw_rad: start heading.
        goal_m: goal position, world frame.
        geodesic_m: collision-free path length from start to goal.
    """

    scene: str
    seed: int
    index: int
    category: str
    start_m: tuple[float, float, float]
    start_yaw_rad: float
    goal_m: tuple[float, float, float]
    geodesic_m: float


def classify(
    raw: OccupancyGrid,
    planning: OccupancyGrid,
    scene: Scene,
    path: np.ndarray,
    rooms: RoomMap | None = None,
) -> str | None:
    """The category of a geodesic ``path`` (K, 3) from its first to its last point, or None.

    ``raw`` is the obstacle grid, ``planning`` the inflated one, ``rooms`` the scene's
    (default: :func:`sim.room_map.room_map`). A path with a clear straight line from start
    to goal has no category.
    """
    start, goal = path[0], path[-1]
    if _segment_free(planning, start, goal):
        return None
    rooms = rooms or room_map(scene, planning)
    if rooms.room_of(start) != rooms.room_of(goal) and rooms.through_doorway(path):
        return "doorway"
    covered = _covered(raw, path, scene.interior_bounds()[1][2])
    if covered.any() and path[:, 2].min() < min(start[2], goal[2]) - DIP_M:
        return "under"
    top_m = path[:, 2].max()
    crest = path[path[:, 2] >= top_m - raw.resolution_m]  # the highest stretch of the path
    if top_m > max(start[2], goal[2]) + RISE_M and any(_obstacle_below(raw, p) for p in crest):
        return "over"
    line_z = np.interp(np.arange(len(path)), [0, len(path) - 1], [start[2], goal[2]])
    level = np.abs(path[:, 2] - line_z).max() < LEVEL_BAND_M
    if level and _turn_deg(path) >= CORNER_TURN_DEG:
        return "corner"
    return None


def draw_episodes(
    profile: SimProfile, scenes: Sequence[str], count: int, seed: int, coarse: bool = False
) -> list[Episode]:
    """``count`` episodes spread evenly over ``scenes`` (names or paths), cached on disk by
    the scene's content (``coarse``: see the module's docstring)."""
    vehicle = load_vehicle(profile.vehicle)
    settings = f"{SAMPLER_VERSION}:{vehicle.body_radius_m}:{profile.expert.min_clearance_m}"
    if coarse:
        settings += f":coarse{COARSE_FACTOR}"
    episodes: list[Episode] = []
    for index, name in enumerate(scenes):
        share = count // len(scenes) + (1 if index < count % len(scenes) else 0)
        if share == 0:
            continue
        scene = load_scene(name)
        scene_seed = seed + 7919 * index
        key = hashlib.sha256(f"{settings}:{scene_sha256(scene)}".encode()).hexdigest()[:16]
        path = maps_dir() / "episodes" / f"{scene.name}-{key}-{scene_seed}-{share}.json"
        if path.exists():
            drawn = [_episode_from_dict(row) for row in json.loads(path.read_text())]
        else:
            maps, raw = profile_maps(profile, scene)
            drawn = sample_episodes(scene, maps, raw, share, scene_seed, coarse)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps([asdict(e) for e in drawn]))
        episodes += [replace(e, scene=name) for e in drawn]
    return episodes


def sample_episodes(
    scene: Scene,
    maps: ExpertMaps,
    raw: OccupancyGrid,
    count: int,
    seed: int,
    coarse: bool = False,
) -> list[Episode]:
    """Draw ``count`` episodes in ``scene``, cycling through the categories (``coarse``:
    see the module's docstring).

    A category the scene's geometry cannot offer is never proposed (one line on stderr
    says which and why); one it offers but that gives nothing within ``ATTEMPTS_PER_EPISODE``
    proposals is skipped for that episode (the next one is tried), so every episode has
    a category.

    Raises:
        ValueError: the scene offers no category at all.
    """
    rng = np.random.default_rng(seed)
    sampler = _Sampler(scene, maps, raw, rng, coarse)
    if sampler.missing:
        lacks = "; ".join(f"{c}: {why}" for c, why in sampler.missing.items())
        print(
            f"scene {scene.name}: no {', '.join(sampler.missing)} episodes ({lacks})",
            file=sys.stderr,
        )
    episodes: list[Episode] = []
    while len(episodes) < count:
        found = None
        for offset in range(len(CATEGORIES)):
            target = CATEGORIES[(len(episodes) + offset) % len(CATEGORIES)]
            found = None if target in sampler.missing else sampler.draw(target)
            if found is not None:
                break
        if found is None:
            lacks = "; ".join(f"{c}: {why}" for c, why in sampler.missing.items())
            raise ValueError(
                f"scene {scene.name!r} offers no episode of any category ({lacks or 'none found'})"
            )
        category, path = found
        toward = path[min(len(path) - 1, 20)] - path[0]
        yaw = float(np.arctan2(toward[1], toward[0]) + rng.uniform(-np.pi / 4, np.pi / 4))
        episodes.append(
            Episode(
                scene=scene.name,
                seed=seed,
                index=len(episodes),
                category=category,
                start_m=_rounded(path[0]),
                start_yaw_rad=round(yaw, 4),
                goal_m=_rounded(path[-1]),
                geodesic_m=round(path_length_m(path), 4),
            )
        )
    return episodes


class _Sampler:
    """Proposes (start, goal) pairs shaped for each category and keeps those that classify.

    ``over`` and ``under`` pairs straddle a floor box or an overhang (a shelf, or a box
    hanging from the ceiling) at heights its body blocks; ``corner`` and ``doorway`` pairs
    share one start's Fast Marching field, which makes A* between them cheap; starts
    that gave an episode are drawn again, with new goals, half of the time.
    """

    def __init__(
        self,
        scene: Scene,
        maps: ExpertMaps,
        raw: OccupancyGrid,
        rng: np.random.Generator,
        coarse: bool = False,
    ) -> None:
        self._scene = scene
        self._maps = maps
        self._raw = raw
        self._rng = rng
        self._coarse = coarse
        self._points = _candidate_points(maps, scene)
        # Fast Marching fields of recent starts, and the starts that gave an episode of
        # each category: reusing them with new goals saves most of the fields.
        self._fields: GoalFieldCache[ScalarField] = GoalFieldCache(
            maps.planning_grid,
            capacity=FIELD_CACHE_STARTS,
            compute=partial(coarse_geodesic_distance, factor=COARSE_FACTOR if coarse else 1),
        )
        self._fertile: dict[str, list[np.ndarray]] = {c: [] for c in CATEGORIES}
        self._rooms = room_map(scene, maps.planning_grid)
        corridors = [room for room in scene.rooms if room.kind == "corridor"]
        in_corridor = np.zeros(len(self._points), dtype=bool)
        for corridor in corridors:
            low, high = np.asarray(corridor.min_xy_m), np.asarray(corridor.max_xy_m)
            xy = self._points[:, :2]
            in_corridor |= ((xy >= low) & (xy <= high)).all(axis=1)
        self._corridor_points = self._points[in_corridor] if in_corridor.any() else self._points
        ceiling_m = scene.interior_bounds()[1][2]
        solids = [b.aabb() for b in scene.boxes]
        if scene.assets:  # models' furniture is found in the voxels
            solids += _solids_of(raw, scene.interior_bounds())
        self._floor_boxes = [
            (low, high)
            for low, high in solids
            if low[2] < FLOOR_CONTACT_M and 0.5 < high[2] < ceiling_m - 0.8
        ]
        self._overhangs = [(low, high) for low, high in solids if low[2] > 0.4] + [
            s.primitives()[0].aabb() for s in scene.shelves
        ]
        self.missing: dict[str, str] = {}
        """The categories the scene cannot offer, with why."""
        if not self._rooms.has_doorways():
            self.missing["doorway"] = "no doorway between two of its rooms"
        if not self._floor_boxes:
            self.missing["over"] = "nothing on the floor from 0.5 m to 0.8 m below the top"
        if not self._overhangs:
            self.missing["under"] = "no overhang (its bottom above 0.4 m)"

    def draw(self, target: str) -> tuple[str, np.ndarray] | None:
        for _ in range(ATTEMPTS_PER_EPISODE):
            found = self._propose(target)
            if found is not None:
                return found
        return None

    def _propose(self, target: str) -> tuple[str, np.ndarray] | None:
        if target in ("over", "under"):
            obstacles = self._floor_boxes if target == "over" else self._overhangs
            low, high = obstacles[self._rng.integers(len(obstacles))]
            z_low = 0.4 if target == "over" else low[2] + 0.05
            ceiling_m = self._scene.interior_bounds()[1][2]
            z_high = high[2] - 0.1 if target == "over" else min(high[2], ceiling_m) - END_MARGIN_M
            pair = self._straddle(np.asarray(low), np.asarray(high), z_low, z_high)
            if pair is None:
                return None
            path = self._path(*pair)
            return None if path is None else self._labelled(target, path)
        fertile = self._fertile[target]
        if fertile and self._rng.random() < REUSE_START_PROBABILITY:
            start = fertile[self._rng.integers(len(fertile))]
        else:
            starts = self._corridor_points if target == "corner" else self._points
            start = starts[self._rng.integers(len(starts))]
        goals = self._points[self._rng.integers(len(self._points), size=GOALS_PER_START)]
        distance = np.linalg.norm(goals - start, axis=1)
        start_room = self._rooms.room_of(start)
        rooms = [self._rooms.room_of(goal) for goal in goals]
        if target == "corner":
            # Around a corner without a doorway: within a room, or along the corridors.
            near = np.array(
                [room == start_room or self._corridors({room, start_room}) for room in rooms]
            )
            level = np.abs(goals[:, 2] - start[2]) < 0.3
            goals = goals[near & level & (distance >= MIN_SEPARATION_M)]
        else:
            other = np.array([room not in (None, start_room) for room in rooms])
            goals = goals[other & (distance >= MIN_SEPARATION_M)]
        grid = self._maps.planning_grid
        goals = goals[[not _segment_free(grid, start, goal) for goal in goals]]
        if len(goals) == 0:
            return None
        field = self._fields.get(start)
        goals = goals[field.sample(goals) < UNREACHABLE_M / 2]
        for goal in goals:
            path = self._path(start, goal, field)
            if path is None:
                continue
            found = self._labelled(target, path)
            if found is not None:
                self._fertile[target].append(start)
                return found
        return None

    def _path(
        self, start: np.ndarray, goal: np.ndarray, start_field: ScalarField | None = None
    ) -> np.ndarray | None:
        """The geodesic path from ``start`` to ``goal`` (None: there is none): A* from the
        goal down the start's field as its heuristic (without a field, A* from the start
        with the octile distance), or with ``coarse`` the steepest descent of the start's
        coarse field from the goal (without a field, one marched within
        ``PAIR_MARGIN_M`` of the pair)."""
        grid = self._maps.planning_grid
        if not self._coarse:
            try:
                if start_field is None:
                    return astar(grid, start, goal)
                return astar(grid, goal, start, heuristic=start_field)[::-1]
            except NoPathError:
                return None
        if grid.is_occupied(np.array([start, goal])).any():
            return None
        if start_field is None:  # a short pair: its field in a box around it
            low, high = np.minimum(start, goal), np.maximum(start, goal)
            nearby = grid.cropped(low - PAIR_MARGIN_M, high + PAIR_MARGIN_M)
            field = coarse_geodesic_distance(nearby, start, factor=COARSE_FACTOR)
        else:
            field = start_field
        reach_m = float(field.sample(goal)[0])
        if reach_m >= UNREACHABLE_M / 2:
            return None
        # Steps of the coarse field's voxel, halved after (the classification counts points
        # a planning voxel apart, as on an A* path).
        step_m = COARSE_FACTOR * grid.resolution_m
        path = descent_path(field, goal, start, 2.0 * reach_m + 1.0, step_m)
        return None if path is None else _halved_steps(path[::-1])

    def _straddle(
        self, low: np.ndarray, high: np.ndarray, z_low: float, z_high: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Two free points on opposite sides of the box ``low``..``high``, across its long side."""
        if z_high <= z_low:
            return None
        centre = (low + high) / 2
        half = (high - low) / 2
        across = 0.0 if half[0] <= half[1] else np.pi / 2  # across the box's long side
        jitter = self._rng.uniform(-np.pi / 6, np.pi / 6, STRADDLE_DIRECTIONS)
        for angle in across + jitter:
            direction = np.array([np.cos(angle), np.sin(angle), 0.0])
            reach = abs(direction[0]) * half[0] + abs(direction[1]) * half[1]
            ends = np.array(
                [
                    centre + sign * direction * (reach + self._rng.uniform(0.5, 1.2))
                    for sign in (-1.0, 1.0)
                ]
            )
            ends[:, 2] = self._rng.uniform(z_low, z_high, size=2)
            clearance = self._maps.obstacle_distance.sample(ends)
            same_room = self._rooms.room_of(ends[0]) == self._rooms.room_of(ends[1])
            inside = self._maps.planning_grid.in_bounds(ends).all()
            if same_room and inside and (clearance >= END_MARGIN_M).all():
                return ends[0], ends[1]
        return None

    def _corridors(self, names: set[str | None]) -> bool:
        return all(name in self._rooms.corridors for name in names if name is not None)

    def _labelled(self, target: str, path: np.ndarray) -> tuple[str, np.ndarray] | None:
        category = classify(self._raw, self._maps.planning_grid, self._scene, path, self._rooms)
        return (target, path) if category == target else None


def _episode_from_dict(row: dict[str, object]) -> Episode:
    fields = dict(row)
    fields["start_m"] = tuple(fields["start_m"])  # type: ignore[arg-type]
    fields["goal_m"] = tuple(fields["goal_m"])  # type: ignore[arg-type]
    return Episode(**fields)  # type: ignore[arg-type]


def _solids_of(raw: OccupancyGrid, bounds: tuple[Vec3, Vec3]) -> list[tuple[Vec3, Vec3]]:
    """The bounding boxes of the solids in ``raw`` between the floor and the ceiling of
    the flyable ``bounds`` (connected voxels; the floor, the ceiling and whatever joins
    them, such as walls, left out): the furniture of a scene made of models."""
    (_, _, floor_m), (_, _, top_m) = bounds
    heights = raw.origin_m[2] + np.arange(raw.shape[2]) * raw.resolution_m
    between = (heights > floor_m + raw.resolution_m) & (heights < top_m - raw.resolution_m)
    labels, _ = ndimage.label(raw.occupied & between[None, None, :])
    solids = []
    for found in ndimage.find_objects(labels):
        if found is None:
            continue
        low = raw.index_to_world([s.start for s in found]) - raw.resolution_m / 2
        high = raw.index_to_world([s.stop - 1 for s in found]) + raw.resolution_m / 2
        bottom_m, tall_m = low[0, 2] - floor_m, high[0, 2] - low[0, 2]
        if tall_m < top_m - floor_m - 4 * raw.resolution_m:  # walls reach the ceiling
            low[0, 2] = floor_m if bottom_m < 2 * raw.resolution_m else low[0, 2]
            solids.append((_rounded(low[0]), _rounded(high[0])))
    return solids


def _candidate_points(maps: ExpertMaps, scene: Scene) -> np.ndarray:
    """Free voxel centres with a margin from obstacles, at flying heights."""
    points = maps.planning_grid.free_points()
    clearance = maps.obstacle_distance.sample(points)
    ceiling_m = scene.interior_bounds()[1][2]
    keep = (
        (clearance >= WALL_MARGIN_M)
        & (points[:, 2] >= 0.4)
        & (points[:, 2] <= min(2.0, ceiling_m - WALL_MARGIN_M))
    )
    if not keep.any():
        raise ValueError(f"scene {scene.name!r} has no free space for episodes")
    return points[keep]


def _halved_steps(path: np.ndarray) -> np.ndarray:
    """The polyline with the midpoint of every step inserted."""
    halved = np.empty((2 * len(path) - 1, 3))
    halved[0::2] = path
    halved[1::2] = 0.5 * (path[:-1] + path[1:])
    return halved


def _segment_free(grid: OccupancyGrid, a: np.ndarray, b: np.ndarray) -> bool:
    steps = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.5 * grid.resolution_m))))
    points = a + np.linspace(0.0, 1.0, steps)[:, None] * (b - a)
    return not grid.is_occupied(points).any()


def _covered(raw: OccupancyGrid, path: np.ndarray, ceiling_m: float) -> np.ndarray:
    """For each path point, whether an obstacle other than the ceiling lies above it."""
    heights = np.arange(0.1, 3.0, raw.resolution_m)
    above = path[:, None, :] + heights[None, :, None] * np.array([0.0, 0.0, 1.0])
    below_ceiling = above[..., 2] < ceiling_m - raw.resolution_m
    occupied = raw.is_occupied(above.reshape(-1, 3)).reshape(above.shape[:2]) & below_ceiling
    return occupied.any(axis=1)


def _obstacle_below(raw: OccupancyGrid, point: np.ndarray) -> bool:
    heights = np.arange(0.1, point[2] - raw.resolution_m, raw.resolution_m)
    below = point[None, :] - heights[:, None] * np.array([0.0, 0.0, 1.0])
    return bool(raw.is_occupied(below).any())


def _turn_deg(path: np.ndarray) -> float:
    """Largest horizontal angle between the path's initial and any later direction."""
    horizontal = path[:, :2]
    steps = horizontal[5:] - horizontal[0]
    lengths = np.linalg.norm(steps, axis=1)
    if not (lengths > 0.3).any():
        return 0.0
    first = steps[np.argmax(lengths > 0.3)]
    later = steps[lengths > 0.3]
    cosines = later @ first / (np.linalg.norm(later, axis=1) * np.linalg.norm(first))
    return float(np.degrees(np.arccos(np.clip(cosines.min(), -1.0, 1.0))))


def _rounded(point: np.ndarray) -> tuple[float, float, float]:
    x, y, z = (round(float(v), 3) for v in point)
    return (x, y, z)
