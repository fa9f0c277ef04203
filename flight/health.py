"""The in-flight monitor's probes on hardware: mocap, the camera, the Crazyflie's telemetry."""

from __future__ import annotations

from flight.camera import AiDeckCamera, VideoCaptureCamera
from flight.crazyflie import CrazyflieVehicle
from flight.mocap import MocapPoseSource
from flight.types import Pose


class HardwareProbes:
    """:class:`flight.failsafe.HealthProbes` for a real (or ``sim.sitl``) flight."""

    def __init__(
        self,
        mocap: MocapPoseSource,
        camera: AiDeckCamera | VideoCaptureCamera,
        vehicle: CrazyflieVehicle,
    ) -> None:
        self._mocap = mocap
        self._camera = camera
        self._vehicle = vehicle

    def mocap_pose(self) -> Pose | None:
        """The newest mocap pose of the rigid body."""
        return self._mocap.latest()

    def camera_age_s(self, now_s: float) -> float:
        """Seconds since the camera sent a frame unlike the one before."""
        return self._camera.fresh_age_s()

    def battery_v(self) -> float:
        """The battery voltage the Crazyflie reports."""
        return self._vehicle.telemetry().battery_v

    def link_age_s(self, now_s: float) -> float:
        """Seconds since the Crazyflie's last health telemetry."""
        return self._vehicle.telemetry_age_s

    def distrust_mocap(self) -> None:
        """Stop forwarding mocap poses: the estimator goes on without them."""
        self._mocap.remove_listener(self._vehicle.forward_pose)
