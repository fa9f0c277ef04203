"""Voxelising a PyBullet world: an occupancy grid of whatever collision geometry is loaded.

Method (ray casting, so boxes, cylinders, meshes and URDF assets all work):

1. Three families of parallel rays, along z (``VERTICAL_SUPERSAMPLING`` rays per voxel
   edge in x and in y), along x and along y (``HORIZONTAL_SUPERSAMPLING`` per voxel edge
   across them), each cast from both ends over the whole extent of the loaded bodies
   (their bounding boxes), so that every ray starts outside every finite body.
   ``rayTestBatch`` with ``reportHitNumber = 0, 1, 2, ...`` enumerates every surface a
   ray crosses, coincident ones included (a box standing on another, or on the floor).
2. Bullet reports a convex shape (box, cylinder, sphere, convex mesh) only where a ray
   enters it, a concave triangle mesh at every crossing. So per ray and body link: if
   the crossings seen from both ends are the same set, the link is a triangle mesh;
   otherwise each entry seen from the far end is the upper end of a solid interval and
   each entry seen from the near end a lower end (a link whose counts differ, a ray
   grazing an edge, is dropped for that ray, unless the ray starts at a plane, below,
   where the missing ends are).
3. A voxel is occupied when a convex solid interval of a ray through its cross-section
   overlaps it by more than ``SURFACE_TOLERANCE_M`` (max-pooled over the supersampled
   rays, OR-ed over the families), so slabs are never lost however thin. Across the
   rays: any obstacle at least ``resolution_m / VERTICAL_SUPERSAMPLING`` wide in x and in
   y is caught by the vertical rays; a plate thinner than that in x or y by the
   horizontal rays when it spans ``resolution_m`` in its other two axes; and any vertical
   pole of radius above 0.293 ``resolution_m`` (1.5 cm at 5 cm voxels) by one family or
   another, since the horizontal rays run a quarter voxel in, on a subset of the
   vertical lattice, and so cover the spots between vertical rays.
4. Triangle meshes: every voxel holding a crossing is occupied (the surface itself), and
   a voxel counts as inside a mesh when the even-odd pairing of crossings says so along
   all three families: a closed mesh is filled, an open one (no inside) is not.
5. Planes (``GEOM_PLANE``, the floor) are half-spaces: a voxel is occupied when its
   centre lies on or below one (the floor at z = 0 fills the voxels centred at z <= 0
   only). Rays ignore their hits, start ``CAP_OFFSET_M`` above a plane across them, and
   are not cast where they run inside one.

Cost: about 2 s for a 10 m x 8 m x 2.7 m room at 5 cm on two cores, almost all of it in
Bullet (``tools/bench_maps.py``).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

from planning.occupancy import FloatArray, IntArray, OccupancyGrid

VERTICAL_SUPERSAMPLING = 2
"""Vertical rays per voxel edge, along x and along y."""
HORIZONTAL_SUPERSAMPLING = 1
"""Horizontal rays per voxel edge across them (along z and the other horizontal axis)."""
RAY_BATCH_SIZE = 16000
"""Most rays per ``rayTestBatch`` call (PyBullet 3.2.7 silently returns nothing for 16384)."""
SURFACE_TOLERANCE_M = 1e-4
"""Crossings closer than this along a ray are one surface; overlaps below it do not count
(m)."""
RAY_MARGIN_M = 0.1
"""Rays start and end this far beyond the bodies' bounding boxes and the bounds (m)."""
CAP_OFFSET_M = 1e-3
"""Rays that a plane stops start this far outside its half-space (m)."""
_FINITE_EXTENT_M = 1e6
"""Bounding boxes reaching beyond this (a plane's) are not used for the ray extent (m)."""
_PARALLEL_TOLERANCE = 1e-9
"""Planes whose normal is within this of a ray axis (cosine) stand across those rays."""
_LINK_KEY_BASE = 1 << 20
"""Body id and link index pack into one integer key ``body * base + link + 1``."""


@dataclass(frozen=True)
class _Plane:
    """A half-space ``normal . (x - point) <= 0`` (world frame, unit normal)."""

    point_m: FloatArray
    normal: FloatArray


