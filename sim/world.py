"""A simulated flight world: physics, scene, camera, backends and episode judging."""

from __future__ import annotations

import dataclasses
import zlib
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
import pybullet as p

from flight.camera_config import CameraConfig
from flight.loop import Outcome
from flight.sim_profile import CameraModel, SimProfile
from flight.types import FullStateSetpoint, VehicleState
from sim.aideck_sensor import AiDeckSensor, ModelledCamera, aideck_lens
from sim.backends import LockstepClock, SimPoseSource, SimVehicle
from sim.camera import SimCamera
from sim.lighting import Lighting
from sim.physics import Physics
from sim.scene import Scene, Vec3
from sim.scene_build import build_scene
from sim.vehicle_params import load_vehicle

CLEARANCE_HORIZON_M = 50.0
BOUND_SLACK_M = 0.05
"""Bodies whose bounding boxes lie this much farther than the nearest distance found are
not asked: their shapes cannot be nearer, so the clearance is the same as asking all."""
TOUCHDOWN_SPEED_MPS = 0.5
"""In a commanded landing, meeting a surface below slower than this, down and sideways
each, is a touchdown, not a collision (and so is staying on that body afterwards, as
when it slides off a table's edge; a fall from there to another body is judged anew)."""
FLOOR_SLAB_M = 0.1
"""A model's link whose top is at most this far above the floor, and that spans half the
floor or more, is that model's floor: not an obstacle for the clearance."""
SUPPORT_NORMAL_Z = 0.5
"""A contact whose normal is within 60 degrees of up holds the vehicle from below."""


WorldCamera = SimCamera | ModelledCamera
"""A world's camera: the ideal pinhole, or the AI-deck's frames through the network's view."""


class StartBlockedError(ValueError):
    """The requested start position is inside or touching an obstacle."""


