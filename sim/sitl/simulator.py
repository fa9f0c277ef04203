"""The simulator process of ``sim.sitl``: PyBullet in real time, the radio, the control socket.

Three threads share one lock: the physics loop (steps at the physics rate, paced by
the wall clock, and publishes the truth on the bus), the radio (``sim.sitl.radio``) and
the control socket. The vehicle starts on the floor, motors off, disarmed.
"""

from __future__ import annotations

import json
import queue
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as p
import zmq

from flight.faults import FaultError, FaultSchedule, parse_fault
from flight.frames import quat_to_yaw
from flight.sim_profile import SimProfile
from sim.physics import Physics
from sim.scene import Scene
from sim.scene_build import build_scene
from sim.sitl.battery import Battery
from sim.sitl.bus import CAMERA, FAULT, NAVIGATION, TRUTH, Truth
from sim.sitl.firmware import SimFirmware
from sim.sitl.radio import RadioLink
from sim.vehicle_params import load_vehicle

TRUTH_RATE_HZ = 250.0
COMMANDS = ("status", "link-stats", "fault", "camera-format", "reboot", "reset", "shutdown")
LINK_CLOSED_S = 1.0
"""A link silent this long is closed (the firmware's own test: ``crtpIsConnected``)."""
MAX_LAG_S = 0.1
"""Behind the wall clock by more than this, the simulation slips instead of racing."""


@dataclass(frozen=True)
class Endpoints:
    """Where the simulator process listens."""

    radio_host: str
    radio_port: int
    bus: str
    control: str
    frames: str


