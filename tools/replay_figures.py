"""Figures and video of a flight log (``tools.replay --plots`` and ``--video``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import itertools

import matplotlib.pyplot as plt
import numpy as np

from flight.frames import quat_to_matrix
from flightlog.messages import BODY_FRAME, CAMERA_FRAME, decode_image, stamp_key
from flightlog.reader import FlightLog
from flightlog.summary import navigation_span_s, poses, positions

VIDEO_SIDE_PX = 384
PATH_COLOUR = "tab:blue"
PLAN_COLOUR = "tab:orange"


def write_plots(log: FlightLog, out_dir: Path) -> list[Path]:
    """The PNG figures: path, setpoints against actual, battery, loop latency."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = {
        "path.png": _path_figure,
        "setpoints.png": _setpoint_figure,
        "battery.png": _battery_figure,
        "latency.png": _latency_figure,
    }
    written = []
    for name, draw in figures.items():
        figure = draw(log)
        figure.savefig(out_dir / name, dpi=100)
        plt.close(figure)
        written.append(out_dir / name)
    return written


def _path_figure(log: FlightLog) -> plt.Figure:
    figure = plt.figure(figsize=(8, 7))
    axes = figure.add_subplot(projection="3d")
    for row in log.messages("/scene"):
        for entity in row.data["entities"]:
            for cube in entity["cubes"]:
                _draw_box(axes, cube)
    for index, row in enumerate(log.messages("/plan")):
        path = np.asarray(row.data["path_m"])
        axes.plot(*path.T, color=PLAN_COLOUR, lw=1, label="plans" if index == 0 else None)
    _, points = positions(log)
    if len(points):
        axes.plot(*points.T, color=PATH_COLOUR, lw=2, label="flown")
        axes.scatter(*points[0], color="green", s=30, label="start")
        low, high = points.min(axis=0) - 1.0, points.max(axis=0) + 1.0
        axes.set(xlim=(low[0], high[0]), ylim=(low[1], high[1]), zlim=(0, max(high[2], 1)))
    axes.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="Path against plans")
    axes.legend(loc="upper left")
    return figure


def _draw_box(axes: plt.Axes, cube: dict) -> None:
    centre = np.array([cube["pose"]["position"][k] for k in "xyz"])
    size = np.array([cube["size"][k] for k in "xyz"])
    q = cube["pose"]["orientation"]
    rotation = quat_to_matrix(np.array([q["x"], q["y"], q["z"], q["w"]]))
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / 2
    points = centre + (corners * size) @ rotation.T
    for i in range(8):
        for j in range(i + 1, 8):
            if bin(i ^ j).count("1") == 1:  # corners one axis apart share an edge
                axes.plot(*points[[i, j]].T, color="grey", lw=0.5, alpha=0.5)


def _setpoint_figure(log: FlightLog) -> plt.Figure:
    figure, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    origin_s, _ = navigation_span_s(log)
    setpoints = log.messages("/setpoint")
    setpoint_t = np.array([row.t_s for row in setpoints]) - origin_s
    setpoint_p = np.array([row.data["position_m"] for row in setpoints]).reshape(-1, 3)
    times, points = positions(log)
    for axis, name in enumerate("xyz"):
        axes[axis].plot(setpoint_t, setpoint_p[:, axis], label="setpoint", color=PLAN_COLOUR)
        axes[axis].plot(times - origin_s, points[:, axis], label="actual", color=PATH_COLOUR)
        axes[axis].set_ylabel(f"{name} (m)")
        axes[axis].grid(alpha=0.3)
    axes[0].legend()
    axes[-1].set_xlabel("time since navigation started (s)")
    return figure


def _battery_figure(log: FlightLog) -> plt.Figure:
    figure, axes = plt.subplots(figsize=(8, 4))
    rows = log.messages("/telemetry")
    origin_s, _ = navigation_span_s(log)
    if rows:
        axes.plot([row.t_s - origin_s for row in rows], [row.data["battery_v"] for row in rows])
    else:
        axes.text(0.5, 0.5, "no telemetry in this log", ha="center", transform=axes.transAxes)
    axes.set(xlabel="time (s)", ylabel="battery (V)", title="Battery")
    axes.grid(alpha=0.3)
    return figure


