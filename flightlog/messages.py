"""The flight log's messages, built from the stack's types (JSON-ready dicts).

Every builder takes the message time as integer nanoseconds (``stamp_ns``) and returns a
dict that validates against its schema in :mod:`flightlog.schemas`.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from flight.camera_config import CameraConfig
from flight.frames import matrix_to_quat, pitch_matrix, yaw_to_quat
from flight.pacing import TimingReport
from flight.types import FullStateSetpoint, Observation, Waypoint
from planning.polynomial import PiecewisePolynomial

Message = dict[str, Any]
Vector = Sequence[float] | np.ndarray

WORLD_FRAME = "world"
BODY_FRAME = "base_link"
CAMERA_FRAME = "camera"
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}
PLAN_PATH_SAMPLES = 20
# The camera's optical frame (x right, y down, z forward) in the body frame (x forward,
# y left, z up) when the camera is not pitched: columns are the optical axes.
_OPTICAL_IN_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def time_message(stamp_ns: int) -> Message:
    """A Foxglove time ``{"sec", "nsec"}``."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def stamp_key(message: Message) -> tuple[int, int]:
    """A message's ``timestamp`` as ``(sec, nsec)``: exact, to pair messages of one instant."""
    stamp = message["timestamp"]
    return int(stamp["sec"]), int(stamp["nsec"])


def _xyz(values: Vector) -> Message:
    x, y, z = (float(v) for v in values)
    return {"x": x, "y": y, "z": z}


def _quat(xyzw: Vector) -> Message:
    x, y, z, w = (float(v) for v in xyzw)
    return {"x": x, "y": y, "z": z, "w": w}


def _pose(position: Vector, quat_xyzw: Vector) -> Message:
    return {"position": _xyz(position), "orientation": _quat(quat_xyzw)}


def _color(rgba: Vector) -> Message:
    r, g, b, a = (float(v) for v in rgba)
    return {"r": r, "g": g, "b": b, "a": a}


def _floats(values: Vector) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float).ravel()]


IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)


def pose_in_frame(
    stamp_ns: int, position: Vector, quat_xyzw: Vector, frame: str = WORLD_FRAME
) -> Message:
    """``foxglove.PoseInFrame``."""
    return {
        "timestamp": time_message(stamp_ns),
        "frame_id": frame,
        "pose": _pose(position, quat_xyzw),
    }


