"""Reading flight logs, and recovering the ones a crash cut short."""

from __future__ import annotations

import json
import struct
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class LogMessage:
    """One message: its flight-clock time and its JSON content."""

    t_s: float
    data: dict[str, Any]


@dataclass(frozen=True)
class FlightLog:
    """A whole flight log in memory.

    Attributes:
        path: the file.
        metadata: the ``flight`` metadata record (strings).
        topics: messages per topic, in log-time order.
    """

    path: Path
    metadata: dict[str, str]
    topics: dict[str, list[LogMessage]]

    def messages(self, topic: str) -> list[LogMessage]:
        """The messages on ``topic`` (none if it was not recorded)."""
        return self.topics.get(topic, [])


def is_finished(path: Path) -> bool:
    """Whether the file ends with MCAP's closing magic (its writer finished it)."""
    with Path(path).open("rb") as stream:
        stream.seek(0, 2)
        if stream.tell() < 2 * len(MCAP_MAGIC):
            return False
        stream.seek(-len(MCAP_MAGIC), 2)
        return stream.read() == MCAP_MAGIC


def _log_file(path: Path) -> Path:
    """``path`` if it is an MCAP file, whole or cut short.

    Raises:
        FileNotFoundError: there is nothing at ``path``.
        ValueError: it is a folder, or a file that does not start as MCAP files do.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a folder, not a flight log (an .mcap file)")
    if not path.is_file():
        raise FileNotFoundError(f"flight log {path} does not exist")
    with path.open("rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ValueError(
                f"{path} is not a flight log: not an MCAP file (no MCAP magic at its start)"
            )
    return path


def read_log(path: Path) -> FlightLog:
    """Read a finished flight log.

    Raises:
        FileNotFoundError: no such file.
        ValueError: the file is not a finished MCAP file (a crashed flight's log must be
            recovered first: ``python -m tools.replay recover``) or has no flight record.
    """
    path = _log_file(path)
    if not is_finished(path):
        raise ValueError(
            f"{path} is not a finished MCAP file (cut short by a crash?); recover it with "
            f"`python -m tools.replay recover {path} OUT.mcap`"
        )
    with path.open("rb") as stream:
        reader = make_reader(stream)
        metadata = {}
        for record in reader.iter_metadata():
            if record.name == "flight":
                metadata = dict(record.metadata)
        if "epoch_origin_ns" not in metadata:
            raise ValueError(f"{path} has no flight metadata record: not a flight log")
        epoch_ns = int(metadata["epoch_origin_ns"])
        clock_origin_s = float(metadata["clock_origin_s"])
        topics: dict[str, list[LogMessage]] = defaultdict(list)
        for _, channel, message in reader.iter_messages():
            t_s = clock_origin_s + (message.log_time - epoch_ns) / 1e9
            topics[channel.topic].append(LogMessage(t_s, json.loads(message.data)))
    return FlightLog(path, metadata, dict(topics))


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover` kept.

    Attributes:
        messages: messages copied.
        stopped_by: why reading the damaged file stopped (None: it was whole).
    """

    messages: int
    stopped_by: str | None


def recover(source: Path, target: Path) -> Recovery:
    """Copy every complete record of a (possibly cut-short) MCAP file into a new, finished
    and indexed one: schemas, channels, messages, metadata and attachments.

    Raises:
        FileNotFoundError: ``source`` does not exist.
        ValueError: ``source`` is not an MCAP file, or ``target`` is ``source``.
    """
    source, target = _log_file(source), Path(target)
    if target.resolve() == source.resolve():
        raise ValueError("recover writes a new file: give an output path other than the input")
    count, stopped_by = 0, None
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    target.parent.mkdir(parents=True, exist_ok=True)
    with source.open("rb") as stream, target.open("wb") as out:
        writer = Writer(out)
        started = False
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Header) and not started:
                    writer.start(record.profile, record.library)
                    started = True
                elif isinstance(record, Schema) and record.id not in schemas:
                    schemas[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data
                    )
                elif isinstance(record, Channel) and record.id not in channels:
                    channels[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schemas.get(record.schema_id, 0),
                        dict(record.metadata),
                    )
                elif isinstance(record, Message) and record.channel_id in channels:
                    writer.add_message(
                        channels[record.channel_id],
                        record.log_time,
                        record.data,
                        record.publish_time,
                        record.sequence,
                    )
                    count += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    writer.add_attachment(
                        record.create_time,
                        record.log_time,
                        record.name,
                        record.media_type,
                        record.data,
                    )
        except (McapError, struct.error, ValueError) as error:  # the cut-off tail
            stopped_by = f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
        if not started:
            writer.start()
        writer.finish()
    return Recovery(count, stopped_by)
