"""The expert's settings (``expert:`` in the simulated-flight profile), apart from the
expert itself so that reading a profile loads no planner."""

from __future__ import annotations

from dataclasses import dataclass

PATH_METHODS = ("descent", "astar")


@dataclass(frozen=True)
class ExpertConfig:
    """Settings of the expert.

    Attributes:
        obstacle_weight: l1, weight of ``J_obs``.
        progress_weight: l2, weight of ``J_dist``.
        heading_weight: l3, weight of ``J_angle``.
        cutoff_m: d_cutoff, clearance below which ``J_obs`` grows.
        min_clearance_m: clearance below which a candidate is infeasible.
        preferred_clearance_m: clearance the winner keeps where a roomy candidate makes
            at least half the best feasible progress (None: no preference).
        lookahead_m: arc lengths along the A* path where candidates are centred.
        samples_per_anchor: random candidates drawn around each anchor.
        sample_spread_m: standard deviation of those draws per axis.
        trajectory_samples: points per candidate trajectory at which costs are taken.
        max_path_slope_deg: steepest climb or descent of the path the expert follows and
            measures progress along (None: the isotropic geodesic field).
        field_coarsening: the geodesic field is marched on a grid this many times
            coarser than the planning grid (:func:`planning.fields.coarse_geodesic_distance`;
            1: on the planning grid itself).
        path_method: how the path ahead is found: ``descent`` follows the geodesic
            field's steepest descent for the longest lookahead (:func:`descent_path`),
            ``astar`` searches the planning grid (:func:`planning.astar.astar`).
    """

    obstacle_weight: float = 1.0
    progress_weight: float = 1.0
    heading_weight: float = 0.2
    cutoff_m: float = 0.4
    min_clearance_m: float = 0.15
    preferred_clearance_m: float | None = None
    lookahead_m: tuple[float, ...] = (0.5, 0.9, 1.3)
    samples_per_anchor: int = 48
    sample_spread_m: float = 0.25
    trajectory_samples: int = 16
    max_path_slope_deg: float | None = None
    field_coarsening: int = 2
    path_method: str = "descent"

    def __post_init__(self) -> None:
        if not self.lookahead_m or min(self.lookahead_m) <= 0:
            raise ValueError("lookahead_m must list positive arc lengths")
        if self.samples_per_anchor < 0 or self.trajectory_samples < 2:
            raise ValueError("samples_per_anchor must be >= 0 and trajectory_samples >= 2")
        if self.cutoff_m <= 0 or self.sample_spread_m < 0:
            raise ValueError("cutoff_m must be positive and sample_spread_m non-negative")
        preferred = self.preferred_clearance_m
        if preferred is not None and preferred <= self.min_clearance_m:
            raise ValueError("preferred_clearance_m must be above min_clearance_m")
        slope = self.max_path_slope_deg
        if slope is not None and not 0.0 < slope < 90.0:
            raise ValueError(f"max_path_slope_deg must lie in (0, 90), got {slope}")
        if self.field_coarsening < 1:
            raise ValueError(f"field_coarsening must be at least 1, got {self.field_coarsening}")
        if self.path_method not in PATH_METHODS:
            raise ValueError(
                f"path_method must be one of {', '.join(PATH_METHODS)}, got {self.path_method!r}"
            )
