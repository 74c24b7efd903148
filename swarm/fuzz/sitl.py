"""Fuzz a running SITL with hostile MAVLink input over its real TCP sockets; count crashes and state changes.

`FuzzTarget` serves a SITL (in this process, so its state can be read) held still: lockstep with a step timeout
no run reaches, every vehicle armed, in GUIDED and flying, vehicle 1 with a setpoint, vehicle 2 switched to
LOITER, the others waiting for their first setpoint. The world therefore waits for ever: a hostile frame taken as
a setpoint would step it, one taken as a command would change a mode, an arming, a parameter or a mission.

State (what no invalid frame may change), per vehicle: armed, mode, flying, lost, the setpoint it flies and when
it came, the setpoint-timeout flag, the forced-disarm request, home, kinematics (position, speed, heading, rate),
every parameter value, the fence/rally/mission items, and each open link's message intervals; for the world:
the episode, its step count, every UAV's position, speed, heading, presence and liveness; the signing keys.

A crash is the serving thread raising or dying, or a link that stops answering: after every batch each hostile
connection gets zero padding (which completes any partial frame) and a TIMESYNC probe with a fresh nonce, and
must echo it within `probe_timeout_s`. Kinds of input: `swarm.fuzz.frames`.
"""

from __future__ import annotations

import collections
import hashlib
import socket
import struct
import threading
import time
import traceback
from dataclasses import dataclass, field

from sim.config import ScenarioConfig
from sim.mavlink.signing import signing_timestamp
from swarm.fuzz import frames as ff
from sim.sitl.server import Sitl, SitlOptions
from sim.sitl.telemetry import STREAMABLE
from sim.sitl.wire import mavlink

M = mavlink
STREAM_IDS = tuple(sorted(STREAMABLE))
REFUSAL_COUNTERS = ("bad_frame", "unknown_message", "bad_setpoint", "refused_command", "other_target",
                    "refused_param_set", "unknown_param", "mission_refused", "bad_stream_request", "unsigned",
                    "bad_signature", "replayed")


class FuzzError(RuntimeError):
    """The fuzz target could not be set up."""