class SimWorld:
    """One simulated flight: the vehicle hovering at ``start_m`` in ``scene``.

    Collisions are contacts of the vehicle with any scene body (floor included),
    checked after every physics step, except the touchdown of a landing (slow, on a
    surface below: the floor or a table top).
    Clearance is the distance from the vehicle's collision shape to the nearest wall or
    box (not the floor, nor a model's own floor), sampled at every loop tick. With
    ``real_time`` the flight keeps pace with the wall clock (as on hardware); with ``gui``
    the PyBullet window opens and the flight plays in real time. :meth:`restart` begins
    another flight in the same world.
    """

    def __init__(
        self,
        profile: SimProfile,
        scene: Scene,
        start_m: Sequence[float],
        start_yaw_rad: float = 0.0,
        gui: bool = False,
        real_time: bool = False,
    ) -> None:
        self.scene = scene
        self.physics = Physics(
            load_vehicle(profile.vehicle),
            profile.physics_hz,
            gui=gui,
            controller=profile.controller,
        )
        self._profile = profile
        self._real_time = gui or real_time
        client = self.physics.client
        self.obstacle_ids = build_scene(client, scene, self.physics.floor_id)
        self._obstacle_boxes_m = np.array(
            [_bounding_box_m(client, body_id) for body_id in self.obstacle_ids]
        ).reshape(-1, 2, 3)
        self._floor_links = _floor_links(client, self.obstacle_ids, scene)
        self.textures: dict[str, int] = {}
        """Texture files loaded into the client, with their ids (see sim.appearance)."""
        try:
            self.restart(start_m, start_yaw_rad)
        except StartBlockedError:
            self.close()
            raise

    def restart(self, start_m: Sequence[float], start_yaw_rad: float = 0.0) -> None:
        """Begin a new flight in this world, as in one just built: time at zero, the
        vehicle hovering at ``start_m``, no collision or clearance recorded (the scene's
        look stays as it is).

        Raises:
            StartBlockedError: ``start_m`` is inside or touching an obstacle.
        """
        start = np.asarray(start_m, dtype=float)
        self.physics.restart(start, start_yaw_rad)
        clearance_m = self.clearance_m()
        if clearance_m is not None and clearance_m <= 0.0:
            raise StartBlockedError(
                f"start {start.tolist()} is inside an obstacle of {self.scene.name}"
            )
        self.physics.commander.set_setpoint(FullStateSetpoint.hover(start, start_yaw_rad), 0.0)
        self.collided = False
        self._landed_on: set[int] = set()
        self.min_clearance_m: float | None = clearance_m
        self.clock = LockstepClock(self.physics, self._detect_collision, real_time=self._real_time)
        self.vehicle = SimVehicle(self.physics, armed=True)
        self.pose_source = SimPoseSource(self.physics)
        self._camera_seed = zlib.crc32(np.append(start, start_yaw_rad).tobytes())
        self._camera_model = self._profile.camera_model
        self._mount = self._profile.camera
        self.camera = self._camera()

    def _camera(self) -> WorldCamera:
        """The flight's camera model on its mount: the ideal pinhole, or the AI-deck's
        frames seen through the network's view (their noise drawn from the start)."""
        profile, mount, model = self._profile, self._mount, self._camera_model
        if model == "ideal":
            return SimCamera(self.physics.client, mount, self.pose_source.latest, self.clock.now_s)
        believed = aideck_lens(model, profile.camera)
        fov_error_deg = mount.horizontal_fov_deg - profile.camera.horizontal_fov_deg
        lens = dataclasses.replace(
            aideck_lens(model, mount),
            horizontal_fov_deg=believed.horizontal_fov_deg + fov_error_deg,
        )
        sensor = AiDeckSensor(self.physics.client, lens, seed=self._camera_seed)
        return ModelledCamera(
            sensor, profile.camera, self.physics.state, self.clock.now_s, believed
        )

    def mount(self, camera: CameraConfig) -> None:
        """Fly this flight with the camera mounted and ground as ``camera`` says (its
        field of view, pitch and offset), while the network's view still takes it for
        the profile's: a camera off its nominal, until the next restart."""
        self._mount = camera
        self.camera = self._camera()

    def use_camera_model(self, model: CameraModel) -> None:
        """Fly this flight through ``model`` instead of the profile's camera model, until
        the next restart (call before :meth:`mount` and :meth:`light`)."""
        self._camera_model = model
        self.camera = self._camera()

    def light(self, lighting: Lighting) -> None:
        """Render this flight's views under ``lighting`` (a restart brings back
        :data:`sim.lighting.DEFAULT_LIGHTING`)."""
        camera = self.camera
        renderer = camera if isinstance(camera, SimCamera) else camera.sensor.renderer
        renderer.lighting = lighting

    def model_boxes_m(self) -> list[tuple[Vec3, Vec3]]:
        """The bounding box (lower, upper corners) of every link of the scene's models."""
        client = self.physics.client
        models = self.obstacle_ids[len(self.obstacle_ids) - len(self.scene.assets) :]
        boxes = []
        for body_id in models:
            for link in range(-1, p.getNumJoints(body_id, physicsClientId=client)):
                low, high = p.getAABB(body_id, link, physicsClientId=client)
                boxes.append((tuple(low), tuple(high)))
        return boxes

    def check(self, now_s: float, state: VehicleState) -> Outcome | None:
        """Episode check for the loop: ``collided`` after any contact; records clearance."""
        clearance_m = self.clearance_m()
        if clearance_m is not None:
            self.min_clearance_m = min(clearance_m, self.min_clearance_m or np.inf)
        return self.collision(now_s, state)

    def collision(self, now_s: float, state: VehicleState) -> Outcome | None:
        """:meth:`check` without the clearance (for flights that do not report it)."""
        return "collided" if self.collided else None

    def close(self) -> None:
        """Disconnect the physics client."""
        self.physics.close()

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def _detect_collision(self) -> None:
        if self.collided:
            return
        contacts = p.getContactPoints(
            bodyA=self.physics.drone_id, physicsClientId=self.physics.client
        )
        if not contacts:
            return
        if self.vehicle.landing:
            fresh = [contact for contact in contacts if contact[2] not in self._landed_on]
            velocity = self.physics.state().velocity_mps
            slow = max(-velocity[2], float(np.linalg.norm(velocity[:2]))) < TOUCHDOWN_SPEED_MPS
            if all(contact[7][2] >= SUPPORT_NORMAL_Z for contact in fresh) and slow:
                self._landed_on.update(contact[2] for contact in fresh)
                return
            if not fresh:
                return
        self.collided = True

    def clearance_m(self) -> float | None:
        """The distance from the vehicle's collision shape to the nearest obstacle (m;
        negative in contact), None without obstacles.

        Bodies are asked in the order of their bounding boxes' distance (a lower bound of
        their shapes'), stopping where it exceeds the nearest found.
        """
        if not self.obstacle_ids:
            return None
        low, high = (
            np.asarray(corner)
            for corner in p.getAABB(self.physics.drone_id, physicsClientId=self.physics.client)
        )
        boxes = self._obstacle_boxes_m
        gaps = np.maximum(np.maximum(boxes[:, 0] - high, low - boxes[:, 1]), 0.0)
        bounds_m = np.sqrt((gaps * gaps).sum(axis=1))
        nearest_m = CLEARANCE_HORIZON_M
        for index in np.argsort(bounds_m, kind="stable"):
            if bounds_m[index] > nearest_m + BOUND_SLACK_M:
                break
            points = p.getClosestPoints(
                self.physics.drone_id,
                self.obstacle_ids[index],
                distance=CLEARANCE_HORIZON_M,
                physicsClientId=self.physics.client,
            )
            for point in points:
                if (point[2], point[4]) not in self._floor_links:
                    nearest_m = min(nearest_m, point[8])
        return float(nearest_m)


