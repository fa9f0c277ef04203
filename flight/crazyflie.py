"""The real Crazyflie through cflib, as a :class:`flight.interfaces.Vehicle`.

:meth:`CrazyflieVehicle.connect` opens the link with a timeout and retries (cflib's own
``open_link`` waits forever), sets the Kalman estimator and the configured controller,
and starts the telemetry log blocks: the state estimate and attitude at 100 Hz, battery,
supervisor flags and the Kalman position variances at 10 Hz. With
``vehicle.trajectory: upload`` (the default) the loop hands each plan, with its landing
tail (``flight.loop.with_landing_tail``), to :meth:`CrazyflieVehicle.fly_plan`, which
uploads it to the high-level commander, instead of streaming it: if the link is lost or
this process dies, the vehicle finishes its plan, holds, and lands by itself. With
``trajectory: stream`` a thread pings the emergency-stop watchdog every 0.25 s from
arming on, so that the vehicle stops within a second instead (a stream left alone levels
out, drifts and stops its motors after 2 s; checks before take-off never start it, so
they leave the vehicle as they found it); in upload mode the watchdog is not armed, since
it would cut the motors during the tail (``docs/link-loss.md``). Mocap poses are
forwarded with ``send_extpose`` by :meth:`forward_pose`, which the pose source calls from
its own thread.

Units on the wire: cflib's full-state setpoint multiplies the body rates by 1000 and
the firmware reads them as mrad/s, so rates are handed to cflib in rad/s.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cflib.crtp
import numpy as np
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.mem import MemoryElement, Poly4D
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
from cflib.drivers import crazyradio

from flight.cache import cache_root
from flight.hardware_profile import RadioConfig, VehicleSetup
from flight.interfaces import LinkError, Telemetry
from flight.types import FullStateSetpoint, Pose, VehicleState
from planning.polynomial import PiecewisePolynomial

CONTROLLERS = {"pid": 1, "mellinger": 2, "indi": 3, "brescianini": 4}
ESTIMATOR_KALMAN = 2
KEEPALIVE_PERIOD_S = 0.25
UPLOAD_TIMEOUT_S = 0.5
"""A plan's upload takes some 20 ms on a good link; past this the link is taken as lost."""
STATE_PERIOD_MS = 10
HEALTH_PERIOD_MS = 100
SUPERVISOR_BITS = {"armed": 1, "flying": 4, "tumbled": 5, "locked": 6, "crashed": 7}
"""``supervisor.info`` bit of each flag (the firmware's ``supervisor.c``)."""
VARIANCE_WINDOW = 10
POLY4D_BYTES = 132
TRAJECTORY_HALF_BYTES = 2048  # of the firmware's 4096-byte trajectory memory


class CrazyflieError(RuntimeError):
    """The Crazyflie could not be reached or refused a step; the message says which."""


@dataclass
class _Latest:
    """The newest telemetry, written by cflib's thread and read by the loop."""

    position_m: np.ndarray
    velocity_mps: np.ndarray
    quat_xyzw: np.ndarray
    body_rates_radps: np.ndarray
    battery_v: float = 0.0
    supervisor: int = 0
    variances_m2: tuple[tuple[float, float, float], ...] = ()
    state_stamp_s: float = -1.0
    health_stamp_s: float = -1.0