@dataclass(frozen=True)
class _Family:
    """Parallel rays along ``axis`` on a lattice ``supersampling`` times finer than the
    voxels, the first ray ``offset`` lattice spacings above the grid's lower faces."""

    axis: int
    supersampling: int
    offset: float

    @property
    def across(self) -> tuple[int, int]:
        """The two axes across the rays, in increasing order."""
        first, second = (other for other in range(3) if other != self.axis)
        return (first, second)


_FAMILIES = (
    _Family(axis=2, supersampling=VERTICAL_SUPERSAMPLING, offset=0.5),
    _Family(axis=0, supersampling=HORIZONTAL_SUPERSAMPLING, offset=0.25),
    _Family(axis=1, supersampling=HORIZONTAL_SUPERSAMPLING, offset=0.25),
)


@dataclass(frozen=True)
class _Extent:
    """Where the rays of a family run along their axis, and whether a plane stops an end."""

    near_m: float
    far_m: float
    near_capped: bool
    far_capped: bool


@dataclass(frozen=True)
class _Scan:
    """The loaded geometry: planes, and the bounding boxes of the other links by key."""

    planes: tuple[_Plane, ...]
    plane_keys: tuple[int, ...]
    link_keys: IntArray
    link_lower_m: FloatArray
    link_upper_m: FloatArray


@dataclass(frozen=True)
class _LinkSpans:
    """How far along one axis each link reaches: sorted keys, lowest and highest coordinate."""

    keys: IntArray
    lower_m: FloatArray
    upper_m: FloatArray

    def of(self, keys: IntArray) -> tuple[FloatArray, FloatArray]:
        """Lowest and highest coordinates of the given links (an unknown one spans nothing)."""
        lower = np.full(len(keys), np.inf)
        upper = np.full(len(keys), -np.inf)
        if len(self.keys):
            index = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
            known = self.keys[index] == keys
            lower[known] = self.lower_m[index[known]]
            upper[known] = self.upper_m[index[known]]
        return lower, upper


@dataclass(frozen=True)
class _HitFilter:
    """Hits to drop: on ignored bodies, and on links holding a plane when on the plane."""

    ignore_body_ids: tuple[int, ...]
    plane_keys: tuple[int, ...]
    planes: tuple[_Plane, ...]


@dataclass(frozen=True)
class _Hits:
    """Surfaces crossed by a batch of rays: the ray, the link key, a fraction or coordinate."""

    ray: IntArray
    key: IntArray
    coordinate_m: FloatArray


def occupancy_from_world(
    client: int,
    bounds_min_m: Sequence[float] | FloatArray,
    bounds_max_m: Sequence[float] | FloatArray,
    resolution_m: float = 0.05,
    ignore_body_ids: Collection[int] = (),
) -> OccupancyGrid:
    """Voxelise the collision geometry loaded in a PyBullet client (see module docstring).

    Args:
        client: PyBullet physics client id.
        bounds_min_m: lower corner of the mapped box, world frame.
        bounds_max_m: upper corner; the grid has ``ceil(extent / resolution_m)`` voxels per
            axis from ``bounds_min_m`` (it reaches past ``bounds_max_m`` when the extent is
            no whole number of voxels).
        resolution_m: voxel edge (m).
        ignore_body_ids: bodies left out (the vehicle).

    Returns:
        The grid; voxel (0, 0, 0) is centred half a voxel inside ``bounds_min_m``.

    Raises:
        ValueError: the bounds are not finite 3-vectors with min < max, or the
            resolution is not positive.
    """
    lower = np.asarray(bounds_min_m, dtype=float)
    upper = np.asarray(bounds_max_m, dtype=float)
    if lower.shape != (3,) or upper.shape != (3,) or not np.all(np.isfinite([lower, upper])):
        raise ValueError(f"bounds must be finite 3-vectors, got {bounds_min_m}, {bounds_max_m}")
    if not np.all(lower < upper):
        raise ValueError(f"bounds_min_m {lower.tolist()} must lie below bounds_max_m")
    if not (math.isfinite(resolution_m) and resolution_m > 0.0):
        raise ValueError(f"resolution_m must be positive and finite, got {resolution_m}")
    shape = np.maximum(np.ceil((upper - lower) / resolution_m - 1e-9).astype(np.int64), 1)
    grid_upper = lower + shape * resolution_m

    ignore = tuple(sorted(set(ignore_body_ids)))
    scan = _scan_bodies(client, set(ignore))
    planes = list(scan.planes)
    filters = _HitFilter(ignore, scan.plane_keys, scan.planes)
    body_lower = scan.link_lower_m.min(axis=0, initial=np.inf)
    body_upper = scan.link_upper_m.max(axis=0, initial=-np.inf)
    origin = lower + 0.5 * resolution_m
    occupied = _half_spaces(planes, origin, resolution_m, shape)
    mesh_inside = np.ones_like(occupied)
    for family in _FAMILIES:
        extent = _ray_extent(family.axis, lower, grid_upper, body_lower, body_upper, planes)
        spans = _LinkSpans(
            scan.link_keys, scan.link_lower_m[:, family.axis], scan.link_upper_m[:, family.axis]
        )
        view = _ray_family(client, family, lower, shape, resolution_m, extent, filters, spans)
        occupied |= view.solid
        mesh_inside &= view.mesh_inside
    return OccupancyGrid(origin, resolution_m, occupied | mesh_inside)


