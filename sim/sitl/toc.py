"""The simulated Crazyflie's log and parameter tables of contents (TOCs).

A realistic subset of the firmware's groups and names with the firmware's types. The
CRC of a TOC is the CRC-32 of its elements as sent, so it changes whenever the TOC does
and cflib's TOC cache (keyed by it) never serves a stale table.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

from sim.stabilizer.stabilizer import parameter_defaults

LOG_TYPE_IDS = {
    "uint8": 1,
    "uint16": 2,
    "uint32": 3,
    "int8": 4,
    "int16": 5,
    "int32": 6,
    "float": 7,
    "fp16": 8,
}
"""Log TOC type ids (``log.h``)."""
PARAM_TYPE_IDS = {
    "int8": 0x00,
    "int16": 0x01,
    "int32": 0x02,
    "float": 0x06,
    "uint8": 0x08,
    "uint16": 0x09,
    "uint32": 0x0A,
}
"""Parameter TOC type ids (``param.h``)."""
PARAM_READ_ONLY = 0x40
STRUCT_FORMATS = {
    "uint8": "<B",
    "uint16": "<H",
    "uint32": "<I",
    "int8": "<b",
    "int16": "<h",
    "int32": "<i",
    "float": "<f",
    "fp16": "<e",
}
LOG_FORMATS = {type_id: STRUCT_FORMATS[name] for name, type_id in LOG_TYPE_IDS.items()}
"""Struct format of each log type id (a log block names its variables' types by id)."""


@dataclass(frozen=True)
class Entry:
    """One TOC entry: ``group.name`` of type ``ctype``."""

    group: str
    name: str
    ctype: str
    read_only: bool = False

    @property
    def full_name(self) -> str:
        """``group.name``."""
        return f"{self.group}.{self.name}"

    @property
    def struct_format(self) -> str:
        """The value's little-endian struct format."""
        return STRUCT_FORMATS[self.ctype]


class Toc:
    """A TOC: entries by 16-bit id (their index), element bytes and CRC."""

    def __init__(self, entries: tuple[Entry, ...], type_ids: dict[str, int]) -> None:
        self.entries = entries
        self._type_ids = type_ids
        self._ids = {entry.full_name: index for index, entry in enumerate(entries)}
        self.crc32 = zlib.crc32(b"".join(self.element(index) for index in range(len(entries))))

    def __len__(self) -> int:
        return len(self.entries)

    def id_of(self, full_name: str) -> int:
        """The id of ``group.name``.

        Raises:
            KeyError: no such entry.
        """
        return self._ids[full_name]

    def element(self, index: int) -> bytes:
        """The TOC element as the firmware sends it: type byte, group, NUL, name, NUL."""
        entry = self.entries[index]
        type_byte = self._type_ids[entry.ctype] | (PARAM_READ_ONLY if entry.read_only else 0)
        return bytes([type_byte]) + entry.group.encode() + b"\0" + entry.name.encode() + b"\0"

    def info(self) -> bytes:
        """Entry count (u16) and CRC (u32), the V2 TOC info reply after its command byte."""
        return struct.pack("<HI", len(self.entries), self.crc32)


def _entries(group: str, ctype: str, names: str, read_only: bool = False) -> tuple[Entry, ...]:
    return tuple(Entry(group, name, ctype, read_only) for name in names.split())


LOG_TOC = Toc(
    (
        *_entries("stateEstimate", "float", "x y z vx vy vz ax ay az roll pitch yaw qx qy qz qw"),
        *_entries("stateEstimateZ", "int16", "x y z rateRoll ratePitch rateYaw"),
        *_entries("kalman", "float", "varPX varPY varPZ"),
        *_entries("pm", "float", "vbat"),
        *_entries("pm", "uint16", "vbatMV"),
        *_entries("pm", "uint8", "batteryLevel"),
        *_entries("pm", "int8", "state"),
        *_entries("supervisor", "uint16", "info"),
        *_entries("sys", "uint8", "canfly isFlying isTumbled"),
        *_entries("stabilizer", "float", "roll pitch yaw thrust"),
        *_entries("motor", "uint16", "m1 m2 m3 m4"),
        *_entries("ctrltarget", "float", "x y z vx vy vz yaw"),
        *_entries("controller", "float", "roll pitch yaw rollRate pitchRate yawRate"),
        *_entries("gyro", "float", "x y z"),
        *_entries("acc", "float", "x y z"),
        *_entries("posCtl", "float", "targetVX targetVY targetVZ targetX targetY targetZ"),
        *_entries("locSrv", "float", "x y z qx qy qz qw"),
        *_entries("radio", "uint8", "rssi isConnected"),
    ),
    LOG_TYPE_IDS,
)

CONTROLLER_DEFAULTS = parameter_defaults()
"""The stabilizer's parameters with their defaults, read once."""
_UINT16_CONTROLLER_PARAMS = ("posCtlPid.thrustBase", "posCtlPid.thrustMin")
_INT8_CONTROLLER_PARAMS = ("pid_attitude.attFiltEn", "pid_rate.rateFiltEn")

DECK_DRIVERS = (
    "bcAI",
    "bcColorLedBot",
    "bcColorLedTop",
    "bcDWM1000",
    "bcFlow",
    "bcFlow2",
    "bcLedRing",
    "bcLighthouse4",
    "bcLoco",
    "bcMultiranger",
    "bcUSD",
    "bcZRanger",
    "bcZRanger2",
)
"""The deck drivers whose ``deck.NAME`` flag the simulated firmware lists, as a firmware
built with them does: 1 for the deck attached (the AI-deck), 0 for the others. The PC
client reads several of them when it connects (its flight, Lighthouse, Loco-positioning
and LED tabs) and fails on a missing one."""
PARAM_DEFAULTS: dict[str, float | int] = {
    "stabilizer.estimator": 0,  # any: the complementary filter, which ignores external poses
    "stabilizer.controller": 0,  # any: PID
    "stabilizer.stop": 0,
    "kalman.resetEstimation": 0,
    "kalman.initialX": 0.0,
    "kalman.initialY": 0.0,
    "kalman.initialZ": 0.0,
    "kalman.initialYaw": 0.0,
    "locSrv.extPosStdDev": 0.01,
    "locSrv.extQuatStdDev": 4.5e-3,
    "commander.enHighLevel": 1,
    "hlCommander.vtoff": 0.5,
    "hlCommander.vland": 0.2,
    "supervisor.tmblChckEn": 1,
    "pm.lowVoltage": 3.2,
    "pm.criticalLowVoltage": 3.0,
    "ring.effect": 6,
    "cpu.flash": 1024,
    "cpu.id0": 0x0031_0043,
    **{f"deck.{driver}": int(driver == "bcAI") for driver in DECK_DRIVERS},
    "firmware.revision0": 0x2A18_FC29,
    "firmware.modified": 0,
    **{
        name: int(value) if name in _UINT16_CONTROLLER_PARAMS + _INT8_CONTROLLER_PARAMS else value
        for name, value in CONTROLLER_DEFAULTS.items()
    },
}
"""Every parameter's value at boot, by ``group.name`` (the controllers' from
:func:`sim.stabilizer.stabilizer.parameter_defaults`)."""


def _controller_entries() -> tuple[Entry, ...]:
    """The controllers' parameters with the firmware's types (float but four)."""
    names = [name for name in CONTROLLER_DEFAULTS if name != "stabilizer.controller"]
    entries = []
    for name in names:
        group, _, key = name.partition(".")
        entries.append(Entry(group, key, _controller_param_type(name)))
    return tuple(entries)


def _controller_param_type(name: str) -> str:
    if name in _UINT16_CONTROLLER_PARAMS:
        return "uint16"
    return "int8" if name in _INT8_CONTROLLER_PARAMS else "float"


PARAM_TOC = Toc(
    (
        *_entries("stabilizer", "uint8", "estimator controller stop"),
        *_entries("kalman", "uint8", "resetEstimation"),
        *_entries("kalman", "float", "initialX initialY initialZ initialYaw"),
        *_entries("locSrv", "float", "extPosStdDev extQuatStdDev"),
        *_entries("commander", "uint8", "enHighLevel"),
        *_entries("hlCommander", "float", "vtoff vland"),
        *_entries("supervisor", "uint8", "tmblChckEn"),
        *_entries("pm", "float", "lowVoltage criticalLowVoltage"),
        *_controller_entries(),
        *_entries("ring", "uint8", "effect"),
        *_entries("cpu", "uint16", "flash", read_only=True),
        *_entries("cpu", "uint32", "id0", read_only=True),
        *_entries("deck", "uint8", " ".join(DECK_DRIVERS), read_only=True),
        *_entries("firmware", "uint32", "revision0", read_only=True),
        *_entries("firmware", "uint8", "modified", read_only=True),
    ),
    PARAM_TYPE_IDS,
)