class SitlWorld:
    """One simulated Crazyflie in a scene, served until :meth:`stop`."""

    def __init__(
        self,
        profile: SimProfile,
        scene: Scene,
        start_m: tuple[float, float],
        start_yaw_rad: float,
        endpoints: Endpoints,
        faults: FaultSchedule,
        seed: int = 0,
        require_arming: bool = True,
        flow_deck: bool = False,
        reboot_on_disconnect: bool = False,
    ) -> None:
        # The firmware boots on its defaults and auto-selected controller (the PID); the link
        # selects another and writes the vehicle's parameters (flight.fly's firmware_params).
        self.physics = Physics(
            load_vehicle(profile.vehicle), profile.physics_hz, controller="pid", firmware_params={}
        )
        self._obstacles = set(build_scene(self.physics.client, scene, self.physics.floor_id))
        height_m = load_vehicle(profile.vehicle).body_height_m / 2.0 + 1e-3
        self._start = ([*start_m, height_m], start_yaw_rad)
        self._place_at_start()
        if self._blocked():
            self.physics.close()
            raise ValueError(f"start {list(start_m)} is inside an obstacle of {scene.name}")
        rng = np.random.default_rng(seed)
        self.firmware = SimFirmware(self.physics, rng, require_arming, flow_deck)
        self.faults = faults
        self._navigation_s: float | None = None  # when the faults' clock started
        self.collision: dict[str, Any] | None = None
        """The first contact with an obstacle: sim time, position and the body's name."""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._outbox: queue.SimpleQueue[tuple[bytes, bytes]] = queue.SimpleQueue()
        self._context: zmq.Context[Any] = zmq.Context.instance()
        self._publisher = self._context.socket(zmq.PUB)
        self._publisher.setsockopt(zmq.LINGER, 0)
        self._publisher.bind(endpoints.bus)
        self._control = self._context.socket(zmq.REP)
        self._control.setsockopt(zmq.LINGER, 0)
        self._control.bind(endpoints.control)
        self._frames = self._context.socket(zmq.PULL)
        self._frames.setsockopt(zmq.LINGER, 0)
        self._frames.bind(endpoints.frames)
        self.radio = RadioLink(
            self.firmware,
            self._lock,
            endpoints.radio_host,
            endpoints.radio_port,
            faults,
            rng,
            self._frames,
        )
        self._threads = [
            threading.Thread(target=self._guarded, args=(self._run_physics,), daemon=True),
            threading.Thread(target=self._guarded, args=(self.radio.serve,), daemon=True),
        ]
        self.failure: str | None = None
        """What stopped the simulation, if a thread failed."""
        self.lag_slips = 0
        self._reboot_on_disconnect = reboot_on_disconnect

    def start(self) -> None:
        """Start the physics and radio threads."""
        for thread in self._threads:
            thread.start()

    def serve_control(self, shutdown: threading.Event) -> None:
        """Answer control requests until ``shutdown`` is set (or a ``shutdown`` request)."""
        poller = zmq.Poller()
        poller.register(self._control, zmq.POLLIN)
        while not shutdown.is_set() and not self._stop.is_set():
            if self._reboot_on_disconnect:
                self._reboot_if_link_closed()
            if not poller.poll(100):
                continue
            try:
                request = json.loads(self._control.recv_string())
                answer = self._answer(request, shutdown)
            except (ValueError, KeyError, TypeError) as error:
                answer = {"error": f"bad request: {error}"}
            self._control.send_string(json.dumps(answer))

    def stop(self) -> None:
        """Stop the threads and close every socket and the physics."""
        self._stop.set()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=2.0)
        self._publisher.close()
        self._control.close()
        self._frames.close()
        self.physics.close()

    @property
    def collided(self) -> bool:
        """Whether the vehicle has touched an obstacle since the last reset."""
        return self.collision is not None

    def status(self) -> dict[str, Any]:
        """The vehicle and the link, for the control socket."""
        with self._lock:
            now_s = self.physics.time_s
            state = self.physics.state()
            return {
                "time_s": now_s,
                "position_m": state.position_m.tolist(),
                "yaw_rad": quat_to_yaw(state.quat_xyzw),
                "velocity_mps": state.velocity_mps.tolist(),
                "motors_running": self.physics.motors_running,
                "commander": self.firmware.commander.mode.value,
                "controller": self.physics.stabilizer.controller_name,
                "controller_params": self.physics.stabilizer.parameters(),
                "supervisor_info": self.firmware.supervisor_info(now_s),
                "battery_v": self.firmware.battery.voltage_v,
                "collided": self.collided,
                "collision": self.collision,
                "navigation_started_s": self.firmware.navigation_started_s,
                "lag_slips": self.lag_slips,
                "radio": dict(self.radio.counters),
            }

    def _answer(self, request: dict[str, Any], shutdown: threading.Event) -> dict[str, Any]:
        command = request["command"]
        if command == "status":
            return self.status()
        if command == "fault":
            try:
                fault = parse_fault(str(request["spec"]), now_s=self.physics.time_s)
            except FaultError as error:
                return {"error": str(error)}
            self.faults.add(fault)
            self._outbox.put((FAULT, json.dumps(fault.to_dict()).encode()))
            return {"fault": fault.to_dict()}
        if command == "camera-format":
            fmt = request["format"]
            if fmt not in ("jpeg", "raw"):
                return {"error": f"camera format must be jpeg or raw, got {fmt!r}"}
            self._outbox.put((CAMERA, json.dumps({"format": fmt}).encode()))
            return {"format": fmt}
        if command == "reboot":
            with self._lock:
                self.firmware.reboot()
            return {"rebooted": True}
        if command == "reset":
            with self._lock:
                self._place_at_start()
                self.firmware.reboot()
                self.firmware.battery = Battery()  # a charged one, as between flights
                self.collision = None
                self.radio.clear_stats()
            self.faults.clear()
            self._navigation_s = None
            self._outbox.put((FAULT, json.dumps({"clear": True}).encode()))
            return {"reset": True}
        if command == "link-stats":
            return self.radio.link_stats()
        if command == "shutdown":
            shutdown.set()
            return {"shutdown": True}
        return {"error": f"unknown command {command!r} ({', '.join(COMMANDS)})"}

    def _reboot_if_link_closed(self) -> None:
        """Power-cycle the vehicle once its link has been silent for ``LINK_CLOSED_S`` with the
        motors off, as a user does between flights (it unlocks a locked supervisor)."""
        last_s = self.radio.last_packet_s
        if last_s is None or time.monotonic() - last_s < LINK_CLOSED_S:
            return
        with self._lock:
            if self.physics.motors_running:
                return
            self.firmware.reboot()
        self.radio.last_packet_s = None
        print("sim.sitl: the link closed: the Crazyflie was power-cycled", flush=True)

    def _guarded(self, run: Callable[[threading.Event], None]) -> None:
        try:
            run(self._stop)
        except Exception:
            self.failure = traceback.format_exc()
            self._stop.set()

    def _place_at_start(self) -> None:
        """On the floor at the start, at rest, motors off (keeps the simulated time)."""
        position, yaw_rad = self._start
        self.physics.reset(position, yaw_rad)

    def _blocked(self) -> bool:
        client, drone = self.physics.client, self.physics.drone_id
        return any(
            p.getClosestPoints(drone, body, 0.0, physicsClientId=client) for body in self._obstacles
        )

    def _run_physics(self, stop: threading.Event) -> None:
        step_s = 1.0 / self.physics.physics_hz
        publish_every = max(1, round(self.physics.physics_hz / TRUTH_RATE_HZ))
        origin_s = time.monotonic() - self.physics.time_s
        steps = 0
        while not stop.is_set():
            lead_s = origin_s + self.physics.time_s - time.monotonic()
            if lead_s > 0.0:
                time.sleep(min(lead_s, step_s))
                continue
            if -lead_s > MAX_LAG_S:
                origin_s -= lead_s
                self.lag_slips += 1
            with self._lock:
                sag = self.faults.active("battery-low", self.physics.time_s)
                self.firmware.battery.extra_sag_v = 0.0 if sag is None else sag.number("volts")
                self.physics.step()
                if not self.collided:
                    self._check_contact()
                truth = self._truth() if steps % publish_every == 0 else None
                started_s = self.firmware.navigation_started_s
                if started_s is not None and self._navigation_s is None:
                    self._start_faults(started_s)
            steps += 1
            if truth is not None:
                self._publisher.send_multipart([TRUTH, truth.pack()])
            while not self._outbox.empty():
                self._publisher.send_multipart(list(self._outbox.get()))

    def _check_contact(self) -> None:
        """Latch the first contact with an obstacle (the floor is none)."""
        touched = self.physics.contact_body_ids() & self._obstacles
        if touched:
            body = min(touched)
            name = p.getBodyInfo(body, physicsClientId=self.physics.client)[1].decode()
            self.collision = {
                "time_s": self.physics.time_s,
                "position_m": self.physics.state().position_m.tolist(),
                "body": name or str(body),
            }

    def _start_faults(self, navigation_s: float) -> None:
        """The navigation began: the faults given at start-up count from it, here and in
        the other stand-ins."""
        self._navigation_s = navigation_s
        self.faults.start(navigation_s)
        self._outbox.put((NAVIGATION, json.dumps({"started_s": navigation_s}).encode()))

    def _truth(self) -> Truth:
        state = self.physics.state()
        return Truth(
            self.physics.time_s,
            state.position_m,
            state.quat_xyzw,
            state.velocity_mps,
            state.body_rates_radps,
            self.physics.motors_running,
            self.collided,
        )
