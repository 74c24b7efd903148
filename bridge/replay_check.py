"""`swarm replay RUN.mcap --to-bridge`: fly the bridge again on a run's recorded telemetry and check that it sends
the recorded setpoints, byte for byte (a regression check for the whole bridge: decoding, vehicle state, enemy
track, snapshot, the task's `sim.observe`, the policy, setpoint encoding).

How: the run log's `/mavlink/<sysid>/from_vehicle` channels hold every frame each link read, exactly as on the
wire, stamped with the time of the read that returned it (one stamp per read). A `Bridge` is built with the
options in the log's `swarm.bridge` record, and instead of sockets each slot's `Link` is fed those reads, in
receive order across all links, through the link's own codec (`Link.decode`); the bridge's clock is virtual and
follows the recorded receive times (a wait of T seconds delivers the reads recorded within T, else lets T pass),
so timeouts, retries and lockstep ticks fall as they fell in the run. Everything the bridge sends is kept, not
sent. Its `SET_POSITION_TARGET_LOCAL_NED` frames are compared, per vehicle and in order, with the recorded
`/mavlink/<sysid>/to_vehicle` ones.

What "byte for byte" covers, per MAVLink 2 frame: magic, payload length, incompat_flags except the signed bit
(0x01), compat_flags, sequence number, system and component id, message id, the payload, and the CRC (when both
frames are signed alike, as the CRC covers the signed bit). Not compared: the 13-byte signature block (link id,
48-bit timestamp, signature), which carries the time of sending and so differs on every run by design.

Exact for lockstep runs (`swarm demo`, `swarm fly --lockstep`): a tick fires on a telemetry instant, whatever the
timing. A real-time run ticks on the wall clock; its replay ticks at the recorded times, but a read that fell
within a millisecond of a tick may land on the other side of it. Frames a link read from other system ids than
its vehicle's are logged on their own channel and not fed back (the bridge ignores them, counted).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Callable

from bridge.errors import BridgeError
from bridge.link import Link
from bridge.session import BRIDGE_METADATA, Bridge, BridgeOptions
from bridge.setpoints import SetpointMode
from bridge.swarm_link import SwarmLink
from bridge.vehicle import VehicleState
from bridge.wire import mavlink as M, new_codec
from sim.config import ConfigError, ScenarioConfig

SETPOINT_MSGID = M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED
SIGNED = 0x01                 # MAVLINK_IFLAG_SIGNED
HEADER_FIELDS = ("magic", "len", "incompat_flags", "compat_flags", "seq", "sysid", "compid", "msgid")


class ReplayError(BridgeError):
    """The log cannot be replayed into the bridge (no bridge record, no frames); the message says why."""


# -- what the log holds ------------------------------------------------------------------------------------
@dataclass
class Recording:
    cfg: ScenarioConfig
    options: BridgeOptions
    sysids: list[int]                                  # slot order
    reads: list[tuple[int, int, bytes]]                # (receive time ns, slot, bytes of one read), in order
    sent: dict[int, list[tuple[int, bytes]]]           # sysid -> [(send time ns, frame)]
    ignored_channels: list[str] = field(default_factory=list)


def scenario_of(log) -> ScenarioConfig:
    text = log.metadata.get("scenario_config", "")
    try:
        data = json.loads(text) if text else {}
        return ScenarioConfig.from_dict(data, where=f"{log.path} scenario_config") if data else ScenarioConfig()
    except (json.JSONDecodeError, ConfigError) as err:
        raise ReplayError(f"{log.path}: unreadable scenario_config metadata ({err})") from None


def options_of(log) -> tuple[BridgeOptions, list[int]]:
    record = getattr(log, "records", {}).get(BRIDGE_METADATA)
    if record is None:
        raise ReplayError(f"{log.path}: no `{BRIDGE_METADATA}` record: this run was not flown by the bridge (only "
                          f"`swarm demo` and `swarm fly` runs are), or the bridge never heard every vehicle")
    try:
        opts = json.loads(record["options"])
        sysids = json.loads(record["sysids"])
        opts["mode"] = SetpointMode(opts["mode"])
        options = BridgeOptions(**opts)
    except (KeyError, ValueError, TypeError) as err:
        raise ReplayError(f"{log.path}: unreadable `{BRIDGE_METADATA}` record ({type(err).__name__}: {err})") from None
    if len(sysids) != len(options.urls) or any(not isinstance(s, int) for s in sysids):
        raise ReplayError(f"{log.path}: `{BRIDGE_METADATA}` names {len(options.urls)} link(s) but system ids {sysids}")
    return options, sysids


def read_recording(log) -> Recording:
    cfg = scenario_of(log)
    options, sysids = options_of(log)
    slot_of = {f"/mavlink/{s}/from_vehicle": k for k, s in enumerate(sysids)}
    wanted = {f"/mavlink/{s}/to_vehicle" for s in sysids} | set(slot_of)
    ignored = sorted(t for t in log.topics() if t.startswith("/mavlink/") and t.endswith("/from_vehicle")
                     and t not in slot_of)
    reads: list[list] = []
    last: dict[int, list] = {}
    sent: dict[int, list[tuple[int, bytes]]] = {s: [] for s in sysids}
    for msg in log.messages(wanted):
        if msg.topic in slot_of:
            k = slot_of[msg.topic]
            cur = last.get(k)
            if cur is not None and cur[0] == msg.log_time_ns:       # one read: one receive time
                cur[2] += msg.data
            else:
                last[k] = cur = [msg.log_time_ns, k, bytearray(msg.data)]
                reads.append(cur)
        else:
            sent[int(msg.topic.split("/")[2])].append((msg.log_time_ns, bytes(msg.data)))
    if not reads:
        raise ReplayError(f"{log.path}: no recorded frames from the vehicles ({', '.join(sorted(slot_of))})")
    reads.sort(key=lambda r: (r[0], r[1]))                            # stable: file order within a stamp
    return Recording(cfg, options, sysids, [(t, k, bytes(b)) for t, k, b in reads], sent, ignored)


# -- the bridge on recorded frames -----------------------------------------------------------------------
class VirtualClock:
    def __init__(self, t_s: float):
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


class ReplayLink(Link):
    """A Link whose input is recorded reads and whose output is kept (nothing is sent anywhere)."""

    def __init__(self, url: str, clock: VirtualClock):
        super().__init__(url)
        self.clock = clock
        self.pending: bytes | None = None
        self.sent: list[tuple[float, bytes]] = []

    def fileno(self) -> int:
        return -1

    def read(self) -> list:
        data, self.pending = self.pending, None
        if self.closed or not data:
            return []
        return self.decode(data, int(self.clock() * 1e9))

    def send(self, msg) -> None:
        if self.closed:
            return
        self.counters["tx"] += 1
        self.sent.append((self.clock(), bytes(msg.pack(self.codec))))

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True


class ReplaySwarmLink(SwarmLink):
    """SwarmLink whose waits deliver the recorded reads in receive order and move the virtual clock."""

    def __init__(self, links, vehicles, enemy, reads: list[tuple[int, int, bytes]], clock: VirtualClock, **kw):
        self.reads, self.next_read, self.vclock = reads, 0, clock
        self.empty_pumps_after_end = 0
        super().__init__(links, vehicles, enemy, clock=clock, **kw)

    def _open_selector(self):
        return None

    def _ready(self, timeout_s: float) -> list[int]:
        now, timeout_s = self.vclock.t_s, max(0.0, timeout_s)
        if self.next_read < len(self.reads):
            t_ns, slot, data = self.reads[self.next_read]
            if t_ns * 1e-9 <= now + timeout_s:
                self.vclock.t_s = max(now, t_ns * 1e-9)
                self.links[slot].pending = data
                self.next_read += 1
                return [slot]
        else:
            self.empty_pumps_after_end += 1
        self.vclock.t_s = now + timeout_s
        return []

    @property
    def delivered_all(self) -> bool:
        return self.next_read >= len(self.reads)

    def _done_with(self, i: int) -> None:
        pass

    def close(self) -> None:
        for link in self.links:
            link.close()


class ReplayBridge(Bridge):
    def __init__(self, rec: Recording, policy: Callable, say: Callable[[str], None]):
        self.rec = rec
        self.vclock = VirtualClock(rec.reads[0][0] * 1e-9)
        super().__init__(rec.cfg, policy, rec.options, log=None, say=say, clock=self.vclock)

    def _open_links(self) -> list[Link]:
        return [ReplayLink(url, self.vclock) for url in self.opt.urls]

    def _swarm_link(self, links, vehicles: list[VehicleState]) -> SwarmLink:
        from bridge.enemy import EnemyTrack
        return ReplaySwarmLink(links, vehicles, EnemyTrack(self.opt.enemy_icao), self.rec.reads, self.vclock,
                               on_event=self._event)

    def should_stop(self) -> bool:
        """Stop where the run stopped: right after the last recorded read if the run sent nothing after it
        (it stopped there), else at the first wait after it (the run ticked on it, then stopped)."""
        link = self.link
        if not link.delivered_all:
            return False
        last_rx = self.rec.reads[-1][0]
        sent_after = any(t > last_rx for frames in self.rec.sent.values() for t, _ in frames)
        return not sent_after or link.empty_pumps_after_end > 0


# -- comparing frames --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Difference:
    tick: int                  # the control tick (0 = the first setpoint instant of that vehicle)
    sysid: int
    index: int                 # the setpoint frame's index among that vehicle's setpoints
    time_boot_ms: int | None
    field: str
    recorded: object
    replayed: object

    def __str__(self) -> str:
        when = f"tick {self.tick}" + (f" (time_boot_ms {self.time_boot_ms})" if self.time_boot_ms is not None else "")
        return (f"{when}, vehicle {self.sysid}, setpoint #{self.index}: {self.field} recorded {self.recorded!r}, "
                f"replayed {self.replayed!r}")


@dataclass
class ReplayResult:
    ok: bool
    compared: dict[int, int]                      # sysid -> setpoint frames compared
    recorded: dict[int, int]                      # sysid -> recorded setpoint frames
    replayed: dict[int, int]                      # sysid -> replayed setpoint frames
    first_difference: Difference | None = None
    ticks: int = 0
    ended: str = ""
    error: str = ""
    other_frames: str = ""
    notes: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        total = sum(self.compared.values())
        lines = [f"replayed into the bridge: {self.ticks} ticks ({self.ended or 'did not fly'}), "
                 f"{sum(self.replayed.values())} setpoint frames sent, {sum(self.recorded.values())} recorded"]
        if self.error:
            lines.append(f"  the replayed bridge stopped with an error: {self.error}")
        if self.first_difference is not None:
            lines.append(f"  first difference: {self.first_difference}")
        if self.other_frames:
            lines.append(f"  other frames to the vehicles: {self.other_frames}")
        lines += [f"  note: {n}" for n in self.notes]
        lines.append(f"MATCH: {total} setpoint frames equal byte for byte (signature blocks excluded)" if self.ok
                     else "MISMATCH: the bridge no longer sends what it sent in this run")
        return "\n".join(lines)


def split_frame(frame: bytes) -> dict[str, object]:
    """A MAVLink 2 frame's header fields, payload and CRC (the signature block left out)."""
    n = frame[1]
    return {"magic": frame[0], "len": n, "incompat_flags": frame[2] & ~SIGNED, "signed": bool(frame[2] & SIGNED),
            "compat_flags": frame[3], "seq": frame[4], "sysid": frame[5], "compid": frame[6],
            "msgid": int.from_bytes(frame[7:10], "little"), "payload": bytes(frame[10:10 + n]),
            "crc": bytes(frame[10 + n:12 + n])}


