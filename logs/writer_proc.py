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

import zlib

import zstandard
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

from logs.encode import CODECS as _ENCODE_CODECS, WorldExpander, encode_json
from logs.frame import unpack_step
from logs.schemas import METADATA_END, PROFILE

_LIBRARY = "swarm-logs"
_HEADER = struct.Struct("<I")
_MESSAGE = struct.Struct("<BQHIQQ")       # MCAP Message record: opcode 0x05, length, channel, sequence, times
_MESSAGE_OPCODE = 0x05
_INDEX_HEAD = struct.Struct("<BQHI")   # MCAP MessageIndex record: opcode, length, channel, records length


def encode_setpoint(payload: tuple) -> bytes:
    """payload: (sysid, time_s, kind, field names, field values) -> the `/control/setpoints` JSON, the same bytes
    as `RunLog.log_setpoint` of `{name: value}` (the caller sends plain tuples; the dict is built here)."""
    sysid, time_s, kind, names, values = payload
    return encode_json({"sysid": int(sysid), "time_s": float(time_s), "kind": kind,
                        "fields": {k: float(v) for k, v in zip(names, values)}})


CODECS = {**_ENCODE_CODECS, "setpoint": encode_setpoint}


class _FastIndex(MessageIndex):
    """A chunk's message index for one channel, written as `MessageIndex.write` writes it (mcap 1.6: opcode,
    length, channel id, records length, then each record's log time and offset as u64) in two struct calls
    instead of two calls a message."""

    def write(self, stream) -> None:
        n = len(self.records)
        stream.write(_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + 16 * n, self.channel_id, 16 * n))
        stream.write(struct.pack(f"<{2 * n}Q", *[v for record in self.records for v in record]))


ZSTD_LEVEL = 1     # zstd level of the chunks (mcap's Writer uses 3): half the CPU, about 1.5% larger files


class _FastWriter(Writer):
    """mcap's Writer with a cheaper `add_message`: the same record, statistics, chunk time range and message
    index as `Writer.add_message` (mcap 1.6), with the record packed in one struct call instead of six writes;
    and chunks closed as `Writer` closes them, compressed with zstd at `zstd_level`. Falls back to the library's
    own methods where its internals are not the ones expected."""

    def __init__(self, *args, zstd_level: int = ZSTD_LEVEL, **kwargs):
        super().__init__(*args, **kwargs)
        self._chunk_limit = getattr(self, "_Writer__chunk_size", None)
        builder = getattr(self, "_Writer__chunk_builder", None)
        stats = getattr(self, "_Writer__statistics", None)
        self._fast = (builder is not None and stats is not None and self._chunk_limit is not None
                      and hasattr(builder, "record_writer") and hasattr(builder.record_writer, "_buffer")
                      and hasattr(builder, "message_indices") and hasattr(stats, "channel_message_counts")
                      and all(hasattr(self, f"_Writer__{name}") for name in (
                          "compression", "enable_crcs", "stream", "record_builder", "index_types",
                          "chunk_indices", "flush")))
        self._zstd = zstandard.ZstdCompressor(level=zstd_level)

    def _Writer__finalize_chunk(self):
        """`Writer.__finalize_chunk` of mcap 1.6 (a Chunk record, then the chunk's message indices, then its
        chunk index kept for the summary), with this writer's zstd compressor."""
        cb = getattr(self, "_Writer__chunk_builder", None)
        if not self._fast or self._Writer__compression != CompressionType.ZSTD:
            return Writer._Writer__finalize_chunk(self)
        if not cb or cb.num_messages == 0:
            return
        self._Writer__statistics.chunk_count += 1
        chunk_data = cb.end()
        compressed = self._zstd.compress(chunk_data)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=cb.message_start_time,
                      message_end_time=cb.message_end_time,
                      uncompressed_crc=zlib.crc32(chunk_data) if self._Writer__enable_crcs else 0,
                      uncompressed_size=len(chunk_data))
        builder, stream = self._Writer__record_builder, self._Writer__stream
        self._Writer__flush()
        chunk_start_offset = stream.tell()
        chunk.write(builder)
        index = ChunkIndex(message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
                           chunk_start_offset=chunk_start_offset, chunk_length=builder.count,
                           message_index_offsets={}, message_index_length=0, compression=chunk.compression,
                           compressed_size=len(compressed), uncompressed_size=chunk.uncompressed_size)
        self._Writer__flush()
        message_index_start = stream.tell()
        if self._Writer__index_types & IndexType.MESSAGE:
            for channel_id, message_index in cb.message_indices.items():
                index.message_index_offsets[channel_id] = message_index_start + builder.count
                message_index.write(builder)
        index.message_index_length = builder.count
        self._Writer__flush()
        self._Writer__chunk_indices.append(index)
        cb.reset()

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0):
        if not self._fast:
            return super().add_message(channel_id, log_time, data, publish_time, sequence)
        st = self._Writer__statistics
        if st.message_count == 0:
            st.message_start_time = log_time
        elif log_time < st.message_start_time:
            st.message_start_time = log_time
        if log_time > st.message_end_time:
            st.message_end_time = log_time
        st.channel_message_counts[channel_id] += 1
        st.message_count += 1
        cb = self._Writer__chunk_builder
        if cb.num_messages == 0:
            cb.message_start_time = log_time
        elif log_time < cb.message_start_time:
            cb.message_start_time = log_time
        if log_time > cb.message_end_time:
            cb.message_end_time = log_time
        index = cb.message_indices.get(channel_id)
        if index is None:
            index = cb.message_indices[channel_id] = _FastIndex(channel_id=channel_id, records=[])
        buf = cb.record_writer._buffer
        index.records.append((log_time, buf.tell()))
        cb.num_messages += 1
        buf.write(_MESSAGE.pack(_MESSAGE_OPCODE, 22 + len(data), channel_id, sequence, log_time, publish_time))
        buf.write(data)
        if buf.tell() > self._chunk_limit:
            self._Writer__finalize_chunk()