def _floor_links(client: int, body_ids: Sequence[int], scene: Scene) -> set[tuple[int, int]]:
    """The (body, link) pairs that are a model's own floor: a link no higher than
    ``FLOOR_SLAB_M`` above the flyable floor that spans at least half its area (the
    clearance leaves them out, as it leaves out the ground plane)."""
    if not scene.assets:
        return set()
    (x0, y0, floor_m), (x1, y1, _) = scene.interior_bounds()
    floors = set()
    for body_id in body_ids:
        for link in range(-1, p.getNumJoints(body_id, physicsClientId=client)):
            low, high = p.getAABB(body_id, link, physicsClientId=client)
            area_m2 = (high[0] - low[0]) * (high[1] - low[1])
            if high[2] <= floor_m + FLOOR_SLAB_M and area_m2 >= 0.5 * (x1 - x0) * (y1 - y0):
                floors.add((body_id, link))
    return floors


def _bounding_box_m(client: int, body_id: int) -> np.ndarray:
    """The lower and upper corners (2, 3) of a body's bounding box, every link included."""
    links = range(-1, p.getNumJoints(body_id, physicsClientId=client))
    boxes = np.array([p.getAABB(body_id, link, physicsClientId=client) for link in links])
    return np.array([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])


class WorldPool:
    """Built worlds kept between flights: building one (its client, scene bodies and
    textures) costs a tenth of a second or more, restarting one (:meth:`SimWorld.restart`)
    next to nothing, and a restarted world flies as a new one.

    Worlds are kept per scene and per look, a name the caller gives (a world repainted
    for one flight is never handed out for a flight in the scene's own look); beyond
    ``capacity`` the least recently used is closed.
    """

    def __init__(self, profile: SimProfile, capacity: int = 4) -> None:
        self._profile = profile
        self._capacity = capacity
        self._worlds: OrderedDict[tuple[Scene, str], SimWorld] = OrderedDict()

    def world(
        self, scene: Scene, look: str, start_m: Sequence[float], start_yaw_rad: float
    ) -> SimWorld:
        """A world of ``scene`` in ``look``, its vehicle hovering at ``start_m``.

        Raises:
            StartBlockedError: ``start_m`` is inside or touching an obstacle.
        """
        key = (scene, look)
        world = self._worlds.pop(key, None)
        if world is None:
            world = SimWorld(self._profile, scene, start_m, start_yaw_rad)
        else:
            self._worlds[key] = world
            world.restart(start_m, start_yaw_rad)
        self._worlds[key] = world
        while len(self._worlds) > self._capacity:
            _, oldest = self._worlds.popitem(last=False)
            oldest.close()
        return world

    def close(self) -> None:
        """Close every world kept."""
        while self._worlds:
            self._worlds.popitem()[1].close()