class CrazyflieVehicle:
    """One Crazyflie: link, set-up, telemetry, setpoints and mocap forwarding."""

    def __init__(self, radio: RadioConfig, setup: VehicleSetup, now_s: Callable[[], float]) -> None:
        self._radio = radio
        self._setup = setup
        self._now_s = now_s
        self._scf: SyncCrazyflie | None = None
        zero = np.zeros(3)
        self._latest = _Latest(zero, zero, np.array([0.0, 0.0, 0.0, 1.0]), zero)
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._keepalive: threading.Thread | None = None
        self.link_quality = 1.0
        self.setpoint_stamps_s: list[float] = []
        """Host times of every setpoint sent (the setpoint rate and gaps)."""
        self.extpose_delays_ms: list[float] = []
        """Host time from each mocap pose's arrival to its ``send_extpose``."""
        self._trajectory_memory: Any = None
        self._trajectory_slot = 1

    @property
    def cf(self) -> Crazyflie:
        """The cflib Crazyflie (connected).

        Raises:
            CrazyflieError: not connected.
        """
        if self._scf is None:
            raise CrazyflieError(f"not connected to {self._radio.uri}")
        return self._scf.cf

    # Link.

    def connect(self) -> None:
        """Open the link (with a timeout per attempt), read the parameters, set up.

        Raises:
            CrazyflieError: no attempt connected, or a parameter could not be set.
        """
        radio = self._radio
        cflib.crtp.init_drivers()
        if radio.uri.startswith("radio://"):
            _check_dongle(radio.uri)
        for attempt in range(1, radio.connect_attempts + 1):
            scf = SyncCrazyflie(radio.uri, cf=Crazyflie(rw_cache=_cache_dir()))
            opened: list[BaseException | None] = []

            def open_link(
                scf: SyncCrazyflie = scf, opened: list[BaseException | None] = opened
            ) -> None:
                try:
                    scf.open_link()
                    scf.wait_for_params()
                    opened.append(None)
                except Exception as error:  # reported below, with the URI
                    opened.append(error)

            opener = threading.Thread(target=open_link, daemon=True)
            opener.start()
            opener.join(radio.connect_timeout_s)
            if opened and opened[0] is None:
                self._scf = scf
                break
            scf.close_link()
            if attempt == radio.connect_attempts:
                failure = opened[0] if opened else None
                why = "no answer" if failure is None else _first_line(failure)
                raise CrazyflieError(
                    f"no connection to {radio.uri} in {attempt} x {radio.connect_timeout_s} s "
                    f"({why}): is the Crazyflie on, and is radio.uri its channel, rate and "
                    "address?"
                )
        self._set_up()

    def close(self) -> None:
        """Stop the keep-alive and close the link (idempotent)."""
        self._closing.set()
        if self._keepalive is not None:
            self._keepalive.join(1.0)
        if self._scf is not None:
            self._scf.close_link()
            self._scf = None

    def _set_up(self) -> None:
        cf = self.cf
        cf.param.set_value("stabilizer.estimator", ESTIMATOR_KALMAN)
        cf.param.set_value("stabilizer.controller", CONTROLLERS[self._setup.controller])
        for name, value in self._setup.firmware_params.items():
            cf.param.set_value(name, value)
        cf.link_statistics.link_quality_updated.add_callback(self._on_link_quality)
        self._add_block(
            "state",
            STATE_PERIOD_MS,
            [(f"stateEstimate.{a}", "float") for a in ("x", "y", "z", "vx", "vy", "vz")],
            self._on_state,
        )
        self._add_block(
            "attitude",
            STATE_PERIOD_MS,
            [(f"stateEstimate.q{a}", "float") for a in "xyzw"]
            + [(f"stateEstimateZ.rate{a}", "int16_t") for a in ("Roll", "Pitch", "Yaw")],
            self._on_attitude,
        )
        self._add_block(
            "health",
            HEALTH_PERIOD_MS,
            [("pm.vbat", "float"), ("supervisor.info", "uint16_t")]
            + [(f"kalman.varP{a}", "float") for a in "XYZ"],
            self._on_health,
        )

    def _add_block(
        self, name: str, period_ms: int, variables: list[tuple[str, str]], callback: Callable
    ) -> None:
        block = LogConfig(name, period_in_ms=period_ms)
        for variable, kind in variables:
            block.add_variable(variable, kind)
        self.cf.log.add_config(block)
        block.data_received_cb.add_callback(lambda _, data, __: callback(data))
        block.start()

    def _keep_alive(self) -> None:
        while not self._closing.wait(KEEPALIVE_PERIOD_S):
            self.cf.supervisor.send_emergency_stop_watchdog()

    # Telemetry callbacks (cflib's thread).

    def _on_state(self, data: dict[str, float]) -> None:
        with self._lock:
            self._latest.position_m = np.array([data[f"stateEstimate.{a}"] for a in "xyz"])
            self._latest.velocity_mps = np.array([data[f"stateEstimate.v{a}"] for a in "xyz"])
            self._latest.state_stamp_s = self._now_s()

    def _on_attitude(self, data: dict[str, float]) -> None:
        quat = np.array([data[f"stateEstimate.q{a}"] for a in "xyzw"])
        rates = np.array([data[f"stateEstimateZ.rate{a}"] for a in ("Roll", "Pitch", "Yaw")])
        with self._lock:
            self._latest.quat_xyzw = quat / max(float(np.linalg.norm(quat)), 1e-9)
            self._latest.body_rates_radps = rates / 1000.0

    def _on_health(self, data: dict[str, float]) -> None:
        variances = tuple(float(data[f"kalman.varP{a}"]) for a in "XYZ")
        with self._lock:
            self._latest.battery_v = float(data["pm.vbat"])
            self._latest.supervisor = int(data["supervisor.info"])
            history = (*self._latest.variances_m2, variances)[-VARIANCE_WINDOW:]
            self._latest.variances_m2 = history  # type: ignore[assignment]
            self._latest.health_stamp_s = self._now_s()

    def _on_link_quality(self, quality: float) -> None:
        self.link_quality = quality / 100.0

    # Estimator.

    def reset_estimator(self) -> tuple[float, float, float]:
        """Reset the Kalman filter and wait until its position variances settle.

        Returns:
            The last position variances (m^2).

        Raises:
            CrazyflieError: not converged within the set-up's ``estimator_timeout_s``.
        """
        self.cf.param.set_value("kalman.resetEstimation", 1)
        time.sleep(0.1)
        self.cf.param.set_value("kalman.resetEstimation", 0)
        with self._lock:
            self._latest.variances_m2 = ()
        limit = self._setup.estimator_converged_m2
        deadline = time.monotonic() + self._setup.estimator_timeout_s
        history: np.ndarray = np.zeros((0, 3))
        while time.monotonic() < deadline:
            with self._lock:
                history = np.array(self._latest.variances_m2)
            full = len(history) == VARIANCE_WINDOW
            if full and history.max() < limit and np.ptp(history, axis=0).max() < limit:
                x, y, z = history[-1]
                return float(x), float(y), float(z)
            time.sleep(0.05)
        raise CrazyflieError(
            f"the Kalman estimator did not converge in {self._setup.estimator_timeout_s} s "
            f"(position variances {history[-1].tolist() if len(history) else 'not logged'}): "
            "are mocap poses being forwarded?"
        )

    def forward_pose(self, pose: Pose) -> None:
        """Send one mocap pose to the estimator (``send_extpose``), from any thread; a
        pose that arrives while not connected is dropped."""
        if self._scf is None:
            return
        x, y, z = pose.position_m
        qx, qy, qz, qw = pose.quat_xyzw
        self.cf.extpos.send_extpose(x, y, z, qx, qy, qz, qw)
        self.extpose_delays_ms.append((self._now_s() - pose.stamp_s) * 1000.0)

    # Vehicle.

    def arm(self) -> None:
        """Arm (streaming: start the emergency-stop keep-alive first) and check the
        supervisor agrees.

        Raises:
            CrazyflieError: still not armed after 1 s.
        """
        self._closing.clear()
        streaming = self._setup.trajectory == "stream"
        if streaming and self._keepalive is None:  # from now on it stops if this process dies
            self._keepalive = threading.Thread(target=self._keep_alive, daemon=True)
            self._keepalive.start()
        self.cf.supervisor.send_arming_request(True)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            if self.telemetry().armed:
                return
            time.sleep(0.02)
        raise CrazyflieError("the Crazyflie did not arm (supervisor.info shows it unarmed)")

    def takeoff(self, height_m: float, duration_s: float) -> None:
        """High-level take-off to the absolute height ``height_m``."""
        self.cf.commander.send_notify_setpoint_stop()
        self.cf.high_level_commander.takeoff(height_m, duration_s)

    def land(self, duration_s: float) -> None:
        """High-level landing to the floor where the vehicle is (streaming ends first)."""
        self.cf.commander.send_notify_setpoint_stop()
        self.cf.high_level_commander.land(0.0, duration_s)

    def send_setpoint(self, setpoint: FullStateSetpoint) -> None:
        """Stream one full-state setpoint."""
        rates = setpoint.body_rates_radps  # cflib's "* 1000" makes them mrad/s on the wire
        self.cf.commander.send_full_state_setpoint(
            setpoint.position_m,
            setpoint.velocity_mps,
            setpoint.acceleration_mps2,
            setpoint.quat_xyzw,
            float(rates[0]),
            float(rates[1]),
            float(rates[2]),
        )
        self.setpoint_stamps_s.append(self._now_s())

    def fly_plan(self, plan: PiecewisePolynomial) -> None:
        """Upload ``plan``'s Poly4D pieces to the trajectory memory and start it now.

        Two halves of the memory take turns, so the trajectory being flown is never
        overwritten. Streaming, if any, ends first (the high-level commander takes over).

        Raises:
            CrazyflieError: the plan does not fit half the memory.
            LinkError: the upload failed or did not finish within ``UPLOAD_TIMEOUT_S`` (the
                vehicle flies on the plan it had).
        """
        if len(plan.pieces) * POLY4D_BYTES > TRAJECTORY_HALF_BYTES:
            raise CrazyflieError(f"a plan of {len(plan.pieces)} pieces does not fit the memory")
        if self._trajectory_memory is None:
            (self._trajectory_memory,) = self.cf.mem.get_mems(MemoryElement.TYPE_TRAJ)[:1]
        memory = self._trajectory_memory
        self._trajectory_slot ^= 1
        offset = self._trajectory_slot * TRAJECTORY_HALF_BYTES
        memory.trajectory = [
            Poly4D(piece.duration_s, *(Poly4D.Poly(list(row)) for row in piece.coeffs))
            for piece in plan.pieces
        ]
        finished, failed = threading.Event(), threading.Event()
        memory.write_data(lambda *_: finished.set(), lambda *_: failed.set(), start_addr=offset)
        if not finished.wait(UPLOAD_TIMEOUT_S) or failed.is_set():
            raise LinkError(f"the trajectory upload did not finish within {UPLOAD_TIMEOUT_S} s")
        commander = self.cf.high_level_commander
        trajectory_id = 1 + self._trajectory_slot
        commander.define_trajectory(trajectory_id, offset, len(plan.pieces))
        commander.start_trajectory(trajectory_id, 1.0, relative_position=False)

    def stop(self) -> None:
        """Motors off."""
        self.cf.commander.send_stop_setpoint()

    def emergency_stop(self) -> None:
        """Motors off and locked until a reboot."""
        self.cf.supervisor.send_emergency_stop()

    def state(self) -> VehicleState:
        """The latest state estimate."""
        with self._lock:
            latest = self._latest
            return VehicleState(
                stamp_s=latest.state_stamp_s,
                position_m=latest.position_m,
                velocity_mps=latest.velocity_mps,
                quat_xyzw=latest.quat_xyzw,
                body_rates_radps=latest.body_rates_radps,
            )

    def telemetry(self) -> Telemetry:
        """Battery, supervisor flags and link quality."""
        with self._lock:
            bits = self._latest.supervisor
            battery_v = self._latest.battery_v

        def flag(name: str) -> bool:
            return bool(bits >> SUPERVISOR_BITS[name] & 1)

        return Telemetry(
            battery_v=battery_v,
            armed=flag("armed"),
            flying=flag("flying"),
            tumbled=flag("tumbled"),
            locked=flag("locked") or flag("crashed"),
            link_quality=self.link_quality,
        )

    @property
    def supervisor_info(self) -> int:
        """The latest ``supervisor.info`` bit field."""
        with self._lock:
            return self._latest.supervisor

    @property
    def telemetry_age_s(self) -> float:
        """Time since the last health telemetry (inf before any)."""
        with self._lock:
            stamp = self._latest.health_stamp_s
        return float("inf") if stamp < 0 else self._now_s() - stamp