def _scan_bodies(client: int, ignore: set[int]) -> _Scan:
    """The planes, and the bounding box of every other link, of the bodies not ignored."""
    planes: list[_Plane] = []
    plane_keys: set[int] = set()
    boxes: dict[int, np.ndarray] = {}
    for index in range(p.getNumBodies(physicsClientId=client)):
        body = p.getBodyUniqueId(index, physicsClientId=client)
        if body in ignore:
            continue
        for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
            shapes = p.getCollisionShapeData(body, link, physicsClientId=client)
            if not shapes:
                continue
            key = body * _LINK_KEY_BASE + link + 1
            link_planes = [shape for shape in shapes if shape[2] == p.GEOM_PLANE]
            if link_planes:
                plane_keys.add(key)
                frame = _link_frame(client, body, link)
                planes += [_plane_in_world(frame, s[3], s[5], s[6]) for s in link_planes]
            aabb = np.array(p.getAABB(body, link, physicsClientId=client))
            if np.all(np.abs(aabb) < _FINITE_EXTENT_M):
                boxes[key] = aabb
    keys = np.array(sorted(boxes), dtype=np.int64)
    corners = np.array([boxes[key] for key in keys]).reshape(-1, 2, 3)
    return _Scan(tuple(planes), tuple(sorted(plane_keys)), keys, corners[:, 0], corners[:, 1])


Pose = tuple[Sequence[float], Sequence[float]]


def _link_frame(client: int, body: int, link: int) -> Pose:
    """World pose of a link's inertial frame (collision shapes are placed relative to it)."""
    if link < 0:
        position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
        return position, orientation
    state = p.getLinkState(body, link, physicsClientId=client)
    return state[0], state[1]


def _plane_in_world(
    frame: Pose,
    normal_local: Sequence[float],
    position_local: Sequence[float],
    orientation_local: Sequence[float],
) -> _Plane:
    """A plane shape (through its frame's origin, normal in that frame) in the world."""
    position, orientation = p.multiplyTransforms(
        frame[0], frame[1], position_local, orientation_local
    )
    rotation = np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    normal = rotation @ np.asarray(normal_local, dtype=float)
    return _Plane(np.array(position), normal / np.linalg.norm(normal))


def _half_spaces(
    planes: list[_Plane], origin_m: FloatArray, resolution_m: float, shape: IntArray
) -> np.ndarray:
    """Voxels whose centres lie on or below any of the planes."""
    occupied = np.zeros(tuple(int(size) for size in shape), dtype=bool)
    centres = [origin_m[axis] + resolution_m * np.arange(shape[axis]) for axis in range(3)]
    for plane in planes:
        height = (
            plane.normal[0] * (centres[0] - plane.point_m[0])[:, None, None]
            + plane.normal[1] * (centres[1] - plane.point_m[1])[None, :, None]
            + plane.normal[2] * (centres[2] - plane.point_m[2])[None, None, :]
        )
        occupied |= height <= SURFACE_TOLERANCE_M
    return occupied


