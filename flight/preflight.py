"""The checks before take-off: each one passes or says why not; any failure refuses to arm."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flight.frames import tilt_rad
from flight.hardware_profile import FlightProfile
from flight.interfaces import Telemetry
from flight.types import Frame, Pose, VehicleState

FROZEN_REPEATS = 2
"""This many identical frames in a row (3 frames) is a frozen camera."""


@dataclass(frozen=True)
class CheckResult:
    """One check: its name, whether it passed, and what was seen."""

    name: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class PreflightInputs:
    """What the checks look at, read from the running parts."""

    telemetry: Telemetry
    telemetry_age_s: float
    estimate: VehicleState
    mocap_pose: Pose | None
    mocap_rate_hz: float
    mocap_age_s: float
    frame: Frame | None
    frame_age_s: float
    frame_repeats: int
    """Identical frames in a row (a frozen camera sends the same image again)."""
    perception: Callable[[], str] | None
    """Pings the perception worker: what it said (raises if it does not answer)."""
    goal_m: tuple[float, float, float] | None
    """The goal, if there is one yet (``tools.preflight`` may check without)."""


def run_checks(profile: FlightProfile, inputs: PreflightInputs) -> list[CheckResult]:
    """Every check, in order."""
    limits, fence = profile.preflight, profile.geofence
    telemetry, pose = inputs.telemetry, inputs.mocap_pose
    results = [
        _check(
            "telemetry",
            inputs.telemetry_age_s < 1.0,
            f"last health log {inputs.telemetry_age_s:.2f} s ago",
        ),
        _check(
            "battery",
            telemetry.battery_v >= limits.battery_min_v,
            f"{telemetry.battery_v:.2f} V (at least {limits.battery_min_v:.2f} V)",
        ),
        _check(
            "link",
            telemetry.link_quality >= limits.min_link_quality,
            f"{telemetry.link_quality * 100:.0f} % of packets acknowledged "
            f"(at least {limits.min_link_quality * 100:.0f} %)",
        ),
        _check(
            "supervisor",
            not (telemetry.locked or telemetry.tumbled),
            "locked or crashed (reboot it)"
            if telemetry.locked
            else ("tumbled" if telemetry.tumbled else "ready"),
        ),
        _check(
            "mocap rate",
            inputs.mocap_rate_hz >= limits.mocap_min_rate_hz and inputs.mocap_age_s < 0.1,
            f"{inputs.mocap_rate_hz:.0f} Hz (at least {limits.mocap_min_rate_hz:.0f}), "
            f"last pose {inputs.mocap_age_s * 1000:.0f} ms ago",
        ),
    ]
    if pose is None:
        results.append(CheckResult("mocap pose", False, "no pose of the rigid body"))
    else:
        tilt_deg = float(np.degrees(tilt_rad(pose.quat_xyzw)))
        gap_m = float(np.linalg.norm(inputs.estimate.position_m - pose.position_m))
        results += [
            _check(
                "level",
                tilt_deg <= limits.max_tilt_deg,
                f"tilted {tilt_deg:.1f} degrees (at most {limits.max_tilt_deg:.0f})",
            ),
            _check(
                "estimator",
                gap_m <= limits.estimate_agreement_m,
                f"onboard estimate {gap_m * 100:.1f} cm from mocap "
                f"(at most {limits.estimate_agreement_m * 100:.0f} cm)",
            ),
            _check(
                "start in fence",
                fence.contains(pose.position_m.tolist()),
                f"start {np.round(pose.position_m, 2).tolist()} in {fence.describe()}",
            ),
        ]
        hover = pose.position_m + np.array([0.0, 0.0, profile.vehicle.takeoff_height_m])
        results.append(
            _check(
                "take-off in fence",
                fence.contains_path(np.array([pose.position_m, hover]))
                and fence.inside_margin(hover),
                f"the take-off to {np.round(hover, 2).tolist()} stays "
                f"{fence.margin_m} m inside {fence.describe()}",
            )
        )
    if inputs.goal_m is not None:
        results.append(
            _check(
                "goal in fence",
                fence.contains(list(inputs.goal_m)),
                f"goal {list(inputs.goal_m)} in {fence.describe()}",
            )
        )
    camera = profile.camera
    if inputs.frame is None:
        camera_detail = "no frame"
    elif inputs.frame_repeats >= FROZEN_REPEATS:
        camera_detail = f"frozen: the last {inputs.frame_repeats + 1} frames are identical"
    else:
        camera_detail = (
            f"last frame {inputs.frame_age_s * 1000:.0f} ms ago "
            f"(at most {camera.max_frame_age_s * 1000:.0f})"
        )
    camera_ok = inputs.frame is not None and inputs.frame_age_s <= camera.max_frame_age_s
    results.append(
        _check("camera", camera_ok and inputs.frame_repeats < FROZEN_REPEATS, camera_detail)
    )
    if inputs.perception is not None:
        try:
            results.append(CheckResult("perception", True, inputs.perception()))
        except Exception as error:
            results.append(CheckResult("perception", False, str(error)))
    return results


def _check(name: str, passed: bool, detail: str) -> CheckResult:
    return CheckResult(name, bool(passed), detail)


def format_table(results: list[CheckResult]) -> str:
    """The checks as a table: check, PASS or FAIL, why."""
    width = max(len(result.name) for result in results)
    return "\n".join(
        f"{result.name:<{width}}  {'PASS' if result.passed else 'FAIL'}  {result.detail}"
        for result in results
    )