class Peer:
    """One client TCP connection (blocking socket, pymavlink codec; signed when given a key)."""

    def __init__(self, endpoint: str, sysid: int, key: bytes | None = None, link_id: int = 0,
                 timeout_s: float = 5.0, record: bool = False):
        _, host, port = endpoint.split(":")
        self.sock = socket.create_connection((host, int(port)), timeout=timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.codec = M.MAVLink(None, sysid, 190)
        self.codec.robust_parsing = True
        if key is not None:
            s = self.codec.signing
            s.secret_key, s.sign_outgoing, s.link_id, s.timestamp = key, True, link_id, signing_timestamp()
        self.record = record
        self.sent: list[bytes] = []             # what it sent, when recording (replayed by the fuzzer)

    def send(self, msg) -> bytes:
        data = msg.pack(self.codec)
        self.codec.seq = (self.codec.seq + 1) % 256
        self.sock.sendall(data)
        if self.record:
            self.sent.append(data)
        return data

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def wait(self, pred, timeout_s: float = 5.0):
        """The first message meeting `pred`, or None after `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(min(left, 0.5))
            try:
                data = self.sock.recv(65536)
            except socket.timeout:
                continue
            except OSError:
                return None
            if not data:
                return None
            for msg in self.codec.parse_buffer(data) or ():
                if pred(msg):
                    return msg
        return None

    def drain(self) -> None:
        self.sock.settimeout(0.0)
        try:
            while self.sock.recv(1 << 20):
                pass
        except (BlockingIOError, socket.timeout, OSError):
            pass

    def command(self, sysid: int, command: int, *params: float) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(M.MAVLink_command_long_message(sysid, 1, command, 0, *p))
        ack = self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command)
        return None if ack is None else ack.result

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:
            pass


@dataclass
class FuzzReport:
    """What a fuzz run tried and found."""

    frames: int = 0                 # frames (or byte blobs) sent
    items: int = 0                  # generated inputs (a flood is one item of many frames)
    bytes_sent: int = 0
    batches: int = 0
    crashes: int = 0                # the serving thread raised or died, or a link stopped answering probes
    state_changes: int = 0          # batches after which the vehicles' or the world's state differed
    by_kind: collections.Counter = field(default_factory=collections.Counter)
    findings: list[str] = field(default_factory=list)   # the first few crashes and changes, reproducible
    refusals: dict[str, int] = field(default_factory=dict)  # the SITL's own counters of refused input
    seconds: float = 0.0
    signed: bool = False
    seed: int = 0

    @property
    def ok(self) -> bool:
        return self.crashes == 0 and self.state_changes == 0

    def to_dict(self) -> dict:
        return {"frames": self.frames, "items": self.items, "bytes": self.bytes_sent, "batches": self.batches,
                "crashes": self.crashes, "state_changes": self.state_changes, "seconds": round(self.seconds, 2),
                "signed": self.signed, "seed": self.seed, "by_kind": dict(sorted(self.by_kind.items())),
                "refusals": self.refusals, "findings": self.findings}

    def summary(self) -> str:
        return (f"{self.frames} frames ({self.items} inputs, {self.bytes_sent / 1e6:.1f} MB, {self.batches} "
                f"batches) in {self.seconds:.1f} s: crashes {self.crashes}, state changes by invalid frames "
                f"{self.state_changes}")


def sitl_state(sitl: Sitl) -> dict:
    """The state no invalid frame may change (see the module docstring)."""
    ep = sitl.episode
    w = ep.world
    state: dict = {"episode": (ep.index, ep.started, ep.outcome.name),
                   "world": (int(w.step[0]), w.pos_m.tobytes(), w.speed_m_s.tobytes(), w.heading_rad.tobytes(),
                             w.present.tobytes(), w.alive.tobytes()),
                   "signing": tuple(hashlib.sha256(s.key).hexdigest() for s in sitl._signing.values())}
    for v in sitl.vehicles:
        state[f"vehicle {v.sysid}"] = (
            v.armed, v.mode, v.in_air, v.lost, v.timed_out, v.crash_requested, v.setpoint, v.setpoint_us,
            v.home_enu_m, v.kin, tuple((p.name, p.value) for p in v.params),
            tuple((k, tuple(items)) for k, items in sorted(v.missions.items.items())))
        for link in list(v.links):
            state[f"vehicle {v.sysid} link {id(link)}"] = tuple(link.streams.interval_us(i) for i in STREAM_IDS)
    return state


def state_diff(before: dict, after: dict) -> list[str]:
    """Keys whose values differ (links that closed or opened in between are not a change)."""
    return [k for k in before.keys() & after.keys() if before[k] != after[k]]


class FuzzTarget:
    """A SITL held still for fuzzing, its trusted control links, and one hostile connection per vehicle."""

    def __init__(self, cfg: ScenarioConfig, evader, n_pursuers: int = 3, seed: int = 0,
                 signing_key: bytes | None = None, probe_timeout_s: float = 5.0):
        if n_pursuers < 3:
            raise FuzzError("the fuzz target needs at least 3 vehicles (one with a setpoint, one in LOITER, "
                            "one waiting)")
        self.key, self.probe_timeout_s = signing_key, probe_timeout_s
        options = SitlOptions(n_pursuers=n_pursuers, seed=seed, tcp_base_port=0, lockstep=True,
                              lockstep_timeout_s=1e9, speedup=20.0, signing_key=signing_key)
        self.sitl = Sitl(cfg, options, evader)
        self.error: str | None = None
        self.control: list[Peer] = []
        self.hostile: list[Peer] = []
        self.contexts: list[ff.Context] = []
        self._nonce = 1
        self._thread: threading.Thread | None = None

    # -- life ---------------------------------------------------------------------------------------
    def __enter__(self) -> "FuzzTarget":
        self.sitl.open()
        self._thread = threading.Thread(target=self._serve, name="fuzz-sitl", daemon=True)
        self._thread.start()
        try:
            self._setup()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        for peer in self.control + self.hostile:
            peer.close()
        self.sitl.stop()
        if self._thread is not None:
            self._thread.join(10)

    def _serve(self) -> None:
        try:
            self.sitl.serve()
        except BaseException:   # a crash is the finding: keep it for the report
            self.error = traceback.format_exc()

    def _setup(self) -> None:
        sitl, key = self.sitl, self.key
        for i, ep in enumerate(sitl.endpoints):
            peer = Peer(ep["tcp"], 250, key, link_id=i, record=True)
            self.control.append(peer)
            sysid = ep["sysid"]
            if peer.command(sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
                raise FuzzError(f"vehicle {sysid} did not arm")
            if peer.command(sysid, M.MAV_CMD_DO_SET_MODE, 1, M.COPTER_MODE_GUIDED) != M.MAV_RESULT_ACCEPTED:
                raise FuzzError(f"vehicle {sysid} refused GUIDED")
        _wait(lambda: sitl.episode.started, "the episode did not start")
        first, second = sitl.vehicles[0], sitl.vehicles[1]
        self.control[1].send(M.MAVLink_set_mode_message(second.sysid, 1, M.COPTER_MODE_LOITER))
        _wait(lambda: second.mode.value == "LOITER", "vehicle 2 did not switch to LOITER")
        self.control[0].send(M.MAVLink_set_position_target_local_ned_message(
            0, first.sysid, 1, M.MAV_FRAME_LOCAL_NED, 0x09C7, 0, 0, 0, 1.5, 1.5, 0, 0, 0, 0, 0.78, 0))
        _wait(lambda: first.setpoint is not None, "vehicle 1 did not take its setpoint")
        for i, ep in enumerate(sitl.endpoints):
            peer = Peer(ep["tcp"], 200 + i, key, link_id=100 + i)
            self.hostile.append(peer)
            self.contexts.append(ff.Context(ep["sysid"], len(sitl.endpoints), peer.codec, key is not None,
                                            recorded=list(self.control[i].sent)))
        if not self.probe():
            raise FuzzError("the hostile links do not answer")

    # -- one batch ----------------------------------------------------------------------------------
    def probe(self) -> bool:
        """Pad and probe every hostile link; True when each echoed its nonce (the SITL read all sent before)."""
        ok = True
        for peer in self.control:               # they get every link's STATUSTEXT and PARAM_VALUE: keep up
            peer.drain()
        for peer in self.hostile:
            nonce = self._nonce = self._nonce + 1
            try:
                peer.send_raw(ff.PAD)
                peer.send(M.MAVLink_timesync_message(0, nonce))
            except OSError:
                return False
            reply = peer.wait(lambda m: m.get_type() == "TIMESYNC" and m.ts1 == nonce, self.probe_timeout_s)
            ok = ok and reply is not None
        return ok

    def alive(self) -> bool:
        return self.error is None and self._thread is not None and self._thread.is_alive()

    def send(self, vehicle: int, frames: list[bytes]) -> int:
        """Send frames (then padding) on vehicle `vehicle`'s hostile link; returns bytes sent."""
        data = b"".join(frames) + ff.PAD
        peer = self.hostile[vehicle]
        try:
            peer.send_raw(data)
        except OSError:           # the SITL went away: the probe after the batch reports it
            return 0
        peer.drain()
        return len(data)

    def churn(self, rng, vehicle: int) -> int:
        """Open a few short connections to one vehicle, send junk, drop them (some with a reset)."""
        sent = 0
        for _ in range(rng.randint(1, 6)):
            try:
                sock = socket.create_connection(self._address(vehicle), timeout=2)
            except OSError:
                return sent
            data = rng.randbytes(rng.randint(0, 512))
            try:
                sock.sendall(data)
                sent += len(data)
                if rng.random() < 0.5:    # close with a reset instead of a FIN
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            except OSError:
                pass
            finally:
                sock.close()
        return sent

    def _address(self, vehicle: int) -> tuple[str, int]:
        _, host, port = self.sitl.endpoints[vehicle]["tcp"].split(":")
        return host, int(port)


def run_fuzz(cfg: ScenarioConfig, evader, *, frames: int = 0, seconds: float = 10.0, seed: int = 0,
             signing_key: bytes | None = None, n_pursuers: int = 3, batch: int = 20, progress=None) -> FuzzReport:
    """Fuzz a fresh FuzzTarget until `frames` frames (0: no limit) or `seconds` have gone; the report."""
    rng = ff.new_rng(seed)
    report = FuzzReport(signed=signing_key is not None, seed=seed)
    names = sorted(ff.kinds(report.signed)) + ["connect_churn"]
    start = time.monotonic()
    with FuzzTarget(cfg, evader, n_pursuers, seed, signing_key) as target:
        baseline = sitl_state(target.sitl)
        while not _done(report, frames, seconds, start):
            items = [(rng.choice(names), rng.randrange(len(target.hostile))) for _ in range(batch)]
            baseline = _batch(target, rng, items, baseline, report)
            if progress is not None:
                progress(report)
            if not target.alive():
                break
        report.refusals = {k: v for k, v in target.sitl.stats().items() if k in REFUSAL_COUNTERS}
    report.seconds = time.monotonic() - start
    return report


def run_items(target: FuzzTarget, items: list[tuple[str, int, list[bytes]]], report: FuzzReport,
              baseline: dict) -> dict:
    """Send given (kind, vehicle, frames) items as one batch, probe, compare state; the new baseline."""
    for kind, vehicle, frames in items:
        report.bytes_sent += target.send(vehicle, frames)
        report.frames += len(frames)
        report.items += 1
        report.by_kind[kind] += 1
    return _check(target, report, baseline, [(k, v, b"".join(f)[:64].hex()) for k, v, f in items])


def _batch(target: FuzzTarget, rng, items: list[tuple[str, int]], baseline: dict, report: FuzzReport) -> dict:
    table = ff.kinds(report.signed)
    sent = []
    for kind, vehicle in items:
        if kind == "connect_churn":
            report.bytes_sent += target.churn(rng, vehicle)
            frames = []
        else:
            frames = ff.draw(kind, rng, target.contexts[vehicle], table)
            report.bytes_sent += target.send(vehicle, frames)
        report.frames += max(1, len(frames))
        report.items += 1
        report.by_kind[kind] += 1
        sent.append((kind, vehicle, b"".join(frames)[:64].hex()))
    return _check(target, report, baseline, sent)


def _check(target: FuzzTarget, report: FuzzReport, baseline: dict, sent: list) -> dict:
    report.batches += 1
    answered = target.probe()
    if not target.alive() or not answered:
        report.crashes += 1
        why = target.error or ("the serving thread died" if not target.alive() else "a link stopped answering")
        _note(report, f"crash after batch {report.batches} (seed {report.seed}): {why}; inputs {sent}")
    after = sitl_state(target.sitl)
    changed = state_diff(baseline, after)
    if changed:
        report.state_changes += 1
        _note(report, f"state change after batch {report.batches} (seed {report.seed}): {sorted(changed)}; "
                      f"inputs {sent}")
    return after


def _note(report: FuzzReport, text: str) -> None:
    if len(report.findings) < 10:
        report.findings.append(text)


def _done(report: FuzzReport, frames: int, seconds: float, start: float) -> bool:
    if frames and report.frames >= frames:
        return True
    return bool(seconds) and time.monotonic() - start >= seconds


def _wait(cond, what: str, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise FuzzError(what)
        time.sleep(0.01)