def _latency_figure(log: FlightLog) -> plt.Figure:
    figure, (gaps, policy) = plt.subplots(1, 2, figsize=(10, 4))
    stamps = np.array([row.t_s for row in log.messages("/setpoint")])
    if len(stamps) > 1:
        gaps.hist(np.diff(stamps) * 1e3, bins=40)
    gaps.set(xlabel="interval between setpoints (ms)", ylabel="count", title="Setpoint stream")
    latencies = [row.data["latency_ms"] for row in log.messages("/policy")]
    if latencies:
        policy.hist(latencies, bins=20, color=PLAN_COLOUR)
    policy.set(xlabel="policy latency (ms)", title="Policy")
    figure.tight_layout()
    return figure


def write_video(log: FlightLog, path: Path) -> int:
    """The camera stream as MP4, with the target waypoint and the plan drawn in; frames."""
    images = log.messages("/camera/image")
    if not images:
        raise ValueError(f"{log.path} holds no camera images")
    calibration = log.messages("/camera/calibration")
    intrinsics = np.array(calibration[0].data["K"]).reshape(3, 3) if calibration else None
    mount = _camera_mount(log)
    steps = {stamp_key(row.data): row.data for row in log.messages("/policy")}
    plans = {stamp_key(row.data): row.data for row in log.messages("/plan")}
    times, points, quats = poses(log)
    span_s = images[-1].t_s - images[0].t_s
    fps = max(1.0, (len(images) - 1) / span_s) if span_s > 0 else 1.0
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (VIDEO_SIDE_PX, VIDEO_SIDE_PX)
    )
    if not writer.isOpened():
        raise ValueError(f"OpenCV cannot write an MP4 video to {path}")
    try:
        for row in images:
            rgb = decode_image(row.data)
            scale = VIDEO_SIDE_PX / rgb.shape[1]
            frame = cv2.resize(rgb[..., ::-1], (VIDEO_SIDE_PX, VIDEO_SIDE_PX))
            key = stamp_key(row.data)
            if intrinsics is not None and mount is not None and len(times):
                index = int(np.clip(np.searchsorted(times, row.t_s), 0, len(times) - 1))
                world_to_camera = _world_to_camera(points[index], quats[index], mount)
                if key in plans:
                    pixels = _project(np.asarray(plans[key]["path_m"]), world_to_camera, intrinsics)
                    for a, b in itertools.pairwise(pixels):
                        if np.isfinite(a).all() and np.isfinite(b).all():
                            cv2.line(frame, _px(a, scale), _px(b, scale), (0, 165, 255), 2)
                if key in steps:
                    target = np.asarray(steps[key]["target_world"][:3])[None]
                    (pixel,) = _project(target, world_to_camera, intrinsics)
                    if np.isfinite(pixel).all():
                        cv2.circle(frame, _px(pixel, scale), 8, (0, 0, 255), 2)
            cv2.putText(
                frame, f"t = {row.t_s - images[0].t_s:5.2f} s", (8, 20),
                cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1,
            )  # fmt: skip
            writer.write(frame)
    finally:
        writer.release()
    return len(images)


def _camera_mount(log: FlightLog) -> np.ndarray | None:
    """The camera's pose in the body (4x4), from the static transform on ``/tf``."""
    for row in log.messages("/tf"):
        data = row.data
        if data["parent_frame_id"] == BODY_FRAME and data["child_frame_id"] == CAMERA_FRAME:
            return _matrix(
                np.array([data["translation"][k] for k in "xyz"]),
                np.array([data["rotation"][k] for k in "xyzw"]),
            )
    return None


def _matrix(position: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, :3] = quat_to_matrix(quat_xyzw)
    transform[:3, 3] = position
    return transform


def _world_to_camera(position: np.ndarray, quat_xyzw: np.ndarray, mount: np.ndarray) -> np.ndarray:
    return np.linalg.inv(_matrix(position, quat_xyzw) @ mount)


def _project(points: np.ndarray, world_to_camera: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of world points; NaN for points behind the camera."""
    camera = points @ world_to_camera[:3, :3].T + world_to_camera[:3, 3]
    pixels = np.full((len(points), 2), np.nan)
    ahead = camera[:, 2] > 0.05
    projected = camera[ahead] @ intrinsics.T
    pixels[ahead] = projected[:, :2] / projected[:, 2:]
    return pixels


def _px(pixel: np.ndarray, scale: float) -> tuple[int, int]:
    return round(float(pixel[0]) * scale), round(float(pixel[1]) * scale)
