"""CRTP, the Crazyflie's packet protocol, as a UDP peer sees it: one packet per datagram.

A datagram is the header byte ``port << 4 | 0x0C | channel`` followed by at most 30
payload bytes, with no checksum (cflib's ``udpdriver``). The ports and channel numbers
are the firmware's (``crtp.h``, and each service's source).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

MAX_PAYLOAD_BYTES = 30
LINK_BITS = 0x0C
"""Bits 2-3 of the header; cflib sets them on every packet it sends."""


class Port(IntEnum):
    """CRTP ports (``crtp.h``)."""

    CONSOLE = 0
    PARAM = 2
    COMMANDER = 3
    MEM = 4
    LOG = 5
    LOCALIZATION = 6
    GENERIC_COMMANDER = 7
    HIGH_LEVEL = 8
    SUPERVISOR = 9
    PLATFORM = 13
    LINK = 15


@dataclass(frozen=True)
class Packet:
    """One CRTP packet."""

    port: int
    channel: int
    data: bytes

    def __post_init__(self) -> None:
        if len(self.data) > MAX_PAYLOAD_BYTES:
            raise ValueError(f"CRTP payload is at most 30 bytes, got {len(self.data)}")

    def encode(self) -> bytes:
        """The datagram of this packet."""
        return bytes([(self.port & 0x0F) << 4 | LINK_BITS | (self.channel & 0x03)]) + self.data

    @staticmethod
    def decode(datagram: bytes) -> Packet:
        """The packet in a datagram (at least the header byte).

        Raises:
            ValueError: the datagram is empty or longer than one packet.
        """
        if not datagram:
            raise ValueError("empty datagram")
        header = datagram[0]
        return Packet(header >> 4, header & 0x03, bytes(datagram[1:]))


def decompress_quaternion(packed: int) -> tuple[float, float, float, float]:
    """Unpack the firmware's 32-bit ``quatcompress`` format to ``(x, y, z, w)``.

    The two top bits index the largest component, which is rebuilt as positive from
    the unit norm; each other component is a sign bit and 9 bits of magnitude scaled
    by ``1/sqrt(2)``, in the order x, y, z, w with the largest skipped.
    """
    largest = packed >> 30
    components = [0.0] * 4
    squares = 0.0
    bits = packed
    for index in (3, 2, 1, 0):
        if index == largest:
            continue
        magnitude = (bits & 0x1FF) / 511.0 * math.sqrt(0.5)
        negative = (bits >> 9) & 1
        bits >>= 10
        components[index] = -magnitude if negative else magnitude
        squares += magnitude * magnitude
    components[largest] = math.sqrt(max(0.0, 1.0 - squares))
    x, y, z, w = components
    return x, y, z, w


def compress_quaternion(quat_xyzw: tuple[float, float, float, float]) -> int:
    """Pack a unit ``(x, y, z, w)`` quaternion into the firmware's 32-bit format."""
    norm = math.sqrt(sum(q * q for q in quat_xyzw))
    q = [value / norm for value in quat_xyzw]
    largest = max(range(4), key=lambda i: abs(q[i]))
    negate = q[largest] < 0.0
    packed = largest
    for index in range(4):
        if index == largest:
            continue
        negative = (q[index] < 0.0) != negate
        magnitude = min(511, round(511.0 * abs(q[index]) / math.sqrt(0.5)))
        packed = (packed << 10) | (int(negative) << 9) | magnitude
    return packed