def _msgid(frame: bytes) -> int | None:
    if len(frame) >= 12 and frame[0] == 0xFD:
        return int.from_bytes(frame[7:10], "little")
    return None


def _decode(frame: bytes):
    codec = new_codec()
    try:
        return codec.decode(bytearray(frame))
    except Exception:  # noqa: BLE001 - pymavlink raises MAVError or struct errors for a frame it cannot decode
        return None


def frame_difference(recorded: bytes, replayed: bytes) -> tuple[str, object, object] | None:
    """(field, recorded value, replayed value) of the first difference in what the bridge decides, or None."""
    if recorded[:1] != b"\xfd" or replayed[:1] != b"\xfd" or len(recorded) < 12 or len(replayed) < 12:
        return ("frame", recorded.hex(), replayed.hex()) if recorded != replayed else None
    a, b = split_frame(recorded), split_frame(replayed)
    for name in HEADER_FIELDS:
        if a[name] != b[name]:
            return name, a[name], b[name]
    if a["payload"] != b["payload"]:
        ma, mb = _decode(recorded), _decode(replayed)
        if ma is not None and mb is not None:
            for name in ma.get_fieldnames():
                va, vb = getattr(ma, name), getattr(mb, name)
                if va != vb and not (va != va and vb != vb):            # NaN == NaN here
                    return name, va, vb
        pos = next(i for i, (x, y) in enumerate(zip(a["payload"], b["payload"])) if x != y)
        return f"payload byte {pos}", a["payload"].hex(), b["payload"].hex()
    if a["signed"] == b["signed"] and a["crc"] != b["crc"]:
        return "crc", a["crc"].hex(), b["crc"].hex()
    return None


