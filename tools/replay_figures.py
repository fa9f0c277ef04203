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
from flightlog.summary import goal_m, navigation_span_s, poses, positions

VIDEO_SIDE_PX = 384
PATH_COLOUR = "tab:blue"
PLAN_COLOUR = "tab:orange"
BAND_MARGIN_M = 0.3
"""Obstacles drawn are those within this of the heights flown (not the floor or ceiling)."""


def write_plots(log: FlightLog, out_dir: Path) -> list[Path]:
    """The PNG figures a log has data for: the path (from above and from the side),
    setpoints against actual, battery, the loop's latency."""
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
        if figure is None:  # nothing to show: no empty panel
            continue
        figure.savefig(out_dir / name, dpi=100)
        plt.close(figure)
        written.append(out_dir / name)
    return written


def _path_figure(log: FlightLog) -> plt.Figure | None:
    """The flight from above (obstacles' footprints, every plan, the flown path, start and
    goal) and its height along the way (with what it flew over or under)."""
    _, points = positions(log)
    if not len(points):
        return None
    figure, (top, side) = plt.subplots(
        2, 1, figsize=(8, 9), gridspec_kw={"height_ratios": [3, 1]}, layout="constrained"
    )
    along_m = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    band_m = (points[:, 2].min() - BAND_MARGIN_M, points[:, 2].max() + BAND_MARGIN_M)
    for cube in _scene_cubes(log):
        corners = _box_corners(cube)
        low, high = corners.min(axis=0), corners.max(axis=0)
        if high[2] < band_m[0] or low[2] > band_m[1]:
            continue  # the floor and the ceiling: below or above every height flown
        top.fill(*_footprint(corners).T, color="0.7", zorder=1)
        inside = ((points[:, :2] >= low[:2]) & (points[:, :2] <= high[:2])).all(axis=1)
        if inside.any():  # the path passes over or under it
            span = along_m[inside]
            side.add_patch(
                plt.Rectangle((span.min(), low[2]), np.ptp(span), high[2] - low[2], color="0.7")
            )
    for index, row in enumerate(log.messages("/plan")):
        plan = np.asarray(row.data["path_m"])
        top.plot(*plan[:, :2].T, color=PLAN_COLOUR, lw=0.8, alpha=0.7,
                 label="plans" if index == 0 else None, zorder=2)  # fmt: skip
    goal = goal_m(log)
    top.plot(*points[:, :2].T, color=PATH_COLOUR, lw=2, label="flown", zorder=3)
    side.plot(along_m, points[:, 2], color=PATH_COLOUR, lw=2, zorder=3)
    top.scatter(*points[0, :2], color="green", s=40, label="start", zorder=4)
    side.scatter(0.0, points[0, 2], color="green", s=40, zorder=4)
    if goal is not None:
        top.scatter(*goal[:2], color="red", marker="*", s=120, label="goal", zorder=4)
        side.scatter(along_m[-1], goal[2], color="red", marker="*", s=120, zorder=4)
    for axes in (top, side):
        axes.grid(alpha=0.3)
    top.set(xlabel="x (m)", ylabel="y (m)", title="From above: obstacles, plans and the path")
    top.set_aspect("equal", adjustable="datalim")
    top.legend(loc="best")
    side.set(xlabel="distance along the path (m)", ylabel="z (m)", title="Height along the way")
    side.set_ylim(0.0, max(2.0, float(points[:, 2].max()) + 0.3))
    return figure


def _scene_cubes(log: FlightLog) -> list[dict]:
    """Every cube of the log's scene (the obstacles of a simulated flight)."""
    return [c for row in log.messages("/scene") for e in row.data["entities"] for c in e["cubes"]]


def _box_corners(cube: dict) -> np.ndarray:
    """The eight corners (8, 3) of a scene cube, world frame."""
    centre = np.array([cube["pose"]["position"][k] for k in "xyz"])
    size = np.array([cube["size"][k] for k in "xyz"])
    q = cube["pose"]["orientation"]
    rotation = quat_to_matrix(np.array([q["x"], q["y"], q["z"], q["w"]]))
    unit = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / 2
    return centre + (unit * size) @ rotation.T


def _footprint(corners: np.ndarray) -> np.ndarray:
    """A box's outline seen from above: its corners' convex hull in xy, in order."""
    xy = np.unique(np.round(corners[:, :2], 9), axis=0)
    centre = xy.mean(axis=0)
    return xy[np.argsort(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0]))]


def _setpoint_figure(log: FlightLog) -> plt.Figure | None:
    setpoints = log.messages("/setpoint")
    times, points = positions(log)
    if not setpoints or not len(times):
        return None
    figure, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    origin_s, _ = navigation_span_s(log)
    setpoint_t = np.array([row.t_s for row in setpoints]) - origin_s
    setpoint_p = np.array([row.data["position_m"] for row in setpoints]).reshape(-1, 3)
    for axis, name in enumerate("xyz"):
        axes[axis].plot(setpoint_t, setpoint_p[:, axis], label="setpoint", color=PLAN_COLOUR)
        axes[axis].plot(times - origin_s, points[:, axis], label="actual", color=PATH_COLOUR)
        axes[axis].set_ylabel(f"{name} (m)")
        axes[axis].grid(alpha=0.3)
        axes[axis].ticklabel_format(useOffset=False, style="plain")
    axes[0].legend()
    axes[-1].set_xlabel("time since navigation started (s)")
    return figure


def _battery_figure(log: FlightLog) -> plt.Figure | None:
    rows = log.messages("/telemetry")
    if not rows:
        return None  # a simulated flight in process has no telemetry
    figure, axes = plt.subplots(figsize=(8, 4))
    origin_s, _ = navigation_span_s(log)
    axes.plot([row.t_s - origin_s for row in rows], [row.data["battery_v"] for row in rows])
    axes.set(xlabel="time since navigation started (s)", ylabel="battery (V)", title="Battery")
    axes.ticklabel_format(useOffset=False, style="plain")
    axes.grid(alpha=0.3)
    return figure


def _latency_figure(log: FlightLog) -> plt.Figure | None:
    stamps = np.array([row.t_s for row in log.messages("/setpoint")])
    latencies = [row.data["latency_ms"] for row in log.messages("/policy")]
    if len(stamps) < 2 and not latencies:
        return None
    figure, (gaps, policy) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    if len(stamps) > 1:
        intervals_ms = np.round(np.diff(stamps) * 1e3, 3)  # the clock's float noise off
        gaps.hist(intervals_ms, bins=40)
        middle_ms = float(np.median(intervals_ms))
        gaps.set_xlim(
            min(intervals_ms.min(), middle_ms - 2.0), max(intervals_ms.max(), middle_ms + 2.0)
        )
    gaps.set(xlabel="interval between setpoints (ms)", ylabel="count", title="Setpoint stream")
    if latencies:
        policy.hist(latencies, bins=20, color=PLAN_COLOUR)
    policy.set(xlabel="policy latency (ms)", title="Policy")
    for axes in (gaps, policy):
        axes.ticklabel_format(useOffset=False, style="plain")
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
            _legend(frame)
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


def _legend(frame: np.ndarray) -> None:
    """What the drawn marks are: the plan (orange line), the waypoint (red circle)."""
    bottom = VIDEO_SIDE_PX - 12
    cv2.line(frame, (8, bottom - 18), (28, bottom - 18), (0, 165, 255), 2)
    cv2.putText(
        frame, "plan", (34, bottom - 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1
    )
    cv2.circle(frame, (18, bottom), 6, (0, 0, 255), 2)
    cv2.putText(
        frame, "waypoint", (34, bottom + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1
    )