def _ray_extent(
    axis: int,
    grid_lower_m: FloatArray,
    grid_upper_m: FloatArray,
    body_lower_m: FloatArray,
    body_upper_m: FloatArray,
    planes: list[_Plane],
) -> _Extent:
    """Where the rays along ``axis`` run: past every finite body, stopped at planes across them."""
    near_m = float(min(grid_lower_m[axis], body_lower_m[axis])) - RAY_MARGIN_M
    far_m = float(max(grid_upper_m[axis], body_upper_m[axis])) + RAY_MARGIN_M
    near_capped = far_capped = False
    for plane in planes:
        if abs(plane.normal[axis]) < 1.0 - _PARALLEL_TOLERANCE:
            continue
        if plane.normal[axis] > 0.0 and plane.point_m[axis] + CAP_OFFSET_M > near_m:
            near_m, near_capped = float(plane.point_m[axis]) + CAP_OFFSET_M, True
        elif plane.normal[axis] < 0.0 and plane.point_m[axis] - CAP_OFFSET_M < far_m:
            far_m, far_capped = float(plane.point_m[axis]) - CAP_OFFSET_M, True
    return _Extent(near_m, far_m, near_capped, far_capped)


@dataclass(frozen=True)
class _FamilyView:
    """What one family of rays sees, per voxel (x, y, z order).

    Attributes:
        solid: inside a convex shape, or holding a triangle-mesh crossing.
        mesh_inside: inside a triangle mesh by even-odd pairing along these rays.
    """

    solid: np.ndarray
    mesh_inside: np.ndarray


def _ray_family(
    client: int,
    family: _Family,
    lower_m: FloatArray,
    shape: IntArray,
    resolution_m: float,
    extent: _Extent,
    filters: _HitFilter,
    spans: _LinkSpans,
) -> _FamilyView:
    """What one family of rays sees (see module docstring)."""
    axis, supersampling = family.axis, family.supersampling
    cells = int(shape[axis])
    lattice_shape = tuple(int(shape[other]) * supersampling for other in family.across)
    solid = np.zeros((*lattice_shape, cells), dtype=bool)
    mesh_inside = np.zeros_like(solid)
    if extent.far_m <= extent.near_m:
        return _FamilyView(_pool(solid, family), _pool(mesh_inside, family))
    spacing_m = resolution_m / supersampling
    lattice = np.meshgrid(
        *(
            lower_m[other] + spacing_m * (np.arange(count) + family.offset)
            for other, count in zip(family.across, lattice_shape, strict=True)
        ),
        indexing="ij",
    )
    near = np.empty((lattice[0].size, 3))
    near[:, family.across[0]] = lattice[0].ravel()
    near[:, family.across[1]] = lattice[1].ravel()
    near[:, axis] = extent.near_m
    # A ray parallel to a plane, inside its half-space, can only find what that fills anyway.
    along = [plane for plane in filters.planes if abs(plane.normal[axis]) < _PARALLEL_TOLERANCE]
    cast = np.flatnonzero(~_in_any_half_space(near, along))
    near = near[cast]
    far = near.copy()
    far[:, axis] = extent.far_m
    length_m = extent.far_m - extent.near_m

    from_far = _all_hits(client, far, near, filters)
    from_near = _all_hits(client, near, far, filters)
    ends = _interval_ends(
        _Hits(from_far.ray, from_far.key, extent.far_m - from_far.coordinate_m * length_m),
        _Hits(from_near.ray, from_near.key, extent.near_m + from_near.coordinate_m * length_m),
        extent,
        spans,
    )
    lower_face_m = float(lower_m[axis])
    filled = _fill(
        ends.convex_upper, ends.convex_lower, len(cast), cells, lower_face_m, resolution_m
    )
    # Mesh surfaces themselves: a crossing fills the cell on its interval's side, an odd one
    # out the cells on both sides (one cell unless it lies on a cell face).
    tolerance = SURFACE_TOLERANCE_M
    for crossings, offsets in (
        (ends.crossing_upper, (-tolerance,)),
        (ends.crossing_lower, (tolerance,)),
        (ends.crossing_unpaired, (-tolerance, tolerance)),
    ):
        for offset in offsets:
            scaled = (crossings.coordinate_m + offset - lower_face_m) / resolution_m
            cell = np.floor(scaled).astype(np.int64)
            in_grid = (cell >= 0) & (cell < cells)
            filled[crossings.ray[in_grid], cell[in_grid]] = True
    solid.reshape(-1, cells)[cast] = filled
    if len(ends.mesh_upper.ray):
        mesh_inside.reshape(-1, cells)[cast] = _fill(
            ends.mesh_upper, ends.mesh_lower, len(cast), cells, lower_face_m, resolution_m
        )
    return _FamilyView(_pool(solid, family), _pool(mesh_inside, family))