def _check_dongle(uri: str) -> None:
    """Fail at once, with what to check, when no Crazyradio can be opened (cflib would
    try and log a traceback on every connection attempt)."""
    try:
        serials = crazyradio.get_serials()
    except Exception as error:  # pyusb's: no backend, or the device may not be read
        raise CrazyflieError(
            f"a Crazyradio for {uri} cannot be opened ({_first_line(error)}): may this user "
            "open it (Bitcraze's udev rules for the Crazyradio)?"
        ) from None
    if not serials:
        raise CrazyflieError(f"no Crazyradio dongle found for {uri}: is it plugged in?")


def keep_cflib_logs(debug: bool) -> None:
    """Send cflib's own log lines (a warning with a traceback on every failed connection)
    to the cache's ``cflib.log`` instead of the terminal, or with ``debug`` to the terminal
    too."""
    path = cache_root() / "cflib.log"
    path.parent.mkdir(parents=True, exist_ok=True)
    logger = logging.getLogger("cflib")
    logger.propagate = debug
    if not any(isinstance(h, logging.FileHandler) for h in logger.handlers):
        handler = logging.FileHandler(path)
        handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
        logger.addHandler(handler)
    logger.setLevel(logging.DEBUG if debug else logging.INFO)


def _first_line(error: BaseException) -> str:
    """An exception's message up to its first line break (cflib's carry tracebacks)."""
    message = str(error).strip()
    return message.splitlines()[0] if message else type(error).__name__


def _cache_dir() -> str:
    """cflib's TOC cache (so the next connection is faster)."""
    path = cache_root() / "cflib-toc"
    path.mkdir(parents=True, exist_ok=True)
    return str(path)
