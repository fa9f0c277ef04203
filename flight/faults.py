"""Faults to inject: ``KIND[:key=value,...]``, e.g. ``mocap-dropout:at=5,ms=500``.

One specification and one behaviour per kind, for the three injectors: the in-process
sim (``sim.fly --fault``), the ``sim.sitl`` stand-ins (``--fault``, or at run time on
the control socket) and the perception worker (``flight.perception_worker --fault``,
the policy faults). Every fault takes ``at`` and ``ms`` (how long it lasts; without it,
until the end). ``at`` counts seconds from the start of the navigation, the first
waypoint asked for: in process the flight's start, in ``sim.sitl`` the first setpoint
or trajectory the vehicle gets after its take-off, in the worker its first waypoint
request. A fault injected at run time starts ``at`` seconds after it is injected (at
once by default). The other keys are the kind's own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

POLICY_STALL_S = 2.0
"""How late a ``policy-timeout`` answer comes (longer than the loop's decision timeout and
the remote policy's, so the decision is given up)."""
FAULTS: dict[str, tuple[str, dict[str, float | str | None], str]] = {
    "mocap-dropout": (
        "mocap",
        {"mode": "occluded"},
        "the rigid body is lost: occluded (frames go on without it) or silent (no frames)",
    ),
    "mocap-jump": (
        "mocap",
        {"dx": 0.5, "dy": 0.0, "dz": 0.0},
        "the reported pose jumps by dx, dy, dz m",
    ),
    "camera-freeze": ("camera", {}, "the camera keeps sending its last image"),
    "camera-disconnect": ("camera", {}, "the AI-deck drops its TCP clients and refuses new ones"),
    "radio-loss": (
        "radio",
        {"percent": 20.0},
        "that share of setpoint, pose and log packets is lost",
    ),
    "link-loss": ("radio", {}, "no packet gets through either way"),
    "battery-low": ("vehicle", {"volts": 0.5}, "the battery voltage drops by volts"),
    "policy-nan": ("policy", {}, "the network answers a non-finite waypoint"),
    "policy-timeout": (
        "policy",
        {},
        f"the network answers {POLICY_STALL_S:g} s late, after any decision timeout",
    ),
}
"""Kind: (which part applies it, its own keys with defaults, what it does)."""
IN_PROCESS_FAULTS = (
    "mocap-dropout",
    "mocap-jump",
    "camera-freeze",
    "policy-nan",
    "policy-timeout",
    "battery-low",
    "link-loss",
)
"""The kinds the in-process sim injects (``sim.fly --fault``)."""
MODES = ("occluded", "silent")


class FaultError(ValueError):
    """A fault spec is malformed; the message names the kind or key and what is allowed."""


@dataclass(frozen=True)
class Fault:
    """One scheduled fault."""

    kind: str
    at_s: float = 0.0
    duration_s: float | None = None
    values: dict[str, float | str | None] = field(default_factory=dict)

    @property
    def target(self) -> str:
        """The stand-in that applies it: ``mocap``, ``camera``, ``radio`` or ``vehicle``."""
        return FAULTS[self.kind][0]

    def active(self, now_s: float) -> bool:
        """Whether the fault is on at ``now_s`` (simulated seconds)."""
        end_s = math.inf if self.duration_s is None else self.at_s + self.duration_s
        return self.at_s <= now_s < end_s

    def number(self, key: str) -> float:
        """A numeric value of the fault."""
        return float(self.values[key])  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, object]:
        """As a JSON object (for the bus between the stand-ins; ``{"clear": true}`` there
        drops every fault)."""
        return {"kind": self.kind, "at_s": self.at_s, "duration_s": self.duration_s, **self.values}

    @staticmethod
    def from_dict(raw: dict[str, object]) -> Fault:
        """The inverse of :meth:`to_dict`."""
        values = {k: v for k, v in raw.items() if k not in ("kind", "at_s", "duration_s")}
        duration = raw["duration_s"]
        return Fault(
            str(raw["kind"]),
            float(raw["at_s"]),  # type: ignore[arg-type]
            None if duration is None else float(duration),  # type: ignore[arg-type]
            values,  # type: ignore[arg-type]
        )


def parse_fault(spec: str, now_s: float = 0.0) -> Fault:
    """Parse ``KIND[:key=value,...]``; its ``at`` counts from ``now_s`` (a fault injected
    at run time), by default from the navigation's start.

    Raises:
        FaultError: unknown kind or key, or a value that is not allowed.
    """
    kind, _, rest = spec.partition(":")
    if kind not in FAULTS:
        raise FaultError(f"unknown fault {kind!r} (allowed: {', '.join(FAULTS)})")
    _, defaults, _ = FAULTS[kind]
    values: dict[str, float | str | None] = dict(defaults)
    at_s, duration_s = now_s, None
    for item in filter(None, rest.split(",")):
        key, equals, text = item.partition("=")
        if not equals:
            raise FaultError(f"fault {kind}: {item!r} is not key=value")
        allowed = ["at", "ms", *defaults]
        if key not in allowed:
            raise FaultError(f"fault {kind}: unknown key {key!r} (allowed: {', '.join(allowed)})")
        if key == "mode":
            if text not in MODES:
                raise FaultError(f"fault {kind}: mode must be one of {list(MODES)}, got {text!r}")
            values[key] = text
            continue
        try:
            number = float(text)
        except ValueError:
            raise FaultError(f"fault {kind}: {key} must be a number, got {text!r}") from None
        if not math.isfinite(number):
            raise FaultError(f"fault {kind}: {key} must be finite, got {text!r}")
        if key in ("at", "ms", "percent", "volts") and number < 0.0:
            raise FaultError(f"fault {kind}: {key} must not be negative, got {text!r}")
        if key == "at":
            at_s = now_s + number
        elif key == "ms":
            duration_s = number / 1000.0
        else:
            values[key] = number
    if kind == "radio-loss" and float(values["percent"]) > 100.0:  # type: ignore[arg-type]
        raise FaultError(f"fault {kind}: percent must be at most 100")
    return Fault(kind, at_s, duration_s, values)


def describe_faults() -> str:
    """One line per fault kind and its keys, for ``--help``."""
    lines = []
    for kind, (_, defaults, text) in FAULTS.items():
        keys = "".join(f",{key}={value}" for key, value in defaults.items())
        lines.append(f"  {kind}[:at=S,ms=MS{keys}]  {text}")
    return "\n".join(lines)


class FaultSchedule:
    """The faults a stand-in applies, on its simulated clock; new ones may arrive from
    another thread.

    The faults it is made with count their ``at`` from the navigation's start and wait
    for it (:meth:`start`); those :meth:`add` ed are on the clock already.
    """

    def __init__(self, scheduled: list[Fault] | None = None) -> None:
        self._waiting = list(scheduled or [])
        self._faults: list[Fault] = []

    def start(self, navigation_s: float) -> None:
        """The navigation started at ``navigation_s``: the scheduled faults count from it."""
        started = [replace(f, at_s=navigation_s + f.at_s) for f in self._waiting]
        self._waiting, self._faults = [], [*self._faults, *started]

    def add(self, fault: Fault) -> None:
        """Schedule one more fault (its ``at`` on the clock)."""
        self._faults = [*self._faults, fault]

    def clear(self) -> None:
        """Drop every fault, those waiting for the navigation included."""
        self._waiting, self._faults = [], []

    def active(self, kind: str, now_s: float) -> Fault | None:
        """The latest-scheduled fault of ``kind`` that is on at ``now_s``, if any."""
        for fault in reversed(self._faults):
            if fault.kind == kind and fault.active(now_s):
                return fault
        return None
