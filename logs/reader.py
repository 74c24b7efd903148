"""Read a run log back, also one cut short by a crash: every complete chunk is read, the rest is reported.

    run = open_run("runs/demo/run.mcap")       # LogError with a clear message if it is not a readable MCAP
    run.metadata["seed"], run.cut_short, run.message_counts
    for msg in run.messages({"/world/state"}):
        msg.topic, msg.log_time_ns, msg.decoded   # dict (json), protobuf message, or bytes (mavlink2)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Iterator

from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from logs.errors import LogError
from logs.schemas import MAVLINK_ENCODING, METADATA_END, METADATA_RUN

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class LoggedMessage:
    topic: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes
    channel: Channel
    schema: Schema | None
    _decode: Any = field(repr=False, default=None)

    @cached_property
    def decoded(self) -> Any:
        """dict for json channels, a protobuf message for protobuf channels, the raw bytes otherwise."""
        return self._decode(self.data) if self._decode else self.data


class RunLogFile:
    """A run log scanned once: metadata, channels, message counts, and whether it was cut short."""

    def __init__(self, path: Path):
        self.path = path
        self.metadata: dict[str, str] = {}
        self.end: dict[str, str] | None = None
        self.records: dict[str, dict[str, str]] = {}      # every metadata record by name (the first of each)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.message_counts: dict[str, int] = {}
        self.cut_short = False
        self.cut_short_reason = ""
        self._scan()

    # -- scanning ----------------------------------------------------------------------------------
    def _records(self) -> Iterator[Any]:
        """Records in file order; on a truncated or damaged tail, stop and note why."""
        with open(self.path, "rb") as f:
            reader = StreamReader(f, validate_crcs=True, record_size_limit=1 << 30)
            records = reader.records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    return
                except Exception as err:  # noqa: BLE001 - any damage past the last good record ends the read
                    self._mark_cut(f"the file ends inside a record ({type(err).__name__}: {err})"
                                   if str(err) else f"the file ends inside a record ({type(err).__name__})")
                    return
                yield record

    def _mark_cut(self, reason: str) -> None:
        self.cut_short = True
        self.cut_short_reason = self.cut_short_reason or reason

    def _scan(self) -> None:
        footer = False
        counts: dict[int, int] = {}
        for record in self._records():
            if isinstance(record, Message):
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            elif isinstance(record, Channel):
                self.channels.setdefault(record.id, record)
            elif isinstance(record, Schema):
                self.schemas.setdefault(record.id, record)
            elif isinstance(record, Metadata):
                self.records.setdefault(record.name, dict(record.metadata))
                if record.name == METADATA_RUN:
                    self.metadata = dict(record.metadata)
                elif record.name == METADATA_END:
                    self.end = dict(record.metadata)
            elif isinstance(record, Footer):
                footer = True
        if not footer:
            self._mark_cut("no footer (the writer did not finish)")
        elif self.end is None:
            self._mark_cut("no run-end record")
        self.message_counts = {self.channels[c].topic if c in self.channels else f"<channel {c}>": n
                               for c, n in sorted(counts.items())}

    # -- reading -------------------------------------------------------------------------------------------
    @property
    def n_messages(self) -> int:
        return sum(self.message_counts.values())

    def topics(self) -> list[str]:
        return [c.topic for c in self.channels.values()]

    def channel(self, topic: str) -> Channel | None:
        return next((c for c in self.channels.values() if c.topic == topic), None)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[LoggedMessage]:
        """Messages in file order (log time order within a channel), optionally only some topics."""
        wanted = set(topics) if topics is not None else None
        decoders: dict[int, Any] = {}
        factory = DecoderFactory()
        for record in self._records():
            if not isinstance(record, Message):
                continue
            channel = self.channels.get(record.channel_id)
            if channel is None or (wanted is not None and channel.topic not in wanted):
                continue
            schema = self.schemas.get(channel.schema_id)
            if record.channel_id not in decoders:
                decoders[record.channel_id] = _decoder(factory, channel, schema)
            yield LoggedMessage(channel.topic, record.log_time, record.publish_time, record.sequence, record.data,
                                channel, schema, decoders[record.channel_id])

    def describe(self) -> str:
        """A few lines for a person: what the log holds and whether it was cut short."""
        lines = [f"{self.path}: {self.n_messages} messages on {len(self.message_counts)} channels"
                 f" (command {self.metadata.get('command', '?')}, seed {self.metadata.get('seed', '?') or '-'})"]
        if self.cut_short:
            lines.append(f"  cut short: {self.cut_short_reason}; everything in complete chunks was read")
        elif self.end and self.end.get("dropped", "0") != "0":
            lines.append(f"  the writer dropped {self.end['dropped']} messages (queue full): {self.end.get('dropped_by_topic')}")
        for topic, n in self.message_counts.items():
            lines.append(f"  {topic:32s} {n:8d}")
        return "\n".join(lines)


def _decoder(factory: DecoderFactory, channel: Channel, schema: Schema | None):
    if channel.message_encoding == "json":
        return lambda data: json.loads(data)
    if channel.message_encoding == "protobuf" and schema is not None:
        return factory.decoder_for(channel.message_encoding, schema)
    if channel.message_encoding == MAVLINK_ENCODING:
        return None
    return None


def open_run(path: str | Path) -> RunLogFile:
    """Scan a run log; LogError (no traceback needed) if it is missing, empty or not an MCAP file."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise LogError(f"{path}: is a directory, not an MCAP file") from None
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror})") from None
    if not head:
        raise LogError(f"{path}: empty file, not an MCAP run log")
    if head != MCAP_MAGIC:
        raise LogError(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes)")
    return RunLogFile(path)
