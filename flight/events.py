"""The flight's events (checks, phases, faults, failsafe actions), kept for its outcome record."""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Protocol


class EventSink(Protocol):
    """Anything that takes events (the flight recorder does)."""

    def event(self, now_s: float, kind: str, detail: str, level: str = "info") -> None:
        """One event at flight-clock time ``now_s``."""


@dataclass(frozen=True)
class FlightEvent:
    """One event; ``t_s`` counts from the start of the flight."""

    t_s: float
    kind: str
    detail: str
    level: str = "info"

    def to_dict(self) -> dict[str, object]:
        """As the ``events`` entries of the outcome JSON."""
        return {"t_s": round(self.t_s, 3), "kind": self.kind, "detail": self.detail}


class EventLog:
    """Every event of one flight, in order, also passed on to ``sink`` (the flight log)."""

    def __init__(
        self, origin_s: float, sink: EventSink | None = None, echo: Collection[str] = ()
    ) -> None:
        """Args:
        origin_s: the flight-clock time events count from.
        sink: where each event is passed on (the flight log).
        echo: kinds also printed on the terminal as they happen (a flight's phases).
        """
        self.origin_s = origin_s
        self.events: list[FlightEvent] = []
        self.sink = sink
        self._echo = frozenset(echo)

    def event(self, now_s: float, kind: str, detail: str, level: str = "info") -> None:
        """Keep one event and pass it on."""
        self.events.append(FlightEvent(now_s - self.origin_s, kind, detail, level))
        if self.sink is not None:
            self.sink.event(now_s, kind, detail, level)
        if kind in self._echo:
            print(f"{now_s - self.origin_s:7.2f} s  {kind}: {detail}", flush=True)

    def kinds(self) -> list[str]:
        """The kinds in order."""
        return [event.kind for event in self.events]

    def to_list(self) -> list[dict[str, object]]:
        """As the outcome JSON's ``events``."""
        return [event.to_dict() for event in self.events]