def frame_transform(
    stamp_ns: int,
    parent: str,
    child: str,
    translation: Vector,
    quat_xyzw: Vector,
) -> Message:
    """``foxglove.FrameTransform``: ``child``'s origin and orientation in ``parent``."""
    return {
        "timestamp": time_message(stamp_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": _xyz(translation),
        "rotation": _quat(quat_xyzw),
    }


def camera_mount(stamp_ns: int, camera: CameraConfig) -> Message:
    """The static transform from the body to the camera's optical frame."""
    rotation = pitch_matrix(camera.pitch_deg) @ _OPTICAL_IN_BODY
    return frame_transform(
        stamp_ns, BODY_FRAME, CAMERA_FRAME, camera.offset_m, matrix_to_quat(rotation)
    )


def calibration(stamp_ns: int, camera: CameraConfig) -> Message:
    """``foxglove.CameraCalibration`` of the pinhole camera (no distortion)."""
    width, height = camera.width_px, camera.height_px
    focal = camera.focal_px
    cx, cy = 0.5 * width, 0.5 * height
    return {
        "timestamp": time_message(stamp_ns),
        "frame_id": CAMERA_FRAME,
        "width": width,
        "height": height,
        "distortion_model": "plumb_bob",
        "D": [0.0] * 5,
        "K": [focal, 0.0, cx, 0.0, focal, cy, 0.0, 0.0, 1.0],
        "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "P": [focal, 0.0, cx, 0.0, 0.0, focal, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }


def compressed_image(stamp_ns: int, rgb: np.ndarray, image_format: str) -> Message:
    """``foxglove.CompressedImage`` of an RGB array, as ``jpeg`` or ``png`` (lossless)."""
    if image_format not in ("jpeg", "png"):
        raise ValueError(f"image format must be jpeg or png, got {image_format!r}")
    ok, encoded = cv2.imencode(
        ".jpg" if image_format == "jpeg" else ".png", np.ascontiguousarray(rgb[..., ::-1])
    )
    if not ok:
        raise ValueError(f"OpenCV could not encode a {rgb.shape} image as {image_format}")
    return {
        "timestamp": time_message(stamp_ns),
        "frame_id": CAMERA_FRAME,
        "data": base64.b64encode(encoded.tobytes()).decode("ascii"),
        "format": image_format,
    }


def decode_image(message: Message) -> np.ndarray:
    """The RGB array of a ``foxglove.CompressedImage`` message."""
    data = np.frombuffer(base64.b64decode(message["data"]), dtype=np.uint8)
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"the {message['format']} image does not decode")
    return bgr[..., ::-1].copy()


def _waypoint(waypoint: Waypoint) -> Message:
    return {"position_m": _floats(waypoint.position_m), "yaw_rad": float(waypoint.yaw_rad)}


def policy_step(
    stamp_ns: int,
    policy: str,
    observation: Observation,
    proposed: Waypoint,
    clipped: Waypoint,
    turn_in_place: bool,
    target_world: np.ndarray,
    latency_ms: float,
) -> Message:
    """``cfnav.PolicyStep``: one decision's inputs and waypoints."""
    return {
        "timestamp": time_message(stamp_ns),
        "policy": policy,
        "goal_heading_m": _floats(observation.goal_heading_m),
        "velocity_heading_mps": _floats(observation.velocity_heading_mps),
        "yaw_rate_radps": float(observation.yaw_rate_radps),
        "proposed": _waypoint(proposed),
        "clipped": _waypoint(clipped),
        "turn_in_place": bool(turn_in_place),
        "target_world": _floats(target_world),
        "latency_ms": float(latency_ms),
    }


def plan_path(plan: PiecewisePolynomial) -> tuple[np.ndarray, np.ndarray]:
    """Times (N,) and positions (N, 3) of a plan at ``PLAN_PATH_SAMPLES`` times."""
    times = np.linspace(0.0, plan.duration_s, PLAN_PATH_SAMPLES)
    return times, np.array([plan.evaluate(float(t))[:3] for t in times])


def plan_message(stamp_ns: int, plan: PiecewisePolynomial) -> Message:
    """``cfnav.Plan``: the pieces and the path sampled at ``PLAN_PATH_SAMPLES`` times."""
    times, path = plan_path(plan)
    return {
        "timestamp": time_message(stamp_ns),
        "durations_s": [piece.duration_s for piece in plan.pieces],
        "coefficients": [piece.coeffs.tolist() for piece in plan.pieces],
        "path_t_s": _floats(times),
        "path_m": [_floats(point) for point in path],
    }


def setpoint_message(stamp_ns: int, setpoint: FullStateSetpoint) -> Message:
    """``cfnav.Setpoint``."""
    return {
        "timestamp": time_message(stamp_ns),
        "position_m": _floats(setpoint.position_m),
        "velocity_mps": _floats(setpoint.velocity_mps),
        "acceleration_mps2": _floats(setpoint.acceleration_mps2),
        "quat_xyzw": _floats(setpoint.quat_xyzw),
        "body_rates_radps": _floats(setpoint.body_rates_radps),
    }


def log_message(stamp_ns: int, level: str, kind: str, detail: str) -> Message:
    """``foxglove.Log`` of an event: ``name`` is its kind, ``message`` the detail."""
    if level not in LOG_LEVELS:
        raise ValueError(f"log level must be one of {', '.join(LOG_LEVELS)}, got {level!r}")
    return {
        "timestamp": time_message(stamp_ns),
        "level": LOG_LEVELS[level],
        "message": detail,
        "name": kind,
        "file": "",
        "line": 0,
    }


def _entity(stamp_ns: int, entity_id: str, **primitives: list[Message]) -> Message:
    entity: Message = {
        "timestamp": time_message(stamp_ns),
        "frame_id": WORLD_FRAME,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts"):
        entity[kind] = primitives.get(kind, [])
    entity["models"] = []
    return entity


def stamped(stamp_ns: int, fields: Message) -> Message:
    """``fields`` with a ``timestamp`` first (the stack's own message types)."""
    return {"timestamp": time_message(stamp_ns), **fields}


def timing_message(stamp_ns: int, report: TimingReport, window_s: float) -> Message:
    """``cfnav.LoopTiming`` of a window's timing report."""
    return {
        "timestamp": time_message(stamp_ns),
        "window_s": float(window_s),
        "ticks": report.ticks,
        "gap_max_ms": report.gap_max_ms,
        "overruns": report.overruns,
        "stage_ms": [
            {"stage": stage, "median": median, "max": report.stage_max_ms[stage]}
            for stage, median in report.stage_median_ms.items()
        ],
    }


def cube(center: Vector, size: Vector, yaw_rad: float, rgba: Vector) -> Message:
    """A ``CubePrimitive`` turned by ``yaw_rad`` about z."""
    return {"pose": _pose(center, yaw_to_quat(yaw_rad)), "size": _xyz(size), "color": _color(rgba)}


def sphere(center: Vector, diameter_m: float, rgba: Vector) -> Message:
    """A ``SpherePrimitive``."""
    return {
        "pose": _pose(center, IDENTITY_QUAT),
        "size": _xyz((diameter_m, diameter_m, diameter_m)),
        "color": _color(rgba),
    }


def cylinder(center: Vector, diameter_m: float, height_m: float, rgba: Vector) -> Message:
    """A vertical ``CylinderPrimitive``."""
    return {
        "pose": _pose(center, IDENTITY_QUAT),
        "size": _xyz((diameter_m, diameter_m, height_m)),
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": _color(rgba),
    }


def line_strip(points: np.ndarray, rgba: Vector, thickness_m: float = 0.02) -> Message:
    """A ``LinePrimitive`` through ``points`` (N, 3)."""
    return {
        "type": 0,
        "pose": _pose((0.0, 0.0, 0.0), IDENTITY_QUAT),
        "thickness": thickness_m,
        "scale_invariant": False,
        "points": [_xyz(point) for point in np.asarray(points, dtype=float)],
        "color": _color(rgba),
        "colors": [],
        "indices": [],
    }


def scene_update(stamp_ns: int, entities: dict[str, dict[str, list[Message]]]) -> Message:
    """``foxglove.SceneUpdate`` adding (or replacing) ``entities``: id -> primitives."""
    return {
        "deletions": [],
        "entities": [
            _entity(stamp_ns, entity_id, **primitives) for entity_id, primitives in entities.items()
        ],
    }


def plan_scene(stamp_ns: int, plan: PiecewisePolynomial, target: np.ndarray) -> Message:
    """``foxglove.SceneUpdate`` of a plan's path and its target, for the 3D panel."""
    _, path = plan_path(plan)
    return scene_update(
        stamp_ns,
        {
            "plan": {"lines": [line_strip(path, (0.1, 0.6, 1.0, 1.0))]},
            "waypoint": {"spheres": [sphere(target[:3], 0.08, (1.0, 0.5, 0.0, 1.0))]},
        },
    )


def box_edges(low: Vector, high: Vector) -> np.ndarray:
    """The 12 edges of an axis-aligned box as one line strip's points (16, 3)."""
    (x0, y0, z0), (x1, y1, z1) = low, high
    return np.array(
        [
            [x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, y0, z0],
            [x0, y0, z1], [x1, y0, z1], [x1, y0, z0], [x1, y0, z1], [x1, y1, z1],
            [x1, y1, z0], [x1, y1, z1], [x0, y1, z1], [x0, y1, z0], [x0, y1, z1],
            [x0, y0, z1],
        ]
    )  # fmt: skip
