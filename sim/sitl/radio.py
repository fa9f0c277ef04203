"""The simulated Crazyflie's radio: a UDP peer that unmodified cflib connects to.

``udp://HOST:PORT`` carries one CRTP packet per datagram. Every request cflib makes
while connecting gets exactly the reply the firmware sends (cflib's UDP link never
resends, so one missing reply stalls it forever), as cflib's sources (``cflib/crtp/
udpdriver.py``, ``cflib/crazyflie/toc*.py``, ``param.py``, ``log.py``) expect it. Replies go
to the address a request came from. The services:

- link (port 15): echo, the "Bitcraze Crazyflie" source string, and the scan probe;
- platform (13): protocol version 12, firmware version, device type "CF21", legacy
  arming and crash recovery;
- log (5): the TOC, blocks created, started at their period, stopped and deleted, data
  sent at the requested period with the 24-bit millisecond timestamp; each client has
  blocks of its own (every cflib numbers them from 1), each sent only to it (a shared
  table sent two clients each other's blocks: short packets and wrong values);
- parameters (2): the TOC, reads, writes (echoed), set by name, default values;
- memory (4): one trajectory memory (4096 bytes) for Poly4D pieces;
- localization (6): ``extpos``, ``extpose``, emergency stop and its watchdog;
- commanders (3, 7, 8): the stop, full-state, position, velocity and hover setpoints,
  notify-setpoint-stop, and the high-level takeoff, land, go_to, stop, define and
  start trajectory;
- supervisor (9): state bits, arming, crash recovery, emergency stop and its watchdog;
- console (0): the firmware's messages.

Faults: ``radio-loss`` drops that share of the setpoint, pose and log-data packets
(what the radio's retries would not save); ``link-loss`` drops every packet both ways;
``battery-low`` lowers the battery voltage.
"""

from __future__ import annotations

import math
import select
import socket
import struct
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zmq

from flight.faults import FaultSchedule
from flight.types import FullStateSetpoint
from sim.sitl.crtp import MAX_PAYLOAD_BYTES, Packet, Port, decompress_quaternion
from sim.sitl.firmware import SUPERVISOR_BITS, SimFirmware
from sim.sitl.toc import LOG_FORMATS, LOG_TOC, PARAM_DEFAULTS, PARAM_TOC, Toc
from sim.stabilizer.setpoint import hover_setpoint, position_setpoint, velocity_setpoint

PROTOCOL_VERSION = 12
FIRMWARE_VERSION = "2025.02+sitl"
DEVICE_TYPE = "CF21"
LINK_SOURCE = b"Bitcraze Crazyflie".ljust(MAX_PAYLOAD_BYTES, b"\0")
LOG_MAX_BLOCKS = 16
LOG_MAX_OPS = 128
LOG_MAX_BYTES = 26
ENOENT, E2BIG, ENOMEM, EEXIST = 2, 7, 12, 17
TRAJECTORY_MEMORY_TYPE = 0x12
LOSSY_PORTS = (Port.COMMANDER, Port.GENERIC_COMMANDER, Port.LOCALIZATION)
IDLE_WAIT_S = 0.05
PEER_SILENT_S = 2.0  # a client silent this long, with another heard since, has gone
Peer = tuple[str, int]
STREAMED_SETPOINTS = (6, 7, 8, 10)  # full state, position, velocity, hover
SENT_POSES_KEPT = 512
FRAME_STAMP = struct.Struct("<12xd")
"""A mocap frame's send time on the frames socket: its packed position (3 floats, the
key), then the monotonic send time."""
MALFORMED = (ValueError, IndexError, KeyError, struct.error, UnicodeDecodeError, OverflowError)
"""What decoding a malformed packet raises (too long, truncated, a field out of range)."""
SO_TIMESTAMPNS = 35  # Linux (asm-generic/socket.h): the kernel stamps each datagram
TIMESPEC = struct.Struct("qq")
DEG = math.pi / 180.0


@dataclass
class LogBlock:
    """A log block: its variables (TOC id, fetch type id) and its period."""

    variables: list[tuple[int, int]] = field(default_factory=list)
    period_s: float = 0.0
    next_due_s: float = math.inf

    @property
    def size_bytes(self) -> int:
        return sum(struct.calcsize(LOG_FORMATS[kind]) for _, kind in self.variables)


