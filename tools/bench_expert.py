"""Benchmark of the expert: its goal fields and its per-decision cost in the novel scene.

Also what one process saves by keeping a scene's maps and a goal field's A* heuristic:
the expert's set-up in each training scene the first time and again, and the A* search
on a goal field the first time and again (same start and goal).
"""

from __future__ import annotations

import statistics
import time

from flight.sim_profile import load_sim_profile
from flight.types import Observation, Waypoint
from planning.astar import astar
from planning.expert import ExpertPolicy
from planning.fields import geodesic_distance
from planning.slope_paths import slope_limited_paths
from sim.episode_runner import run_episode
from sim.episode_sampler import draw_episodes
from sim.policies import make_sim_policy
from sim.scene_files import load_scene, scene_names

EPISODES = 3


class _TimedExpert:
    """The expert, with the wall time and candidate count of each decision recorded."""

    def __init__(self, expert: ExpertPolicy) -> None:
        self._expert = expert
        self.name = expert.name
        self.needs_image = expert.needs_image
        self.decision_ms: list[float] = []
        self.candidates: list[int] = []

    def propose(self, observation: Observation) -> Waypoint:
        start_ns = time.perf_counter_ns()
        waypoint = self._expert.propose(observation)
        self.decision_ms.append((time.perf_counter_ns() - start_ns) / 1e6)
        scores = self._expert.last_scores
        self.candidates.append(0 if scores is None else len(scores.total))
        return waypoint


def run() -> dict[str, float]:
    """``fmm_field_s``, ``slope_paths_s`` (the first goal's, which builds the scene's step
    graph, too), ``expert_decision_ms`` and ``candidates`` (medians), the set-up and A*
    figures first and again, and their ratios."""
    profile = load_sim_profile()
    setup_first_s: list[float] = []
    setup_again_s: list[float] = []
    for train_name in scene_names("train"):
        train_scene = load_scene(train_name)
        for times in (setup_first_s, setup_again_s):
            start_s = time.perf_counter()
            make_sim_policy("expert", profile, train_scene)
            times.append(time.perf_counter() - start_s)
    (name,) = scene_names("novel")
    scene = load_scene(name)
    episodes = draw_episodes(profile, [name], EPISODES, seed=0)
    expert = make_sim_policy("expert", profile, scene)
    if not isinstance(expert, ExpertPolicy):
        raise TypeError("the expert policy is not an ExpertPolicy")
    grid = expert.maps.planning_grid
    slope_deg = profile.navigation.view_cone.vertical_fov_deg / 2.0  # as high as a waypoint may lie
    field_s: list[float] = []
    slope_s: list[float] = []
    astar_first_ms: list[float] = []
    astar_again_ms: list[float] = []
    for episode in episodes:
        start_s = time.perf_counter()
        field = geodesic_distance(grid, episode.goal_m)
        field_s.append(time.perf_counter() - start_s)
        start_s = time.perf_counter()
        slope_limited_paths(grid, episode.goal_m, slope_deg)
        slope_s.append(time.perf_counter() - start_s)
        for times in (astar_first_ms, astar_again_ms):
            start_ns = time.perf_counter_ns()
            astar(grid, episode.start_m, episode.goal_m, field)
            times.append((time.perf_counter_ns() - start_ns) / 1e6)
    timed = _TimedExpert(expert)
    for episode in episodes:
        run_episode(profile, scene, episode.start_m, episode.goal_m, timed, episode.start_yaw_rad)
    setup_first, setup_again = statistics.median(setup_first_s), statistics.median(setup_again_s)
    astar_first, astar_again = statistics.median(astar_first_ms), statistics.median(astar_again_ms)
    return {
        "fmm_field_s": statistics.median(field_s),
        "slope_paths_first_s": slope_s[0],
        "slope_paths_s": statistics.median(slope_s),
        "slope_paths_over_fmm": statistics.median(slope_s) / statistics.median(field_s),
        "expert_decision_ms": statistics.median(timed.decision_ms),
        "candidates": float(statistics.median(timed.candidates)),
        "decisions": float(len(timed.decision_ms)),
        "expert_setup_first_s": setup_first,
        "expert_setup_again_s": setup_again,
        "expert_setup_speedup": setup_first / setup_again,
        "astar_first_ms": astar_first,
        "astar_again_ms": astar_again,
        "astar_speedup": astar_first / astar_again,
    }