_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def mavlink_seq(raw: bytes) -> int:
    """The sequence byte of a MAVLink frame: offset 4 in MAVLink 2 (0xFD), 2 in MAVLink 1 (0 if too short)."""
    return raw[4] if raw[:1] == b"\xfd" and len(raw) > 4 else (raw[2] if len(raw) > 2 else 0)


class McapSink:
    """Items -> MCAP records in one file (the serialisation end of the run log)."""

    def __init__(self, file, chunk_size: int = 512 * 1024, flush_interval_s: float = 1.0, compression: str = "zstd"):
        self._file = file
        self._mcap = _FastWriter(file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._mcap.start(profile=PROFILE, library=_LIBRARY)
        self._flush_interval_s = float(flush_interval_s)
        self._last_flush = time.monotonic()
        self._dirty = False
        self._channel_by_topic: dict[str, int] = {}
        self._world = WorldExpander(self._channel_by_topic.__getitem__)
        self.written = 0
        self.rerun = None                 # a logs.rerun_sink.RerunSink, when the run draws one
        self.rerun_error: str | None = None

    def _open_rerun(self, spec: dict) -> None:
        from logs.rerun_sink import RerunSink
        self.rerun = RerunSink.from_spec(spec)

    def _rerun_frame(self, item: tuple) -> None:
        _, frame, t_ns, events, _, _, _, rewards, _ = item
        self.rerun.log_frame(frame, self._world.cfg, wall_time_s=t_ns * 1e-9, events=events,
                             rewards=None if rewards is None else rewards.tolist())

    def _rerun_call(self, fn, *args) -> None:
        """A failing Rerun recording stops (and is reported at close); the MCAP log goes on."""
        try:
            fn(*args)
        except Exception as err:  # noqa: BLE001
            self.rerun_error = self.rerun_error or f"{type(err).__name__}: {err}"
            self.rerun = None

    def close_rerun(self) -> None:
        if self.rerun is not None:
            self._rerun_call(self.rerun.close)
            self.rerun = None

    def handle_batch(self, batch: list) -> None:
        mcap = self._mcap
        add = mcap.add_message
        n = 0
        for item in batch:
            kind = item[0]
            if type(kind) is int:
                if len(item) == 3:           # a raw MAVLink frame (McapRunWriter.write_frame); seq: mavlink_seq
                    channel_id, log_ns, raw = item
                    if type(raw) is list:    # one read's frames (McapRunWriter.write_frames)
                        for raw in raw:
                            add(channel_id, log_ns, raw, log_ns,
                                raw[4] if raw[:1] == b"\xfd" and len(raw) > 4 else (raw[2] if len(raw) > 2 else 0))
                        n += len(item[2]) - 1
                    else:
                        add(channel_id, log_ns, raw, log_ns,
                            raw[4] if raw[:1] == b"\xfd" and len(raw) > 4 else (raw[2] if len(raw) > 2 else 0))
                else:
                    channel_id, log_ns, pub_ns, seq, payload, codec = item
                    add(channel_id, log_ns, payload if codec is None else CODECS[codec](payload), pub_ns, seq)
                n += 1
            elif kind == "world":
                item = unpack_step(item)
                for channel_id, log_ns, pub_ns, seq, data in self._world.expand(item):
                    add(channel_id, log_ns, data, pub_ns, seq)
                    n += 1
                if self.rerun is not None:
                    self._rerun_call(self._rerun_frame, item)
            elif kind == "rerun_metrics":
                if self.rerun is not None:
                    self._rerun_call(self.rerun.log_metrics, item[1], item[2])
            elif kind == "rerun":
                self._rerun_call(self._open_rerun, item[1])
            elif kind == "schema":
                got = mcap.register_schema(item[2], item[3], item[4])
                assert got == item[1], f"schema id {got} != {item[1]}"
            elif kind == "channel":
                got = mcap.register_channel(item[2], item[3], item[4], item[5])
                assert got == item[1], f"channel id {got} != {item[1]}"
                self._channel_by_topic[item[2]] = got
            elif kind == "config":
                n += self._add_all(self._world.flush_observations())
                self._world.cfg = item[1]
            elif kind == "metadata":
                mcap.add_metadata(item[1], item[2])
            elif kind == "end_metadata":
                n += self._add_all(self._world.flush_observations())
                mcap.add_metadata(METADATA_END, {**item[1], "written": str(self.written + n)})
        self.written += n
        self._dirty = self._dirty or n > 0
        self.idle()

    def idle(self) -> None:
        """Close the open chunk and flush the file if flush_interval_s has passed since the last flush."""
        if self._dirty and time.monotonic() - self._last_flush >= self._flush_interval_s:
            self.flush()

    def _add_all(self, messages: list[tuple]) -> int:
        add = self._mcap.add_message
        for channel_id, log_ns, pub_ns, seq, data in messages:
            add(channel_id, log_ns, data, pub_ns, seq)
        return len(messages)

    def flush(self) -> None:
        """Everything received goes into complete chunks (observations still waiting for their batch included)."""
        self.written += self._add_all(self._world.flush_observations())
        self._mcap.flush()
        self._last_flush, self._dirty = time.monotonic(), False

    def finish(self) -> int:
        self.written += self._add_all(self._world.flush_observations())
        self.close_rerun()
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
    nice = int(config.pop("nice", 0))
    batch_policy = bool(config.pop("sched_batch", False))
    try:                                 # the control loop comes first where CPUs are short
        os.nice(nice)
    except OSError:
        pass
    if batch_policy and hasattr(os, "SCHED_BATCH"):
        try:                             # no wake-up preemption: a waking writer does not cut into the run's slice
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        except OSError:
            pass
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
                result.write(json.dumps({"written": written, "rerun_error": sink.rerun_error}))
                result.close()
                return 0
        sink.flush()                     # the run's process is gone: keep what came, as complete chunks
        sink.close_rerun()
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