def _time_boot_ms(frame: bytes) -> int | None:
    n = frame[1] if len(frame) > 1 else 0
    payload = bytes(frame[10:10 + n]) + bytes(4)
    return int.from_bytes(payload[:4], "little") if frame[:1] == b"\xfd" else None


def compare(recorded: dict[int, list[bytes]], replayed: dict[int, list[bytes]]) -> tuple[Difference | None, dict]:
    """The earliest difference (by tick, then system id) between two vehicles -> setpoint frames maps."""
    firsts: list[Difference] = []
    compared: dict[int, int] = {}
    for sysid in sorted(set(recorded) | set(replayed)):
        rec, rep = recorded.get(sysid, []), replayed.get(sysid, [])
        ticks: dict[int | None, int] = {}
        compared[sysid] = 0
        for k in range(max(len(rec), len(rep))):
            t_ms = _time_boot_ms(rec[k] if k < len(rec) else rep[k])
            tick = ticks.setdefault(t_ms, len(ticks))
            if k >= len(rec) or k >= len(rep):
                firsts.append(Difference(tick, sysid, k, t_ms, "setpoint count", len(rec), len(rep)))
                break
            diff = frame_difference(rec[k], rep[k])
            if diff is not None:
                firsts.append(Difference(tick, sysid, k, t_ms, *diff))
                break
            compared[sysid] += 1
    first = min(firsts, key=lambda d: (d.tick, d.sysid), default=None)
    return first, compared