class RadioLink:
    """Serves one simulated Crazyflie on a UDP port until stopped."""

    def __init__(
        self,
        firmware: SimFirmware,
        lock: threading.Lock,
        host: str,
        port: int,
        faults: FaultSchedule,
        rng: np.random.Generator,
        frames: zmq.Socket[Any] | None = None,
    ) -> None:
        """``frames`` (a PULL socket) brings the mocap stand-in's send time of every pose,
        keyed by its position's float32 bytes: matched against the ``extpose`` packets
        that carry the same pose, it gives the mocap-to-extpose latency."""
        self._firmware = firmware
        self._frames = frames
        self._sent_poses: OrderedDict[bytes, float] = OrderedDict()
        self.setpoint_arrivals_s: list[float] = []
        """Host times at which streamed setpoints arrived (the kernel's receive stamps, so
        the simulator's own scheduling does not show as a gap in the flight's stream)."""
        self.extpose_latencies: list[tuple[float, float]] = []
        """(host time, ms from the mocap frame's sending) of each matched ``extpose``."""
        self._lock = lock
        self._faults = faults
        self._rng = rng
        self._socket = stamped_socket(host, port)
        self._arrived_s = 0.0
        self._client: Peer | None = None
        self.last_packet_s: float | None = None
        """When the last packet of a link arrived (host monotonic clock; None: none yet)."""
        self._peers: dict[Peer, dict[int, LogBlock]] = {}
        """Each client's log blocks (every cflib numbers its own from 1)."""
        self._heard_s: dict[Peer, float] = {}
        self.counters = {
            "packets_in": 0,
            "packets_lost": 0,
            "packets_malformed": 0,
            "frames_malformed": 0,
            "toc_items_sent": 0,
            "log_packets": 0,
        }
        self.last_malformed = ""
        """The last malformed packet's error (for the log)."""
        """What the link has seen (for tests and ``status``)."""
        self._handlers: dict[int, Callable[[Packet, float], list[Packet]]] = {
            Port.LINK: self._link,
            Port.PLATFORM: self._platform,
            Port.LOG: self._log,
            Port.PARAM: self._param,
            Port.MEM: self._memory,
            Port.LOCALIZATION: self._localization,
            Port.COMMANDER: self._legacy_commander,
            Port.GENERIC_COMMANDER: self._generic_commander,
            Port.HIGH_LEVEL: self._high_level,
            Port.SUPERVISOR: self._supervisor,
        }

    @property
    def address(self) -> tuple[str, int]:
        """The bound host and port."""
        host, port = self._socket.getsockname()[:2]
        return str(host), int(port)

    def serve(self, stop: threading.Event) -> None:
        """Answer packets and send log data until ``stop`` is set; then close the socket."""
        try:
            while not stop.is_set():
                now = time.monotonic()
                due = [b.next_due_s for blocks in self._peers.values() for b in blocks.values()]
                due_s = min([now + IDLE_WAIT_S, *due])
                wait_s = max(0.0, due_s - now)
                readable, _, _ = select.select([self._socket], [], [], wait_s)
                if readable:
                    datagram, sender, self._arrived_s = receive_stamped(self._socket)
                    self._receive(datagram, sender)
                self._send_logs()
                self._send_console()
        finally:
            self._socket.close()

    def _now_s(self) -> float:
        return self._firmware.physics.time_s

    def _faulty(self, kind: str) -> bool:
        fault = self._faults.active(kind, self._now_s())
        if fault is None:
            return False
        return kind == "link-loss" or self._rng.uniform(0.0, 100.0) < fault.number("percent")

    def _send(self, packet: Packet, peer: Peer | None = None) -> None:
        """To ``peer``, by default the client heard last (unless the link is lost)."""
        peer = peer or self._client
        if peer is not None and not self._faulty("link-loss"):
            self._socket.sendto(packet.encode(), peer)

    def _receive(self, datagram: bytes, sender: tuple[str, int]) -> None:
        """One datagram; a malformed one (too long, truncated, out of range) is counted in
        ``packets_malformed`` and dropped, as the firmware drops what it cannot decode."""
        try:
            self._handle(datagram, sender)
        except MALFORMED as error:
            self.counters["packets_malformed"] += 1
            self.last_malformed = f"{type(error).__name__}: {error}"

    def _handle(self, datagram: bytes, sender: tuple[str, int]) -> None:
        if not datagram:
            return
        packet = Packet.decode(datagram)
        if packet.port == Port.LINK and packet.channel == 3:  # a scan's or an idle link's
            self._heard_s[sender] = time.monotonic()  # null packet: it is still there
            self._socket.sendto(Packet(Port.LINK, 3, b"").encode(), sender)
            return
        if self._faulty("link-loss") or (packet.port in LOSSY_PORTS and self._faulty("radio-loss")):
            self.counters["packets_lost"] += 1
            return
        self._client = sender
        self.last_packet_s = self._heard_s[sender] = time.monotonic()
        self.counters["packets_in"] += 1
        handler = self._handlers.get(packet.port)
        if handler is None or (not packet.data and packet.port != Port.LINK):
            return
        with self._lock:
            replies = handler(packet, self._now_s())
        for reply in replies:
            self._socket.sendto(reply.encode(), sender)

    # Link and platform.

    def _link(self, packet: Packet, now_s: float) -> list[Packet]:
        if packet.channel == 0:
            return [packet]  # echo
        if packet.channel == 1:
            return [Packet(Port.LINK, 1, LINK_SOURCE)]
        return []

    def _platform(self, packet: Packet, now_s: float) -> list[Packet]:
        command = packet.data[0]
        if packet.channel == 1:
            answers = {
                0: struct.pack("<i", PROTOCOL_VERSION),
                1: FIRMWARE_VERSION.encode(),
                2: DEVICE_TYPE.encode(),
            }
            return [Packet(Port.PLATFORM, 1, bytes([command]) + answers.get(command, b""))]
        if packet.channel == 0 and command == 1 and len(packet.data) >= 2:
            success, armed = self._firmware.arm(bool(packet.data[1]), now_s)
            return [Packet(Port.PLATFORM, 0, bytes([1, success, armed]))]
        if packet.channel == 0 and command == 2:
            success, recovered = self._firmware.recover(now_s)
            return [Packet(Port.PLATFORM, 0, bytes([2, success, recovered]))]
        return [packet]

    # TOCs, log and parameters.

    def _toc(self, port: Port, toc: Toc, packet: Packet, info_tail: bytes = b"") -> list[Packet]:
        command = packet.data[0]
        if command == 3:  # CMD_TOC_INFO_V2
            return [Packet(port, 0, bytes([3]) + toc.info() + info_tail)]
        if command == 2 and len(packet.data) >= 3:  # CMD_TOC_ITEM_V2
            index = struct.unpack_from("<H", packet.data, 1)[0]
            if index >= len(toc):
                return []
            self.counters["toc_items_sent"] += 1
            return [Packet(port, 0, packet.data[:3] + toc.element(index))]
        return []

    def _log(self, packet: Packet, now_s: float) -> list[Packet]:
        if packet.channel == 0:
            return self._toc(Port.LOG, LOG_TOC, packet, bytes([LOG_MAX_BLOCKS, LOG_MAX_OPS]))
        if packet.channel != 1:
            return []
        command, data = packet.data[0], packet.data
        block_id = data[1] if len(data) > 1 else 0
        status = 0
        blocks = self._peers.setdefault(self._sender(), {})
        if command in (6, 7):  # create, append (V2)
            status = self._define_block(blocks, command == 6, block_id, data[2:])
        elif command in (3, 8):  # start (period in 10 ms), start V2 (period in ms)
            block = blocks.get(block_id)
            if block is None:
                status = ENOENT
            else:
                period_ms = data[2] * 10 if command == 3 else struct.unpack_from("<H", data, 2)[0]
                block.period_s = max(period_ms, 1) / 1000.0
                block.next_due_s = time.monotonic() + block.period_s
        elif command == 4:  # stop
            block = blocks.get(block_id)
            status = ENOENT if block is None else 0
            if block is not None:
                block.next_due_s = math.inf
        elif command == 2:  # delete
            status = 0 if blocks.pop(block_id, None) is not None else ENOENT
        elif command == 5:  # reset
            blocks.clear()
        else:
            return []
        return [Packet(Port.LOG, 1, bytes([command, block_id, status]))]

    def _define_block(
        self, blocks: dict[int, LogBlock], create: bool, block_id: int, items: bytes
    ) -> int:
        if create:
            if block_id in blocks:
                return EEXIST
            if len(blocks) >= LOG_MAX_BLOCKS:
                return ENOMEM
            block = LogBlock()
        elif block_id in blocks:
            block = blocks[block_id]
        else:
            return ENOENT
        variables = list(block.variables)
        for offset in range(0, len(items) - 2, 3):
            kind, toc_id = items[offset] & 0x0F, struct.unpack_from("<H", items, offset + 1)[0]
            if toc_id >= len(LOG_TOC) or kind not in LOG_FORMATS:
                return ENOENT
            variables.append((toc_id, kind))
        candidate = LogBlock(variables)
        if candidate.size_bytes > LOG_MAX_BYTES:
            return E2BIG
        blocks[block_id] = candidate
        return 0

    def _sender(self) -> Peer:
        assert self._client is not None  # set for every packet before its handler runs
        return self._client

    def _send_logs(self) -> None:
        """Each client's due log blocks, to that client; the blocks of a client silent for
        ``PEER_SILENT_S`` while another was heard are dropped (its link closed; the one
        heard last keeps them through a lost link)."""
        wall_s = time.monotonic()
        silent = [p for p, heard_s in self._heard_s.items() if wall_s - heard_s > PEER_SILENT_S]
        for peer in [p for p in silent if p != self._client]:
            self._peers.pop(peer, None)
            self._heard_s.pop(peer)
        due = [
            (peer, i, b)
            for peer, blocks in self._peers.items()
            for i, b in blocks.items()
            if b.next_due_s <= wall_s
        ]
        if not due:
            return
        with self._lock:
            now_s = self._now_s()
            values = self._firmware.log_values(now_s)
        stamp_ms = int(now_s * 1000.0) & 0xFFFFFF
        for peer, block_id, block in due:
            block.next_due_s += block.period_s
            if block.next_due_s < wall_s:  # fell behind: skip, keep the cadence
                block.next_due_s = wall_s + block.period_s
            if self._faulty("radio-loss"):
                self.counters["packets_lost"] += 1
                continue
            payload = bytes([block_id]) + stamp_ms.to_bytes(3, "little")
            for toc_id, kind in block.variables:
                payload += _pack(
                    LOG_FORMATS[kind], values.get(LOG_TOC.entries[toc_id].full_name, 0)
                )
            self.counters["log_packets"] += 1
            self._send(Packet(Port.LOG, 2, payload), peer)

    def _param(self, packet: Packet, now_s: float) -> list[Packet]:
        data = packet.data
        if packet.channel == 0:
            return self._toc(Port.PARAM, PARAM_TOC, packet)
        if packet.channel in (1, 2) and len(data) >= 2:
            param_id = struct.unpack_from("<H", data)[0]
            if param_id >= len(PARAM_TOC):
                return [Packet(Port.PARAM, packet.channel, data[:2] + bytes([ENOENT]))]
            entry = PARAM_TOC.entries[param_id]
            if packet.channel == 1:
                value = _pack(entry.struct_format, self._firmware.params[entry.full_name])
                return [Packet(Port.PARAM, 1, data[:2] + b"\0" + value)]
            if entry.read_only:
                return []  # the firmware does not answer writes to read-only parameters
            size = struct.calcsize(entry.struct_format)
            if len(data) < 2 + size:
                return []
            value = struct.unpack_from(entry.struct_format, data, 2)[0]
            self._firmware.set_param(entry.full_name, value, now_s)
            return [Packet(Port.PARAM, 2, data[: 2 + size])]
        if packet.channel == 3 and data[0] == 0:  # set by name
            return self._set_by_name(data, now_s)
        if packet.channel == 3 and data[0] == 8 and len(data) >= 3:  # default value V2
            param_id = struct.unpack_from("<H", data, 1)[0]
            if param_id >= len(PARAM_TOC):
                return [Packet(Port.PARAM, 3, data[:3] + bytes([ENOENT]))]
            entry = PARAM_TOC.entries[param_id]
            value = _pack(entry.struct_format, PARAM_DEFAULTS[entry.full_name])
            return [Packet(Port.PARAM, 3, data[:3] + b"\0" + value)]
        return []

    def _set_by_name(self, data: bytes, now_s: float) -> list[Packet]:
        parts = data[1:].split(b"\0", 2)
        if len(parts) < 3 or not parts[2]:
            return []
        name = f"{parts[0].decode(errors='replace')}.{parts[1].decode(errors='replace')}"
        echo = data[: len(parts[0]) + len(parts[1]) + 3]
        try:
            entry = PARAM_TOC.entries[PARAM_TOC.id_of(name)]
        except KeyError:
            return [Packet(Port.PARAM, 3, echo + bytes([ENOENT]))]
        raw = parts[2][1:]
        if entry.read_only or len(raw) < struct.calcsize(entry.struct_format):
            return [Packet(Port.PARAM, 3, echo + bytes([ENOENT]))]
        self._firmware.set_param(name, struct.unpack_from(entry.struct_format, raw)[0], now_s)
        return [Packet(Port.PARAM, 3, echo + b"\0")]

    # Memory.

    def _memory(self, packet: Packet, now_s: float) -> list[Packet]:
        data = packet.data
        if packet.channel == 0:
            if data[0] == 1:  # number of memories
                return [Packet(Port.MEM, 0, bytes([1, 1]))]
            if data[0] == 2 and len(data) >= 2:  # details
                if data[1] != 0:
                    return [Packet(Port.MEM, 0, data[:2])]
                size = struct.pack("<I", len(self._firmware.trajectory_memory))
                return [
                    Packet(Port.MEM, 0, bytes([2, 0, TRAJECTORY_MEMORY_TYPE]) + size + bytes(8))
                ]
            return []
        if len(data) < 5:
            return []
        memory_id, address = struct.unpack_from("<BI", data)
        header = data[:5]
        if packet.channel == 1 and len(data) >= 6:
            status, content = self._firmware.read_memory(address, data[5])
            return [Packet(Port.MEM, 1, header + bytes([status]) + content)]
        if packet.channel == 2:
            status = self._firmware.write_memory(address, data[5:]) if memory_id == 0 else ENOENT
            return [Packet(Port.MEM, 2, header + bytes([status]))]
        return []

    # Localization, commanders and supervisor.

    def link_stats(self) -> dict[str, float | int | None]:
        """The setpoint stream and the mocap forwarding as they arrived here since the last
        :meth:`clear_stats`: rate and gaps, and the latency of the poses forwarded while
        the setpoints streamed (the navigation, not the start-up; with uploaded plans,
        where nothing streams, of every pose forwarded)."""
        arrivals = np.array(self.setpoint_arrivals_s)
        gaps_ms = np.diff(arrivals) * 1000.0
        first, last = (arrivals[0], arrivals[-1]) if len(arrivals) else (-np.inf, np.inf)
        latencies = np.array([ms for t, ms in self.extpose_latencies if first <= t <= last])
        span_s = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else 0.0
        return {
            "setpoints": len(arrivals),
            "setpoint_rate_hz": (len(arrivals) - 1) / span_s if span_s else None,
            "setpoint_gap_median_ms": float(np.median(gaps_ms)) if len(gaps_ms) else None,
            "setpoint_gap_p99_ms": float(np.percentile(gaps_ms, 99)) if len(gaps_ms) else None,
            "setpoint_gap_max_ms": float(gaps_ms.max()) if len(gaps_ms) else None,
            "setpoint_gap_max_after_s": float(arrivals[gaps_ms.argmax()] - first)
            if len(gaps_ms)
            else None,
            "extposes_matched": len(latencies),
            "packets_malformed": self.counters["packets_malformed"],
            "mocap_to_extpose_p99_ms": float(np.percentile(latencies, 99))
            if len(latencies)
            else None,
        }

    def clear_stats(self) -> None:
        """Start the link statistics afresh."""
        self.setpoint_arrivals_s = []
        self.extpose_latencies = []

    def _drain_frames(self) -> None:
        while self._frames is not None:
            try:
                message = self._frames.recv(zmq.NOBLOCK)
            except zmq.Again:
                return
            if len(message) != FRAME_STAMP.size:  # not the mocap stand-in's: dropped, counted
                self.counters["frames_malformed"] += 1
                continue
            key, sent_s = message[:12], FRAME_STAMP.unpack(message)[0]
            self._sent_poses[key] = sent_s
            while len(self._sent_poses) > SENT_POSES_KEPT:
                self._sent_poses.popitem(last=False)

    def _localization(self, packet: Packet, now_s: float) -> list[Packet]:
        data = packet.data
        if packet.channel == 1 and data[0] == 8 and len(data) >= 29:
            self._drain_frames()
            sent_s = self._sent_poses.get(bytes(data[1:13]))
            if sent_s is not None:
                arrived_s = self._arrived_s
                self.extpose_latencies.append((arrived_s, (arrived_s - sent_s) * 1000.0))
        if packet.channel == 0 and len(data) >= 12:
            self._firmware.external_pose(np.array(struct.unpack_from("<fff", data)), None)
        elif packet.channel == 1 and data[0] == 8 and len(data) >= 29:
            values = struct.unpack_from("<7f", data, 1)
            self._firmware.external_pose(np.array(values[:3]), np.array(values[3:]))
        elif packet.channel == 1 and data[0] == 3:
            self._firmware.emergency_stop(now_s)
        elif packet.channel == 1 and data[0] == 4:
            self._firmware.emergency_stop_watchdog(now_s)
        return []

    def _legacy_commander(self, packet: Packet, now_s: float) -> list[Packet]:
        if packet.channel == 0 and len(packet.data) >= 14:
            thrust = struct.unpack_from("<fffH", packet.data)[3]
            if thrust == 0:
                self._firmware.stop(now_s)
            else:
                self._firmware.console.append("CMD: attitude setpoints not simulated")
        return []

    def _generic_commander(self, packet: Packet, now_s: float) -> list[Packet]:
        data, firmware = packet.data, self._firmware
        if packet.channel == 1:
            if data[0] == 0:  # notify setpoint stop
                firmware.notify_setpoint_stop(now_s)
            return []
        kind = data[0]
        if kind in STREAMED_SETPOINTS:
            self.setpoint_arrivals_s.append(self._arrived_s)
        if kind == 0:
            firmware.stop(now_s)
        elif kind == 6 and len(data) == 29:
            firmware.stream(_full_state(data), now_s)
        elif kind == 7 and len(data) >= 17:
            x, y, z, yaw_deg = struct.unpack_from("<4f", data, 1)
            firmware.stream(position_setpoint((x, y, z), yaw_deg), now_s)
        elif kind == 8 and len(data) >= 17:
            vx, vy, vz, yaw_rate_degps = struct.unpack_from("<4f", data, 1)
            firmware.stream(velocity_setpoint((vx, vy, vz), yaw_rate_degps), now_s)
        elif kind == 10 and len(data) >= 17:
            vx, vy, yaw_rate_degps, z = struct.unpack_from("<4f", data, 1)
            firmware.stream(hover_setpoint(vx, vy, yaw_rate_degps, z), now_s)
        else:
            firmware.console.append(f"CMD: setpoint type {kind} not simulated")
        return []

    def _high_level(self, packet: Packet, now_s: float) -> list[Packet]:
        data, firmware = packet.data, self._firmware
        command = data[0]
        if command in (7, 8) and len(data) >= 15:  # takeoff 2, land 2
            _, _, height, yaw, use_current, duration = struct.unpack_from("<BBff?f", data)
            go = firmware.takeoff if command == 7 else firmware.land
            go(height, None if use_current else yaw, duration, now_s)
        elif command == 3:
            firmware.high_level_stop(now_s)
        elif command == 12 and len(data) >= 24:  # go_to 2
            _, _, relative, _, x, y, z, yaw, duration = struct.unpack_from("<BBBBfffff", data)
            firmware.go_to(np.array([x, y, z, yaw]), bool(relative), duration, now_s)
        elif command == 4 and len(data) >= 23:  # go_to (protocol < 8)
            _, _, relative, x, y, z, yaw, duration = struct.unpack_from("<BBBfffff", data)
            firmware.go_to(np.array([x, y, z, yaw]), bool(relative), duration, now_s)
        elif command == 13 and len(data) >= 10:  # start trajectory 2
            _, _, relative, relative_yaw, reverse, trajectory_id, scale = struct.unpack_from(
                "<BBBBBBf", data
            )
            firmware.start_trajectory(
                trajectory_id, scale, bool(relative), bool(relative_yaw), bool(reverse), now_s
            )
        elif command == 6 and len(data) >= 9:  # define trajectory
            _, trajectory_id, _, kind, offset, pieces = struct.unpack_from("<BBBBIB", data)
            firmware.define_trajectory(trajectory_id, kind, offset, pieces)
        elif command != 0:  # 0: the deprecated group mask
            firmware.console.append(f"HL: command {command} not simulated")
        return []

    def _supervisor(self, packet: Packet, now_s: float) -> list[Packet]:
        data, firmware = packet.data, self._firmware
        command = data[0]
        if packet.channel == 0:
            bits = firmware.supervisor_info(now_s)
            if command == 0x0C:
                return [Packet(Port.SUPERVISOR, 0, bytes([0x8C]) + struct.pack("<H", bits))]
            if 1 <= command <= len(SUPERVISOR_BITS):
                return [
                    Packet(Port.SUPERVISOR, 0, bytes([0x80 | command, bits >> (command - 1) & 1]))
                ]
            return []
        if command == 1 and len(data) >= 2:
            success, armed = firmware.arm(bool(data[1]), now_s)
            return [Packet(Port.SUPERVISOR, 1, bytes([0x81, success, armed]))]
        if command == 2:
            success, recovered = firmware.recover(now_s)
            return [Packet(Port.SUPERVISOR, 1, bytes([0x82, success, recovered]))]
        if command == 3:
            firmware.emergency_stop(now_s)
        elif command == 4:
            firmware.emergency_stop_watchdog(now_s)
        return []

    def _send_console(self) -> None:
        if not self._firmware.console:
            return
        with self._lock:
            lines, self._firmware.console[:] = list(self._firmware.console), []
        for line in lines:
            text = (line + "\n").encode()
            for start in range(0, len(text), MAX_PAYLOAD_BYTES):
                self._send(Packet(Port.CONSOLE, 0, text[start : start + MAX_PAYLOAD_BYTES]))


