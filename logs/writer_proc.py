"""The writer process of a run log (started by `logs.writer.McapRunWriter`): batches in, an MCAP file out.

    python -m logs.writer_proc DATA_FD RESULT_FD FILE_FD CONFIG_JSON

Reads length-prefixed pickled batches of items from DATA_FD (a pipe from the run's own process), serialises
them (`logs.encode`), writes them to FILE_FD (the open run log) in zstd chunks, and closes a chunk and flushes
the file at least every `flush_interval_s`. At the `stop` item it writes the run-end record, the summary and the
footer and reports `{"written": N}` (or `{"error": ...}`) as JSON on RESULT_FD. If the pipe closes without
a `stop` (the run was killed), it flushes what it received as complete chunks and exits without a footer.
"""

from __future__ import annotations

import json
import os
import pickle
import select
import struct
import sys
import time

from mcap.writer import CompressionType, Writer

from logs.encode import CODECS, WorldExpander
from logs.schemas import METADATA_END, PROFILE

_LIBRARY = "swarm-logs"
_HEADER = struct.Struct("<I")
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class McapSink:
    """Items -> MCAP records in one file (the serialisation end of the run log)."""

    def __init__(self, file, chunk_size: int = 512 * 1024, flush_interval_s: float = 1.0, compression: str = "zstd"):
        self._file = file
        self._mcap = Writer(file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._mcap.start(profile=PROFILE, library=_LIBRARY)
        self._flush_interval_s = float(flush_interval_s)
        self._last_flush = time.monotonic()
        self._dirty = False
        self._channel_by_topic: dict[str, int] = {}
        self._world = WorldExpander(self._channel_by_topic.__getitem__)
        self.written = 0

    def handle_batch(self, batch: list) -> None:
        mcap = self._mcap
        add = mcap.add_message
        n = 0
        for item in batch:
            kind = item[0]
            if type(kind) is int:
                channel_id, log_ns, pub_ns, seq, payload, codec = item
                add(channel_id, log_ns, payload if codec is None else CODECS[codec](payload), pub_ns, seq)
                n += 1
            elif kind == "world":
                for channel_id, log_ns, pub_ns, seq, data in self._world.expand(item):
                    add(channel_id, log_ns, data, pub_ns, seq)
                    n += 1
            elif kind == "schema":
                got = mcap.register_schema(item[2], item[3], item[4])
                assert got == item[1], f"schema id {got} != {item[1]}"
            elif kind == "channel":
                got = mcap.register_channel(item[2], item[3], item[4], item[5])
                assert got == item[1], f"channel id {got} != {item[1]}"
                self._channel_by_topic[item[2]] = got
            elif kind == "config":
                self._world.cfg = item[1]
            elif kind == "metadata":
                mcap.add_metadata(item[1], item[2])
            elif kind == "end_metadata":
                mcap.add_metadata(METADATA_END, {**item[1], "written": str(self.written + n)})
        self.written += n
        self._dirty = self._dirty or n > 0
        self.idle()

    def idle(self) -> None:
        """Close the open chunk and flush the file if flush_interval_s has passed since the last flush."""
        if self._dirty and time.monotonic() - self._last_flush >= self._flush_interval_s:
            self.flush()

    def flush(self) -> None:
        self._mcap.flush()
        self._last_flush, self._dirty = time.monotonic(), False

    def finish(self) -> int:
        self._mcap.finish()
        self._file.close()
        return self.written


def _batches(fd: int, timeout_s: float, on_idle):
    """Yield decoded batches from the pipe until it closes; on_idle() whenever timeout_s passes without data."""
    buf = bytearray()
    while True:
        ready, _, _ = select.select([fd], [], [], timeout_s)
        if not ready:
            on_idle()
            continue
        chunk = os.read(fd, 1 << 20)
        if not chunk:
            return
        buf += chunk
        while len(buf) >= 4:
            (n,) = _HEADER.unpack_from(buf)
            if len(buf) < 4 + n:
                break
            batch = pickle.loads(bytes(buf[4:4 + n]))
            del buf[:4 + n]
            yield batch


def main(argv: list[str]) -> int:
    data_fd, result_fd, file_fd = (int(a) for a in argv[:3])
    config = json.loads(argv[3])
    result = os.fdopen(result_fd, "w")
    sink = None
    try:
        sink = McapSink(os.fdopen(file_fd, "wb"), **config)
        interval = max(0.01, min(0.25, config.get("flush_interval_s", 1.0) / 4))
        for batch in _batches(data_fd, interval, sink.idle):
            stop = bool(batch) and batch[-1][0] == "stop"
            sink.handle_batch(batch[:-1] if stop else batch)
            if stop:
                written = sink.finish()
                result.write(json.dumps({"written": written}))
                result.close()
                return 0
        sink.flush()                     # the run's process is gone: keep what came, as complete chunks
        return 0
    except Exception as err:  # noqa: BLE001 - reported to the run through RESULT_FD
        try:
            if sink is not None:
                sink.flush()
        except Exception:  # noqa: BLE001
            pass
        result.write(json.dumps({"error": f"{type(err).__name__}: {err}"}))
        result.close()
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