def check_setpoints(log, policy: Callable, cfg: ScenarioConfig | None = None,
                    say: Callable[[str], None] | None = None) -> ReplayResult:
    """Fly the bridge on `log`'s recorded frames with `policy` (the swarm layer loads it from the log's metadata)
    and compare its setpoints with the recorded ones. ReplayError when the log cannot be replayed."""
    rec = read_recording(log)
    if cfg is not None:
        rec.cfg = cfg
    said: list[str] = []
    bridge = ReplayBridge(rec, policy, say or said.append)
    error, report = "", None
    try:
        report = bridge.fly(should_stop=bridge.should_stop).control
    except BridgeError as err:
        error = f"{type(err).__name__}: {err}"
    replayed_all = {s: [f for _, f in link.sent] for s, link in zip(rec.sysids, bridge.link.links)} \
        if bridge.link is not None else {s: [] for s in rec.sysids}
    recorded_all = {s: [f for _, f in frames] for s, frames in rec.sent.items()}
    pick = lambda frames, setpoint: [f for f in frames if (_msgid(f) == SETPOINT_MSGID) == setpoint]  # noqa: E731
    recorded = {s: pick(f, True) for s, f in recorded_all.items()}
    replayed = {s: pick(f, True) for s, f in replayed_all.items()}
    first, compared = compare(recorded, replayed)
    other_first, other_compared = compare({s: pick(f, False) for s, f in recorded_all.items()},
                                          {s: pick(f, False) for s, f in replayed_all.items()})
    n_other = sum(len(pick(f, False)) for f in recorded_all.values())
    other = (f"{n_other} recorded (commands, requests), all equal" if other_first is None else
             f"{n_other} recorded, first difference at frame #{other_first.index} to vehicle {other_first.sysid}: "
             f"{other_first.field} recorded {other_first.recorded!r}, replayed {other_first.replayed!r}")
    notes = []
    if rec.ignored_channels:
        notes.append(f"not fed back (other system ids than the bridge's vehicles): {', '.join(rec.ignored_channels)}")
    if log.cut_short:
        notes.append(f"the log was cut short ({log.cut_short_reason}): compared up to its end")
    ok = first is None and not error and sum(compared.values()) > 0
    if first is None and not error and not ok:
        notes.append("the run holds no setpoints to compare")
    return ReplayResult(ok, compared, {s: len(f) for s, f in recorded.items()},
                        {s: len(f) for s, f in replayed.items()}, first,
                        ticks=report.ticks if report else 0, ended=report.ended if report else "",
                        error=error, other_frames=other, notes=notes)
