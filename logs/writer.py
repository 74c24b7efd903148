"""A non-blocking MCAP writer: callers enqueue, one writer thread serialises, compresses (zstd) and writes.

The queue is bounded: when it is full a message is dropped and counted (per topic), never waited for, so a slow
disk shows up in `stats()` and in the run-end metadata rather than as a late control step. Every
`flush_interval_s` the writer thread closes the open chunk and flushes the file, so a process killed with
SIGKILL leaves a file whose complete chunks can be read (see `logs.reader`).

Messages are either bytes, or `(encode, payload)`: `encode(payload) -> bytes` runs on the writer thread, or
an expansion `expand(payload) -> [(channel_id, log_time_ns, publish_time_ns, sequence, bytes), ...]` that
turns one enqueued item into several messages (one world frame -> scene, poses, transforms, state).
"""

from __future__ import annotations

import collections
import json
import threading
import time
from pathlib import Path
from typing import Callable

from mcap.writer import CompressionType, Writer

from logs.errors import LogError
from logs.schemas import METADATA_END, PROFILE

_LIBRARY = "swarm-logs"
_STOP = object()


class McapRunWriter:
    """One MCAP file written by one background thread. Thread-safe for one producer thread."""

    def __init__(self, path: str | Path, *, queue_max: int = 200_000, chunk_size: int = 512 * 1024,
                 flush_interval_s: float = 1.0, compression: CompressionType = CompressionType.ZSTD):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")
        except OSError as err:
            raise LogError(f"{self.path}: cannot open for writing ({err.strerror})") from None
        self._mcap = Writer(self._file, chunk_size=chunk_size, compression=compression)
        self._mcap.start(profile=PROFILE, library=_LIBRARY)
        self._queue: collections.deque = collections.deque()
        self._queue_max = int(queue_max)
        self._flush_interval_s = float(flush_interval_s)
        self._n_schemas = 0
        self._topics: list[str] = []            # index: channel_id - 1
        self.enqueued = 0
        self.written = 0
        self.dropped = 0
        self.dropped_by_topic: collections.Counter = collections.Counter()
        self.queue_high_water = 0
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"mcap-writer:{self.path.name}", daemon=True)
        self._thread.start()

    # -- registration (never dropped) ------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._n_schemas += 1
        self._queue.append(("schema", self._n_schemas, name, encoding, data))
        return self._n_schemas

    def add_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        self._topics.append(topic)
        channel_id = len(self._topics)
        self._queue.append(("channel", channel_id, topic, message_encoding, schema_id, dict(metadata)))
        return channel_id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._queue.append(("metadata", name, {k: str(v) for k, v in data.items()}))

    # -- messages (dropped when the queue is full) ---------------------------------------------------
    def _admit(self, channel_id: int) -> bool:
        n = len(self._queue)
        if n >= self._queue_max or self._error is not None or self._closed:
            self.dropped += 1
            self.dropped_by_topic[self._topics[channel_id - 1]] += 1
            return False
        if n > self.queue_high_water:
            self.queue_high_water = n
        self.enqueued += 1
        return True

    def write(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int | None = None,
              sequence: int = 0) -> bool:
        """Enqueue one message of ready bytes; False if it was dropped."""
        if not self._admit(channel_id):
            return False
        self._queue.append((channel_id, log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns,
                            sequence, data, None))
        return True

    def write_encoded(self, channel_id: int, log_time_ns: int, encode: Callable[[object], bytes], payload: object,
                      publish_time_ns: int | None = None, sequence: int = 0) -> bool:
        """Enqueue `payload`, serialised by `encode` on the writer thread. The payload must not change later."""
        if not self._admit(channel_id):
            return False
        self._queue.append((channel_id, log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns,
                            sequence, payload, encode))
        return True

    def write_expanded(self, channel_id: int, expand: Callable[[object], list], payload: object) -> bool:
        """Enqueue one item that the writer thread expands into several messages (counted against channel_id)."""
        if not self._admit(channel_id):
            return False
        self._queue.append(("expand", expand, payload))
        return True

    # -- lifecycle -------------------------------------------------------------------------------------
    def stats(self) -> dict:
        return {"enqueued": self.enqueued, "written": self.written, "dropped": self.dropped,
                "dropped_by_topic": dict(self.dropped_by_topic), "queue_high_water": self.queue_high_water,
                "queue_max": self._queue_max}

    def close(self, end_metadata: dict[str, str] | None = None) -> dict:
        """Drain the queue, write the end metadata, summary and footer; return the final stats."""
        if self._closed:
            return self.stats()
        self._closed = True
        if end_metadata is not None:
            self._queue.append(("end_metadata", end_metadata))
        self._queue.append(_STOP)
        self._thread.join()
        try:
            if self._error is None:
                self._mcap.finish()
            self._file.close()
        except OSError as err:
            self._error = self._error or err
        if self._error is not None:
            raise LogError(f"{self.path}: writing failed ({self._error})")
        return self.stats()

    # -- writer thread ---------------------------------------------------------------------------------
    def _run(self) -> None:
        queue, mcap = self._queue, self._mcap
        last_flush = time.monotonic()
        dirty = False
        while True:
            if not queue:
                if dirty and time.monotonic() - last_flush >= self._flush_interval_s:
                    self._guard(mcap.flush)
                    last_flush, dirty = time.monotonic(), False
                time.sleep(0.002)
                continue
            for _ in range(min(len(queue), 4096)):
                item = queue.popleft()
                if item is _STOP:
                    return
                if self._error is None:
                    self._guard(self._handle, item)
            dirty = True
            if time.monotonic() - last_flush >= self._flush_interval_s:
                self._guard(mcap.flush)
                last_flush, dirty = time.monotonic(), False

    def _guard(self, fn, *args) -> None:
        try:
            fn(*args)
        except Exception as err:  # noqa: BLE001 - recorded and raised from close(); the thread must not die
            if self._error is None:
                self._error = err

    def _handle(self, item: tuple) -> None:
        kind = item[0]
        mcap = self._mcap
        if type(kind) is int:
            channel_id, log_ns, pub_ns, seq, payload, encode = item
            mcap.add_message(channel_id, log_ns, payload if encode is None else encode(payload), pub_ns, seq)
            self.written += 1
        elif kind == "expand":
            for channel_id, log_ns, pub_ns, seq, data in item[1](item[2]):
                mcap.add_message(channel_id, log_ns, data, pub_ns, seq)
                self.written += 1
        elif kind == "schema":
            got = mcap.register_schema(item[2], item[3], item[4])
            assert got == item[1], f"schema id {got} != {item[1]}"
        elif kind == "channel":
            got = mcap.register_channel(item[2], item[3], item[4], item[5])
            assert got == item[1], f"channel id {got} != {item[1]}"
        elif kind == "metadata":
            mcap.add_metadata(item[1], item[2])
        elif kind == "end_metadata":
            stats = self.stats()
            mcap.add_metadata(METADATA_END, {**{k: str(v) for k, v in item[1].items()},
                                                "written": str(self.written), "dropped": str(stats["dropped"]),
                                                "dropped_by_topic": json.dumps(stats["dropped_by_topic"], sort_keys=True)})