def _pack(fmt: str, value: float | int) -> bytes:
    if fmt[-1] in "fe":
        return struct.pack(fmt, float(value))
    bits = struct.calcsize(fmt) * 8
    integer = round(value)
    if fmt[-1].islower():
        integer = max(-(1 << (bits - 1)), min((1 << (bits - 1)) - 1, integer))
    else:
        integer = max(0, min((1 << bits) - 1, integer))
    return struct.pack(fmt, integer)


def _full_state(data: bytes) -> FullStateSetpoint:
    """Decode a full-state setpoint as the firmware does (mm, mm/s, mm/s^2, mrad/s)."""
    values = struct.unpack("<BhhhhhhhhhIhhh", data)
    position = np.array(values[1:4]) / 1000.0
    velocity = np.array(values[4:7]) / 1000.0
    acceleration = np.array(values[7:10]) / 1000.0
    quat = np.array(decompress_quaternion(values[10]))
    rates = np.array(values[11:14]) / 1000.0
    return FullStateSetpoint(position, velocity, acceleration, quat / np.linalg.norm(quat), rates)


def stamped_socket(host: str, port: int) -> socket.socket:
    """A UDP socket bound to ``host:port`` whose datagrams the kernel stamps on arrival."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, port))
    if sys.platform == "linux":
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    return sock


def receive_stamped(sock: socket.socket) -> tuple[bytes, tuple[str, int], float]:
    """The next datagram, its sender, and when it arrived on the monotonic clock (the
    kernel's stamp, so a busy reader does not move it; the read time where unstamped)."""
    datagram, ancillary, _, sender = sock.recvmsg(256, 64)
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(data) >= TIMESPEC.size:
            seconds, nanoseconds = TIMESPEC.unpack_from(data)
            age_s = time.time() - (seconds + nanoseconds * 1e-9)
            return datagram, sender, time.monotonic() - age_s
    return datagram, sender, time.monotonic()