def _fill(
    upper: _Ends, lower: _Ends, rays: int, cells: int, lower_face_m: float, resolution_m: float
) -> np.ndarray:
    """(rays, cells) bool: the cells that the intervals (given by their ends) overlap.

    An interval [b, t] fills cells floor(b') .. ceil(t') - 1, with b' and t' its ends in
    cells from the grid's lower face, shrunk by the tolerance: +1 at its first cell and -1
    past its last, summed along the ray. Ends need no pairing: each interval adds one of each.
    """
    scaled_upper = (upper.coordinate_m - SURFACE_TOLERANCE_M - lower_face_m) / resolution_m
    scaled_lower = (lower.coordinate_m + SURFACE_TOLERANCE_M - lower_face_m) / resolution_m
    stop = np.clip(np.ceil(scaled_upper), 0, cells).astype(np.int64)
    start = np.clip(np.floor(scaled_lower), 0, cells).astype(np.int64)
    size = rays * (cells + 1)
    change = np.bincount(lower.ray * (cells + 1) + start, minlength=size) - np.bincount(
        upper.ray * (cells + 1) + stop, minlength=size
    )
    depth = np.cumsum(change.reshape(rays, cells + 1)[:, :cells], axis=1)
    return np.asarray(depth > 0)


def _pool(solid: np.ndarray, family: _Family) -> np.ndarray:
    """Max-pool a family's supersampled rays into voxels, in (x, y, z) axis order."""
    s = family.supersampling
    first, second, cells = solid.shape
    pooled = np.asarray(solid.reshape(first // s, s, second // s, s, cells).any(axis=(1, 3)))
    return np.moveaxis(pooled, 2, family.axis)


def _in_any_half_space(points_m: FloatArray, planes: list[_Plane]) -> np.ndarray:
    """Whether each point lies on or below one of the planes."""
    inside = np.zeros(len(points_m), dtype=bool)
    for plane in planes:
        inside |= (points_m - plane.point_m) @ plane.normal <= SURFACE_TOLERANCE_M
    return inside


def _all_hits(client: int, starts_m: FloatArray, ends_m: FloatArray, filters: _HitFilter) -> _Hits:
    """Every surface each ray crosses (hit fractions in ``coordinate_m``), less the filtered."""
    rays: list[IntArray] = [np.zeros(0, np.int64)]
    keys: list[IntArray] = [np.zeros(0, np.int64)]
    fractions: list[FloatArray] = [np.zeros(0)]
    active = np.arange(len(starts_m))
    hit_number = 0
    while len(active):
        found = []
        for begin in range(0, len(active), RAY_BATCH_SIZE):
            batch = active[begin : begin + RAY_BATCH_SIZE]
            results = p.rayTestBatch(
                starts_m[batch],
                ends_m[batch],
                numThreads=0,
                reportHitNumber=hit_number,
                physicsClientId=client,
            )
            if len(results) != len(batch):
                raise RuntimeError(f"rayTestBatch answered {len(results)} of {len(batch)} rays")
            found.append(
                np.column_stack(
                    [
                        np.fromiter((r[field] for r in results), float, len(batch))
                        for field in range(3)
                    ]
                )
            )
        table = np.concatenate(found)
        hit = table[:, 0] >= 0
        active = active[hit]
        body = table[hit, 0].astype(np.int64)
        key = body * _LINK_KEY_BASE + table[hit, 1].astype(np.int64) + 1
        fraction = table[hit, 2]
        keep = ~np.isin(body, filters.ignore_body_ids)
        on_plane_link = np.isin(key, filters.plane_keys)
        if on_plane_link.any():
            position = starts_m[active] + fraction[:, None] * (ends_m[active] - starts_m[active])
            keep &= ~(on_plane_link & _on_any_plane(position, filters.planes))
        rays.append(active[keep])
        keys.append(key[keep])
        fractions.append(fraction[keep])
        hit_number += 1
    return _Hits(np.concatenate(rays), np.concatenate(keys), np.concatenate(fractions))


def _on_any_plane(points_m: FloatArray, planes: Sequence[_Plane]) -> np.ndarray:
    """Whether each point lies within ten surface tolerances of one of the planes."""
    on_plane = np.zeros(len(points_m), dtype=bool)
    for plane in planes:
        on_plane |= np.abs((points_m - plane.point_m) @ plane.normal) < 10 * SURFACE_TOLERANCE_M
    return on_plane


@dataclass(frozen=True)
class _Ends:
    """Points along rays (ends of solid intervals, or crossings): the ray, the coordinate."""

    ray: IntArray
    coordinate_m: FloatArray


_NO_ENDS = _Ends(np.zeros(0, np.int64), np.zeros(0))


@dataclass(frozen=True)
class _RayIntervals:
    """Solid intervals along the rays of a family, by their ends, and mesh crossings.

    Attributes:
        convex_upper, convex_lower: ends of the intervals inside convex shapes.
        mesh_upper, mesh_lower: ends of the even-odd intervals of triangle meshes
            (including ends at a capped end of the rays).
        crossing_upper, crossing_lower: the mesh crossings among those ends.
        crossing_unpaired: mesh crossings that end no interval (an odd one out).
    """

    convex_upper: _Ends
    convex_lower: _Ends
    mesh_upper: _Ends
    mesh_lower: _Ends
    crossing_upper: _Ends
    crossing_lower: _Ends
    crossing_unpaired: _Ends


def _interval_ends(
    from_far: _Hits, from_near: _Hits, extent: _Extent, spans: _LinkSpans
) -> _RayIntervals:
    """Upper and lower ends of the solid intervals along each ray (see module docstring).

    Args:
        from_far: crossings seen by the rays cast from the far end, coordinates along them.
        from_near: the same from the near end.
        extent: where the rays run, and which ends a plane stops.
        spans: how far the links reach along the rays: only a link reaching a capped end
            can hold a ray's start (a missing end); a grazing ray must not make it one.
    """
    side = np.concatenate([np.zeros(len(from_far.ray), int), np.ones(len(from_near.ray), int)])
    ray = np.concatenate([from_far.ray, from_near.ray])
    key = np.concatenate([from_far.key, from_near.key])
    coordinate = np.concatenate([from_far.coordinate_m, from_near.coordinate_m])
    if len(ray) == 0:
        return _RayIntervals(*[_NO_ENDS] * 7)
    key_values, key_index = np.unique(key, return_inverse=True)
    group_codes, group = np.unique(ray * len(key_values) + key_index.ravel(), return_inverse=True)
    group = group.ravel()
    group_ray = group_codes // len(key_values)
    groups = len(group_codes)
    group_lower_m, group_upper_m = spans.of(key_values[group_codes % len(key_values)])
    holds_near = extent.near_capped & (group_lower_m <= extent.near_m)
    holds_far = extent.far_capped & (group_upper_m >= extent.far_m)

    # Drop repeats: a crossing of one group seen twice from the same end.
    order = np.lexsort((coordinate, side, group))
    side, group, coordinate = side[order], group[order], coordinate[order]
    repeat = np.zeros(len(side), dtype=bool)
    repeat[1:] = (
        (group[1:] == group[:-1])
        & (side[1:] == side[:-1])
        & (np.diff(coordinate) < SURFACE_TOLERANCE_M)
    )
    side, group, coordinate = side[~repeat], group[~repeat], coordinate[~repeat]

    # A group is a triangle mesh when every crossing is seen from both ends.
    order = np.lexsort((side, coordinate, group))
    side, group, coordinate = side[order], group[order], coordinate[order]
    pair = (
        (group[1:] == group[:-1])
        & (side[1:] != side[:-1])
        & (np.diff(coordinate) < SURFACE_TOLERANCE_M)
    )
    matched = np.bincount(group[:-1][pair], minlength=groups)
    far_count = np.bincount(group[side == 0], minlength=groups)
    near_count = np.bincount(group[side == 1], minlength=groups)
    mesh = (far_count == near_count) & (matched == far_count)

    # Convex groups: entries from the far end are upper ends, from the near end lower ends;
    # entries missing because the ray started inside (at a plane) are the ray's ends.
    ray_of = group_ray[group]
    excess = far_count - near_count
    starts_inside_near = (excess > 0) & holds_near
    starts_inside_far = (excess < 0) & holds_far
    convex = ~mesh & ((excess == 0) | starts_inside_near | starts_inside_far)
    upper = convex[group] & (side == 0)
    lower = convex[group] & (side == 1)
    missing_lower = np.repeat(group_ray, np.where(convex & starts_inside_near, excess, 0))
    missing_upper = np.repeat(group_ray, np.where(convex & starts_inside_far, -excess, 0))
    convex_upper = _join(
        _Ends(ray_of[upper], coordinate[upper]),
        _Ends(missing_upper, np.full(len(missing_upper), extent.far_m)),
    )
    convex_lower = _join(
        _Ends(ray_of[lower], coordinate[lower]),
        _Ends(missing_lower, np.full(len(missing_lower), extent.near_m)),
    )

    # Mesh groups: crossings (as seen from the far end) pair up from the far end; an odd
    # one out pairs with a capped end of the ray, else it is dropped.
    crossing = np.flatnonzero(mesh[group] & (side == 0))[::-1]
    crossing = crossing[np.argsort(group[crossing], kind="stable")]  # far to near per group
    crossing_group = group[crossing]
    rank = np.arange(len(crossing)) - np.searchsorted(crossing_group, crossing_group)
    count = far_count[crossing_group]
    odd_groups = mesh & (far_count % 2 == 1)
    from_far_end = odd_groups & holds_far  # the ray starts inside: its far end is an upper end
    from_near_end = odd_groups & ~holds_far & holds_near
    rank = rank + from_far_end[crossing_group]
    used = (rank < count - odd_groups[crossing_group]) | (from_far_end | from_near_end)[
        crossing_group
    ]
    extra_upper = _Ends(group_ray[from_far_end], np.full(int(from_far_end.sum()), extent.far_m))
    extra_lower = _Ends(group_ray[from_near_end], np.full(int(from_near_end.sum()), extent.near_m))
    mesh_upper = crossing[used & (rank % 2 == 0)]
    mesh_lower = crossing[used & (rank % 2 == 1)]
    unpaired = crossing[~used]
    crossing_upper = _Ends(ray_of[mesh_upper], coordinate[mesh_upper])
    crossing_lower = _Ends(ray_of[mesh_lower], coordinate[mesh_lower])
    return _RayIntervals(
        convex_upper=convex_upper,
        convex_lower=convex_lower,
        mesh_upper=_join(crossing_upper, extra_upper),
        mesh_lower=_join(crossing_lower, extra_lower),
        crossing_upper=crossing_upper,
        crossing_lower=crossing_lower,
        crossing_unpaired=_Ends(ray_of[unpaired], coordinate[unpaired]),
    )


def _join(first: _Ends, second: _Ends) -> _Ends:
    """Both sets of points."""
    return _Ends(
        np.concatenate([first.ray, second.ray]),
        np.concatenate([first.coordinate_m, second.coordinate_m]),
    )
