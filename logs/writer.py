"""A non-blocking MCAP writer: callers enqueue plain data; a writer process serialises, compresses and writes.

The caller's side is cheap and never waits: each call appends one tuple of plain data (ready bytes, a JSON body,
a log line's fields, or a world step's copied rows) to a bounded in-process queue. A feeder thread pickles what
has queued (every 100 ms) and writes it to a pipe; a separate writer process (forked from the run at open, or
`python -m logs.writer_proc`) turns it into JSON, Foxglove protobuf and MCAP records, compresses the chunks
(zstd) and writes the file. So the serialisation and compression run on another interpreter, not under the
control loop's GIL.

The queue is bounded: when it is full a message is dropped and counted (per topic), never waited for. A slow
disk or a writer process that cannot keep up fills the pipe, the feeder thread waits on the pipe (without the
GIL), the queue fills, and messages are dropped and counted: that shows up in `stats()` and in the run-end
metadata, never as a late control step. Every `flush_interval_s` the writer process closes the open chunk and
flushes the file, so a run killed with SIGKILL leaves a file whose complete chunks can be read (see
`logs.reader`); when the producer dies the writer process sees the pipe close, flushes what it received and
exits without a footer or run-end record (the run was cut short).

`process=False` runs the same sink in a thread of this process instead (no second interpreter; serialisation
then shares the caller's GIL).

Messages are `write(ready bytes)`, `write_frame(raw MAVLink frame)`, `write_frames(the raw frames of one read:
one queue entry, a message a frame)`, `write_encoded(codec, payload)` with a codec of `logs.writer_proc.CODECS`
(`json`: a JSON-able body; `log`: (text, time_ns, level, name); `setpoint`: a setpoint as a tuple, see
`logs.writer_proc.encode_setpoint`), or `write_world(item)`: one world step that the sink expands into its
messages (`logs.encode.WorldExpander`).
"""

from __future__ import annotations

import collections
import gc
import json
import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

from logs import writer_proc         # imported here, so a forked writer process starts with it loaded
from logs.errors import LogError

_STOP = ("stop",)
_HEADER = struct.Struct("<I")
_FEED_INTERVAL_S = 0.1        # how often the feeder sends what has queued (close() sends at once)
_PIPE_BYTES = 1 << 20
# The writer needs no BLAS/OpenMP thread pools (starting them costs CPU the run could use).
_ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
WRITER_NICE = 5          # the writer process runs at a lower priority than the run (see logs.writer_proc)
WRITER_SCHED_BATCH = True
START = "fork" if hasattr(os, "fork") else "exec"   # how the writer process starts (see _fork_writer)


def _fork_writer(fds: tuple[int, int, int], config: dict, close_in_child: tuple[int, ...]) -> int:
    """The writer process as a fork of this one: it starts at once, with every module already imported (an exec'd
    interpreter spends about 0.2 s of CPU importing numpy, protobuf and mcap). The child keeps only its three
    descriptors (and stdio), so it holds none of the run's sockets or files open; it leaves with os._exit."""
    pid = os.fork()
    if pid:
        return pid
    rc = 1
    try:
        gc.freeze()                      # the run's objects stay out of the child's collections (and uncopied)
        os.setsid()                      # no terminal signals: the run closes the log on Ctrl-C
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for fd in close_in_child:
            os.close(fd)
        keep = sorted({0, 1, 2, *fds})
        for lo, hi in zip(keep, keep[1:] + [_max_fd()]):
            if hi > lo + 1:
                os.closerange(lo + 1, hi)
        rc = writer_proc.main([str(fds[0]), str(fds[1]), str(fds[2]), json.dumps(config)])
    except BaseException:  # noqa: BLE001 - the child must never return into the run's code
        try:
            import traceback
            traceback.print_exc()
        except BaseException:  # noqa: BLE001
            pass
    finally:
        os._exit(rc)


def _max_fd() -> int:
    try:
        return max(int(fd) for fd in os.listdir("/proc/self/fd")) + 1
    except (OSError, ValueError):
        return os.sysconf("SC_OPEN_MAX") if hasattr(os, "sysconf") else 4096


def _exec_writer(fds: tuple[int, int, int], config: dict) -> int:
    """The writer process as a fresh interpreter (`python -m logs.writer_proc`)."""
    root = str(Path(__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])]),
           **_ONE_THREAD}
    args = [sys.executable, "-m", "logs.writer_proc", *(str(fd) for fd in fds), json.dumps(config)]
    # Its own session: a Ctrl-C in the terminal reaches the run (which then closes the log), not the writer.
    proc = subprocess.Popen(args, pass_fds=fds, env=env, start_new_session=True, stdin=subprocess.DEVNULL)
    proc.returncode = 0                  # reaped by McapRunWriter with os.waitpid, not by Popen
    return proc.pid


