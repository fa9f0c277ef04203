"""What a simulated flight adds to its flight log: the scene and the ground truth."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from flight.camera_config import CameraConfig
from flight.loop import EpisodeCheck
from flight.types import VehicleState
from flightlog.messages import Message, box_edges, cube, cylinder, line_strip
from flightlog.provenance import git_revision
from flightlog.recorder import FlightRecorder
from sim.scene import Box, Scene, Vec3
from sim.world import SimWorld

BOUNDS_RGBA = (0.2, 0.8, 0.2, 1.0)
MODEL_RGBA = (0.7, 0.7, 0.75, 0.6)  # a model's parts, seen through


def scene_entities(
    scene: Scene, model_boxes_m: Sequence[tuple[Vec3, Vec3]] = ()
) -> dict[str, dict[str, list[Message]]]:
    """The scene's solids as cubes and cylinders, its models' parts as their bounding
    boxes (``model_boxes_m``: lower and upper corners), and its flyable interior as a wire
    box."""
    cubes = [
        cube(
            tuple((lo + hi) / 2 for lo, hi in zip(low, high, strict=True)),
            tuple(hi - lo for lo, hi in zip(low, high, strict=True)),
            0.0,
            MODEL_RGBA,
        )
        for low, high in model_boxes_m
    ]
    cylinders = []
    for solid in scene.obstacles():
        rgba = solid.color_rgba
        if isinstance(solid, Box):
            cubes.append(cube(solid.center_m, solid.size_m, math.radians(solid.yaw_deg), rgba))
        else:
            cylinders.append(cylinder(solid.center_m, 2 * solid.radius_m, solid.height_m, rgba))
    low, high = scene.interior_bounds()
    return {
        "obstacles": {"cubes": cubes, "cylinders": cylinders},
        "bounds": {"lines": [line_strip(box_edges(low, high), BOUNDS_RGBA)]},
    }


def start_flight_log(
    path: Path, world: SimWorld, camera: CameraConfig, metadata: dict[str, Any]
) -> tuple[FlightRecorder, EpisodeCheck]:
    """A recorder for a flight in ``world``, with the camera and the scene written, and
    the episode check that records the ground truth at every tick."""
    now_s = world.clock.now_s()
    recorder = FlightRecorder(path, {"git_revision": git_revision(), **metadata}, now_s)
    recorder.camera(now_s, camera)
    recorder.scene(now_s, scene_entities(world.scene, world.model_boxes_m()))

    def record_truth(now_s: float, _: VehicleState) -> None:
        truth = world.pose_source.latest()
        recorder.pose("/sim/pose", now_s, truth.position_m, truth.quat_xyzw)

    return recorder, record_truth