class McapRunWriter:
    """One MCAP file written by a writer process (or thread). Thread-safe for one producer thread."""

    def __init__(self, path: str | Path, *, queue_max: int = 200_000, chunk_size: int = 512 * 1024,
                 flush_interval_s: float = 1.0, compression: str = "zstd", process: bool = True):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            file = open(self.path, "wb")
        except OSError as err:
            raise LogError(f"{self.path}: cannot open for writing ({err.strerror})") from None
        self._config = {"chunk_size": int(chunk_size), "flush_interval_s": float(flush_interval_s),
                        "compression": str(compression)}
        self._queue: collections.deque = collections.deque()
        self._queue_max = int(queue_max)
        self._n_schemas = 0
        self._topics: list[str] = []            # index: channel_id - 1
        self.enqueued = 0
        self.written = 0
        self.dropped = 0
        self.dropped_by_topic: collections.Counter = collections.Counter()
        self.queue_high_water = 0
        self.rerun_error: str | None = None
        self._error: BaseException | str | None = None
        self._closed = False
        self._pid: int | None = None
        self._wake = threading.Event()           # set by close(): the feeder sends what is left at once
        if process:
            self._start_process(file)
            target = self._feed
        else:
            self._sink = writer_proc.McapSink(file, **self._config)
            target = self._run_sink
        self._thread = threading.Thread(target=target, name=f"mcap-writer:{self.path.name}", daemon=True)
        self._thread.start()

    def _start_process(self, file) -> None:
        data_r, data_w = os.pipe()
        result_r, result_w = os.pipe()
        try:
            import fcntl
            fcntl.fcntl(data_w, getattr(fcntl, "F_SETPIPE_SZ", 1031), _PIPE_BYTES)
        except (ImportError, OSError):
            pass
        fds = (data_r, result_w, file.fileno())
        config = {**self._config, "nice": WRITER_NICE, "sched_batch": WRITER_SCHED_BATCH}
        try:
            if START == "fork":
                self._pid = _fork_writer(fds, config, close_in_child=(data_w, result_r))
            else:
                self._pid = _exec_writer(fds, config)
        except OSError as err:
            raise LogError(f"{self.path}: cannot start the writer process ({err})") from None
        finally:
            os.close(data_r)
            os.close(result_w)
            file.close()
        self._data_fd, self._result_fd = data_w, result_r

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

    def add_config(self, cfg) -> None:
        """The ScenarioConfig world steps are expanded with from now on (observations computed in the writer)."""
        self._queue.append(("config", cfg))

    def add_rerun(self, spec: dict) -> None:
        """Draw the world steps in a Rerun recording too (`logs.rerun_sink.RerunSink` spec), in the writer."""
        self._queue.append(("rerun", spec))

    def add_rerun_metrics(self, body: dict, wall_time_s: float) -> None:
        self._queue.append(("rerun_metrics", body, wall_time_s))

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._queue.append(("metadata", name, {k: str(v) for k, v in data.items()}))

    # -- messages (dropped when the queue is full) ---------------------------------------------------
    def _drop(self, channel_id: int, count: int = 1) -> bool:
        self.dropped += count
        self.dropped_by_topic[self._topics[channel_id - 1]] += count
        return False

    def _admit(self, channel_id: int, count: int = 1) -> bool:
        """Room for one queue entry holding `count` messages? Counts them as enqueued, or all as dropped."""
        n = len(self._queue)
        if n >= self._queue_max or self._error is not None or self._closed:
            return self._drop(channel_id, count)
        if n > self.queue_high_water:
            self.queue_high_water = n
        self.enqueued += count
        return True

    def write(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int | None = None,
              sequence: int = 0) -> bool:
        """Enqueue one message of ready bytes; False if it was dropped."""
        if not self._admit(channel_id):
            return False
        self._queue.append((channel_id, log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns,
                            sequence, data, None))
        return True

    def write_frame(self, channel_id: int, log_time_ns: int, frame: bytes) -> bool:
        """Enqueue one raw MAVLink frame (publish time = log time; the writer takes the sequence number from the
        frame's header): one short tuple, nothing derived here."""
        if not self._admit(channel_id):
            return False
        self._queue.append((channel_id, log_time_ns, frame))
        return True

    def write_frames(self, channel_id: int, log_time_ns: int, frames: list) -> bool:
        """Enqueue the raw MAVLink frames of one read (or one send): one queue entry, one message a frame in the
        file, in order, each with log time log_time_ns (as write_frame). `frames` (bytes or bytearray each) must
        not change later. Dropped whole when the queue is full (each frame counted)."""
        if not frames:
            return True
        if not self._admit(channel_id, len(frames)):
            return False
        self._queue.append((channel_id, log_time_ns, frames))
        return True

    def write_encoded(self, channel_id: int, log_time_ns: int, codec: str, payload: object,
                      publish_time_ns: int | None = None, sequence: int = 0) -> bool:
        """Enqueue `payload` (plain data), serialised by `logs.writer_proc.CODECS[codec]` in the writer. The payload
        must not change later."""
        if not self._admit(channel_id):
            return False
        self._queue.append((channel_id, log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns,
                            sequence, payload, codec))
        return True

    def write_world(self, channel_id: int, item: tuple) -> bool:
        """Enqueue one world step (`logs.frame.pack_step`: `("world", frame, t_ns, events, (width_m, height_m), obs,
        actions, rewards, observe_in_writer)` as plain data), expanded into its messages in the writer (counted as
        one message against channel_id)."""
        if not self._admit(channel_id):
            return False
        self._queue.append(item)
        return True

    # -- lifecycle -------------------------------------------------------------------------------------
    def stats(self) -> dict:
        """Counters; `written` (messages in the file) is known once the writer has finished, at close."""
        return {"enqueued": self.enqueued, "written": self.written, "dropped": self.dropped,
                "dropped_by_topic": dict(self.dropped_by_topic), "queue_high_water": self.queue_high_water,
                "queue_max": self._queue_max, **({"rerun_error": self.rerun_error} if self.rerun_error else {})}

    def close(self, end_metadata: dict[str, str] | None = None) -> dict:
        """Drain the queue, write the end metadata, summary and footer; return the final stats."""
        if self._closed:
            return self.stats()
        self._closed = True
        if end_metadata is not None:
            self._queue.append(("end_metadata", {**{k: str(v) for k, v in end_metadata.items()},
                                                 "dropped": str(self.dropped),
                                                 "dropped_by_topic": json.dumps(dict(self.dropped_by_topic),
                                                                                sort_keys=True)}))
        self._queue.append(_STOP)
        self._wake.set()
        self._thread.join()
        if self._pid is not None:
            self._finish_process()
        elif self._error is None:
            try:
                self.written = self._sink.finish()
            except Exception as err:  # noqa: BLE001
                self._error = err
        if self._error is not None:
            raise LogError(f"{self.path}: writing failed ({self._error})")
        return self.stats()

    def _finish_process(self) -> None:
        os.close(self._data_fd)          # EOF for the writer if the STOP never got through
        with os.fdopen(self._result_fd, "rb") as f:
            result = f.read()
        rc = os.waitstatus_to_exitcode(os.waitpid(self._pid, 0)[1])
        try:
            report = json.loads(result.decode() or "{}")
        except ValueError:
            report = {}
        self.written = int(report.get("written", self.written))
        self.rerun_error = report.get("rerun_error")
        if report.get("error"):          # the writer's own reason beats the broken pipe it left behind
            self._error = report["error"]
        if rc != 0 and self._error is None:
            self._error = f"writer process exited with status {rc}"

    # -- producer-side threads -------------------------------------------------------------------------
    def _feed(self) -> None:
        """Move what has queued to the writer process, a batch at a time (pickled, length-prefixed), every
        _FEED_INTERVAL_S or at once when close() wakes it."""
        queue, fd, wake = self._queue, self._data_fd, self._wake
        pop = queue.popleft
        while True:
            if not queue:
                wake.wait(_FEED_INTERVAL_S)
                continue
            batch = [pop() for _ in range(len(queue))]
            stop = batch[-1] is _STOP
            data = pickle.dumps(batch, protocol=pickle.HIGHEST_PROTOCOL)
            try:
                view = memoryview(_HEADER.pack(len(data)) + data)
                while view:
                    view = view[os.write(fd, view):]
            except OSError as err:               # the writer process is gone
                if self._error is None:
                    self._error = f"writer process: {err}"
                return
            if stop:
                return
            wake.wait(_FEED_INTERVAL_S)

    def _run_sink(self) -> None:
        """process=False: the sink in this thread."""
        queue, sink = self._queue, self._sink
        pop = queue.popleft
        while True:
            if not queue:
                sink.idle()
                time.sleep(0.002)
                continue
            batch = [pop() for _ in range(min(len(queue), 4096))]
            stop = batch[-1] is _STOP
            try:
                sink.handle_batch(batch[:-1] if stop else batch)
            except Exception as err:  # noqa: BLE001 - raised from close(); the thread must not die
                if self._error is None:
                    self._error = err
            if stop:
                return
