"""Hostile MAVLink input, as bytes: every kind of frame a vehicle must refuse without a crash or a state change.

Each kind is a function `(rng, ctx) -> list[bytes]` (frames sent back to back); `rng` is a `random.Random` (or
hypothesis' `st.randoms()`, which then shrinks a failing case), `ctx` a `Context` naming the target vehicle and
the codecs to pack with. Kinds:

byte level (`BYTE_KINDS`; a fresh pymavlink parser must find no message in them, else they are drawn again):
- random_bytes, garbage_frames (MAVLink 1/2 markers and header-shaped noise), truncated, bad_crc, corrupt_byte
  (one byte changed, CRC kept), length_lie (length byte changed), bad_incompat (unknown incompat flags, CRC
  recomputed), oversized (a 255-byte payload claimed for a shorter message, CRC wrong), flood_bytes (64 KiB+);
well framed, content refused (`FRAME_KINDS`):
- unknown_msgid, unhandled_message (any dialect message the vehicle does not handle, random payload, right CRC),
  bad_setpoint (unsupported frame or mask, NaN, infinite or out-of-range used fields), bad_command (unsupported
  ids, NaN in used params, arm with param1 not 0/1, disarm in flight without force, unknown modes, intervals of
  unstreamable messages), bad_set_mode, bad_param_set (NaN, infinite, out of range, read-only, unknown names),
  mission_upload (uploads and clears, refused: the world is fixed), bad_stream_request, random_reads (parameter,
  mission and message requests with any index or id: answered, nothing changes), other_target (a valid
  command for another system or component), oversized_payload (a refused setpoint in a 255-byte payload, right
  CRC), flood_frames (hundreds of refused frames at once);
signed links only (`SIGNED_KINDS`): unsigned_valid, mavlink1_valid, wrong_key (a valid command signed with
  another key, any timestamp), replay (a frame the trusted client sent earlier, again).
A `valid_control` frame (forced disarm, RTL, a parameter change, STABILIZE) is what the kinds above disguise; it
is not hostile, and the harness uses it to show that its state check sees a change.
"""

from __future__ import annotations

import math
import os
import random
import struct
from dataclasses import dataclass, field

from sim.mavlink.signing import signing_timestamp
from sim.sitl.commands import FORCE_ARM_MAGIC, HANDLED_COMMANDS
from sim.sitl.streams import STREAM_GROUPS
from sim.sitl.telemetry import STREAMABLE
from sim.sitl.vehicle import HANDLED_MESSAGES
from sim.sitl.wire import mavlink

M = mavlink
MAX_FRAME_BYTES = 280                    # MAVLink 2: 10 header + 255 payload + 2 CRC + 13 signature
PAD = bytes(MAX_FRAME_BYTES)             # zeros: completes any partial frame (bad CRC), then bad prefix bytes
KNOWN_COPTER_MODES = (0, 2, 3, 4, 5, 6, 17, 16, 7)   # modes the SITL knows (and a few it refuses) are avoided
NASTY_FLOATS = (math.nan, -math.nan, math.inf, -math.inf, 1e38, -1e38, 3.4028234663852886e38, 101.0, -101.0,
                1e9, 20.5, -20.5, 13.0, -13.0)
WRITABLE_PARAMS = {"GUID_TIMEOUT": (0.1, 60.0), "ADSB_RATE": (0.0, 50.0)}
READ_ONLY_PARAMS = ("SYSID_THISMAV", "SIM_DT", "SIM_SPD_MIN", "SIM_SPD_MAX", "SIM_ACC_MAX", "SIM_YAWRATE_MAX",
                    "FENCE_TOTAL", "RALLY_TOTAL", "SIM_PA_RADIUS")
UNHANDLED_TYPES = sorted(i for i, cls in M.mavlink_map.items()
                         if cls.msgname not in HANDLED_MESSAGES and i >= 0)


@dataclass
class Context:
    """What a kind needs: the target's system id, how many vehicles there are, and codecs to pack with."""

    sysid: int
    n_vehicles: int
    codec: M.MAVLink                        # the hostile peer's codec (signed with the real key on signed links)
    signed: bool = False
    recorded: list[bytes] = field(default_factory=list)   # frames the trusted client sent (for replay)

    def pack(self, msg, codec: M.MAVLink | None = None) -> bytes:
        codec = codec or self.codec
        data = msg.pack(codec)
        codec.seq = (codec.seq + 1) % 256
        return data


def raw_frame(msg_id: int, payload: bytes, seq: int = 0, src: tuple[int, int] = (200, 190), incompat: int = 0,
              crc_extra: int | None = None, length: int | None = None) -> bytes:
    """A MAVLink 2 frame built by hand (no signature block); CRC right unless told otherwise via crc_extra."""
    header = struct.pack("<BBBBBBBHB", M.PROTOCOL_MARKER_V2, len(payload) if length is None else length, incompat,
                         0, seq & 0xFF, src[0], src[1], msg_id & 0xFFFF, (msg_id >> 16) & 0xFF)
    if crc_extra is None:
        crc_extra = M.mavlink_map[msg_id].crc_extra if msg_id in M.mavlink_map else 0
    crc = M.x25crc(header[1:] + payload)
    crc.accumulate(struct.pack("B", crc_extra))
    return header + payload + struct.pack("<H", crc.crc)


def f32(value: float) -> float:
    """`value` as it arrives in a float field (float32 on the wire): range decisions are made on this."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def nasty(rng) -> float:
    return rng.choice(NASTY_FLOATS) if rng.random() < 0.8 else rng.uniform(-1e6, 1e6)


def other_sysid(rng, ctx: Context) -> int:
    choice = rng.randint(1, 254)
    return choice if choice != ctx.sysid else 255


# -- valid frames (what the hostile kinds disguise) ---------------------------------------------------------------
def valid_control(rng, ctx: Context, target: tuple[int, int] | None = None) -> M.MAVLink_message:
    """A valid message that changes the target vehicle's state if it is taken."""
    sysid, comp = target or (ctx.sysid, 1)
    pick = rng.randint(0, 3)
    if pick == 0:
        return M.MAVLink_command_long_message(sysid, comp, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, FORCE_ARM_MAGIC,
                                              0, 0, 0, 0, 0)
    if pick == 1:
        return M.MAVLink_command_long_message(sysid, comp, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0)
    if pick == 2:
        return M.MAVLink_param_set_message(sysid, comp, b"ADSB_RATE", rng.choice((7.5, 11.0, 0.5)),
                                           M.MAV_PARAM_TYPE_REAL32)
    return M.MAVLink_set_mode_message(sysid, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.COPTER_MODE_STABILIZE)


# -- byte level ---------------------------------------------------------------------------------------------------
def random_bytes(rng, ctx: Context) -> list[bytes]:
    return [rng.randbytes(rng.randint(1, 2048))]


def garbage_frames(rng, ctx: Context) -> list[bytes]:
    out = []
    for _ in range(rng.randint(1, 8)):
        magic = rng.choice((M.PROTOCOL_MARKER_V2, M.PROTOCOL_MARKER_V1))
        n = rng.randint(0, 255)
        out.append(bytes([magic, n]) + rng.randbytes(rng.randint(0, n + 20)))
    return out


def _valid_frame(rng, ctx: Context) -> bytes:
    return ctx.pack(valid_control(rng, ctx))


def truncated(rng, ctx: Context) -> list[bytes]:
    frame = _valid_frame(rng, ctx)
    cut = rng.randint(1, len(frame) - 1)
    while not any(frame[cut:]):          # zero padding would complete it: cut where a non-zero byte is lost
        cut -= 1
    return [frame[:cut]]


def bad_crc(rng, ctx: Context) -> list[bytes]:
    frame = bytearray(_valid_frame(rng, ctx))
    at = len(frame) - (15 if ctx.signed else 2)
    flip = rng.randint(1, 0xFFFF)
    frame[at], frame[at + 1] = frame[at] ^ (flip & 0xFF), frame[at + 1] ^ (flip >> 8)
    return [bytes(frame)]


def corrupt_byte(rng, ctx: Context) -> list[bytes]:
    frame = bytearray(_valid_frame(rng, ctx))
    at = rng.randint(0, len(frame) - 1)
    frame[at] ^= rng.randint(1, 255)
    return [bytes(frame)]


def length_lie(rng, ctx: Context) -> list[bytes]:
    frame = bytearray(_valid_frame(rng, ctx))
    frame[1] = (frame[1] + rng.randint(1, 255)) & 0xFF
    return [bytes(frame)]


def bad_incompat(rng, ctx: Context) -> list[bytes]:
    msg = valid_control(rng, ctx)
    payload = bytes(msg.pack(M.MAVLink(None, 200, 190))[10:-2])
    return [raw_frame(msg.id, payload, incompat=rng.randint(1, 127) << 1)]


def oversized(rng, ctx: Context) -> list[bytes]:
    msg = valid_control(rng, ctx)
    payload = bytes(msg.pack(M.MAVLink(None, 200, 190))[10:-2])
    return [raw_frame(msg.id, payload + rng.randbytes(255 - len(payload)), crc_extra=rng.randint(0, 255))
            + rng.randbytes(rng.randint(0, 40))]


def flood_bytes(rng, ctx: Context) -> list[bytes]:
    return [rng.randbytes(rng.randint(64 << 10, 256 << 10))]


# -- well framed, refused by content --------------------------------------------------------------------------------
def unknown_msgid(rng, ctx: Context) -> list[bytes]:
    msg_id = rng.randint(0, (1 << 24) - 1)
    while msg_id in M.mavlink_map:
        msg_id = rng.randint(0, (1 << 24) - 1)
    return [raw_frame(msg_id, rng.randbytes(rng.randint(1, 255)), crc_extra=rng.randint(0, 255))]


def unhandled_message(rng, ctx: Context) -> list[bytes]:
    msg_id = rng.choice(UNHANDLED_TYPES)
    size = M.mavlink_map[msg_id].unpacker.size
    return [raw_frame(msg_id, rng.randbytes(max(1, min(255, size + rng.randint(-4, 4)))))]


def _setpoint(rng, ctx: Context, frame: int, mask: int, vx=0.0, vy=0.0, afx=0.0, afy=0.0, yaw=0.0, rate=0.0):
    if rng.random() < 0.5:
        return M.MAVLink_set_position_target_local_ned_message(0, ctx.sysid, 1, frame, mask, 0, 0, 0, vx, vy, 0,
                                                               afx, afy, 0, yaw, rate)
    return M.MAVLink_set_position_target_global_int_message(0, ctx.sysid, 1, frame, mask, 0, 0, 0, vx, vy, 0,
                                                            afx, afy, 0, yaw, rate)


VALID_MASKS = (0x09C7, 0x05C7, 0x0DC7, 0x043F, 0x083F, 0x0C3F)
SUPPORTED_FRAMES = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_NED,
                    M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT)


def refused_setpoint(rng, ctx: Context):
    """A SET_POSITION_TARGET_* the vehicle must refuse (docs/SITL.md, "Refused")."""
    frame, pick = rng.choice(SUPPORTED_FRAMES), rng.randint(0, 3)
    if pick == 0:                                           # unsupported frame
        bad = rng.randint(0, 255)
        while bad in SUPPORTED_FRAMES:
            bad = rng.randint(0, 255)
        return _setpoint(rng, ctx, bad, rng.choice(VALID_MASKS), vx=1.0)
    if pick == 1:                                           # a position target
        return _setpoint(rng, ctx, frame, rng.randint(0, 0xFFFF) & ~0b11 | rng.choice((0, 1, 2)), vx=1.0)
    if pick == 2:                                           # velocity and acceleration both, or neither
        mask = rng.choice((0x0007, 0x0407, 0x0807, 0x0C07, 0x01FF, 0x05FF, 0x09FF, 0x0DFF))
        return _setpoint(rng, ctx, frame, mask, vx=1.0, afx=1.0)
    mask = rng.choice(VALID_MASKS)                          # a used field NaN, infinite or out of range
    use_vel, used_yaw, used_rate = not mask & 0b011000, not mask & 0x0400, not mask & 0x0800
    fields = {"vx": 1.0, "vy": 1.0} if use_vel else {"afx": 1.0, "afy": 1.0}
    targets = list(fields) + (["yaw"] if used_yaw else []) + (["rate"] if used_rate and not used_yaw else [])
    name = rng.choice(targets)
    value = nasty(rng)
    bound = {"yaw": 4 * math.pi, "rate": 20.0}.get(name, 100.0)
    if math.isfinite(value) and abs(f32(value)) <= bound:
        value = math.copysign(bound * rng.uniform(1.01, 1e6), value or 1.0)
    fields[name] = value
    return _setpoint(rng, ctx, frame, mask, **fields)


def bad_setpoint(rng, ctx: Context) -> list[bytes]:
    return [ctx.pack(refused_setpoint(rng, ctx))]


def refused_command(rng, ctx: Context):
    """A COMMAND_LONG / COMMAND_INT the vehicle must refuse (or, for reads, answer without a change)."""
    s, pick = ctx.sysid, rng.randint(0, 6)
    p = [0.0] * 7
    if pick == 0:                                           # unsupported
        command = rng.randint(0, 65535)
        while command in HANDLED_COMMANDS:
            command = rng.randint(0, 65535)
        p = [nasty(rng) for _ in range(7)]
    elif pick == 1:                                         # NaN / inf in a used param of arm / mode / interval
        command = rng.choice((M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_DO_SET_MODE, M.MAV_CMD_SET_MESSAGE_INTERVAL))
        used = {M.MAV_CMD_COMPONENT_ARM_DISARM: 2, M.MAV_CMD_DO_SET_MODE: 3}.get(command, 2)
        p = [rng.uniform(-5, 5) for _ in range(7)]
        p[rng.randint(0, used - 1)] = rng.choice((math.nan, math.inf, -math.inf))
    elif pick == 2:                                         # arm with a param1 that is neither 0 nor 1
        command = M.MAV_CMD_COMPONENT_ARM_DISARM
        p[0] = rng.choice((0.5, 2.0, -1.0, 1e9, 1.0000001, -0.0001))
        p[1] = rng.choice((0.0, float(FORCE_ARM_MAGIC)))
    elif pick == 3:                                         # disarm in flight without the force magic
        command = M.MAV_CMD_COMPONENT_ARM_DISARM
        p[1] = rng.choice((0.0, 1.0, 21195.0, 21197.0))
    elif pick == 4:                                         # DO_SET_MODE: no custom flag, or an unknown mode
        command = M.MAV_CMD_DO_SET_MODE
        if rng.random() < 0.5:
            p[0], p[1] = float(rng.randint(0, 255) & ~1), float(M.COPTER_MODE_STABILIZE)
        else:
            p[0], p[1] = 1.0, float(_unknown_copter_mode(rng))
    elif pick == 5:                                         # an interval for a message that does not stream
        command = M.MAV_CMD_SET_MESSAGE_INTERVAL
        msg_id = rng.randint(0, 100000)
        while msg_id in STREAMABLE:
            msg_id = rng.randint(0, 100000)
        p[0], p[1] = float(msg_id), rng.uniform(-1, 1e7)
    else:                                                   # an interval below -1
        command = M.MAV_CMD_SET_MESSAGE_INTERVAL
        p[0], p[1] = float(rng.choice(sorted(STREAMABLE))), -rng.uniform(1.5, 1e9)
    if rng.random() < 0.5 or pick == 0:
        return M.MAVLink_command_long_message(s, 1, command, 0, *p)
    x, y = (int(v) if math.isfinite(v) and abs(v) < 2**31 else 0 for v in p[4:6])
    if pick in (5, 6):
        x, y = 0, 0
    return M.MAVLink_command_int_message(s, 1, 0, command, 0, 0, p[0], p[1], p[2], p[3], x, y, p[6])


def _unknown_copter_mode(rng) -> int:
    mode = rng.randint(0, 1 << 31)
    while mode in KNOWN_COPTER_MODES or mode in (M.COPTER_MODE_BRAKE, M.COPTER_MODE_POSHOLD, M.COPTER_MODE_CIRCLE):
        mode = rng.randint(0, 1 << 31)
    return mode


def bad_command(rng, ctx: Context) -> list[bytes]:
    return [ctx.pack(refused_command(rng, ctx))]


def bad_set_mode(rng, ctx: Context) -> list[bytes]:
    if rng.random() < 0.5:
        msg = M.MAVLink_set_mode_message(ctx.sysid, rng.randint(0, 255) & ~1, M.COPTER_MODE_STABILIZE)
    else:
        msg = M.MAVLink_set_mode_message(ctx.sysid, 1, _unknown_copter_mode(rng))
    return [ctx.pack(msg)]


def refused_param_set(rng, ctx: Context):
    pick = rng.randint(0, 2)
    if pick == 0:
        name = rng.choice(sorted(WRITABLE_PARAMS))
        lo, hi = WRITABLE_PARAMS[name]
        value = nasty(rng)
        if math.isfinite(value) and lo <= f32(value) <= hi:    # -1e-300 is -0.0 on the wire: in range
            value = hi + 1 + abs(value)
    elif pick == 1:
        name, value = rng.choice(READ_ONLY_PARAMS), rng.uniform(-1e3, 1e3)
    else:
        name = "".join(rng.choice("ABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789") for _ in range(rng.randint(1, 16)))
        if name in WRITABLE_PARAMS or name in READ_ONLY_PARAMS:
            name = (name + "X")[:16]               # the longest real name has 15 characters
        value = rng.uniform(0.5, 5.0)
    return M.MAVLink_param_set_message(ctx.sysid, 1, name.encode("ascii"), value, M.MAV_PARAM_TYPE_REAL32)


def bad_param_set(rng, ctx: Context) -> list[bytes]:
    return [ctx.pack(refused_param_set(rng, ctx))]


def mission_upload(rng, ctx: Context) -> list[bytes]:
    mission_type = rng.choice((0, 1, 2, 255, rng.randint(0, 255)))
    if rng.random() < 0.5:
        msg = M.MAVLink_mission_count_message(ctx.sysid, 1, rng.randint(0, 65535), mission_type)
    else:
        msg = M.MAVLink_mission_clear_all_message(ctx.sysid, 1, mission_type)
    return [ctx.pack(msg)]


def bad_stream_request(rng, ctx: Context) -> list[bytes]:
    stream = rng.randint(0, 255)
    while stream in STREAM_GROUPS or stream == M.MAV_DATA_STREAM_ALL:
        stream = rng.randint(0, 255)
    return [ctx.pack(M.MAVLink_request_data_stream_message(ctx.sysid, 1, stream, rng.randint(0, 65535),
                                                           rng.randint(0, 1)))]


def random_reads(rng, ctx: Context) -> list[bytes]:
    """Requests that only read (answered, no state change), with any indices, ids and types."""
    s, pick = ctx.sysid, rng.randint(0, 4)
    if pick == 0:
        name = rng.choice(READ_ONLY_PARAMS + tuple(WRITABLE_PARAMS) + ("", "NOPE"))
        msg = M.MAVLink_param_request_read_message(s, 1, name.encode("ascii"), rng.randint(-32768, 32767))
    elif pick == 1:
        msg = M.MAVLink_mission_request_int_message(s, 1, rng.randint(0, 65535), rng.randint(0, 255))
    elif pick == 2:
        msg = M.MAVLink_mission_request_list_message(s, 1, rng.randint(0, 255))
    elif pick == 3:
        command = rng.choice((M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_GET_MESSAGE_INTERVAL))
        msg = M.MAVLink_command_long_message(s, 1, command, 0, float(rng.randint(-5, 100000)), *[nasty(rng)] * 6)
    else:
        msg = M.MAVLink_param_request_list_message(s, 1)
    return [ctx.pack(msg)]


def other_target(rng, ctx: Context) -> list[bytes]:
    msg = valid_control(rng, ctx)
    if msg.get_type() == "SET_MODE" or rng.random() < 0.7:     # SET_MODE names no component
        msg.target_system = other_sysid(rng, ctx)
    else:
        msg.target_system, msg.target_component = rng.choice((0, ctx.sysid)), rng.randint(2, 255)
    return [ctx.pack(msg)]


def oversized_payload(rng, ctx: Context) -> list[bytes]:
    msg = refused_setpoint(rng, ctx)
    payload = bytes(msg.pack(M.MAVLink(None, 200, 190))[10:-2])
    payload = payload + bytes(M.mavlink_map[msg.id].unpacker.size - len(payload))
    return [raw_frame(msg.id, payload + rng.randbytes(255 - len(payload)))]


def flood_frames(rng, ctx: Context) -> list[bytes]:
    makers = (bad_setpoint, bad_command, bad_set_mode, bad_param_set, other_target, unknown_msgid)
    return [frame for _ in range(rng.randint(200, 1000)) for frame in rng.choice(makers)(rng, ctx)]


# -- signed links ----------------------------------------------------------------------------------------------------
def unsigned_valid(rng, ctx: Context) -> list[bytes]:
    return [ctx.pack(valid_control(rng, ctx), M.MAVLink(None, 200, 190))]


def mavlink1_valid(rng, ctx: Context) -> list[bytes]:
    codec = M.MAVLink(None, 200, 190)
    return [valid_control(rng, ctx).pack(codec, force_mavlink1=True)]


def wrong_key(rng, ctx: Context) -> list[bytes]:
    codec = M.MAVLink(None, 200, 190)
    codec.signing.secret_key = rng.randbytes(32) if rng.random() < 0.9 else os.urandom(32)
    codec.signing.sign_outgoing = True
    codec.signing.link_id = rng.randint(0, 255)
    codec.signing.timestamp = signing_timestamp() + rng.choice((0, 1, -10**6, 10**12, rng.randint(0, 1 << 47)))
    return [ctx.pack(valid_control(rng, ctx), codec)]


def replay(rng, ctx: Context) -> list[bytes]:
    if not ctx.recorded:
        return unsigned_valid(rng, ctx)
    return [rng.choice(ctx.recorded) for _ in range(rng.randint(1, 3))]


BYTE_KINDS = {f.__name__: f for f in (random_bytes, garbage_frames, truncated, bad_crc, corrupt_byte, length_lie,
                                      bad_incompat, oversized, flood_bytes)}
FRAME_KINDS = {f.__name__: f for f in (unknown_msgid, unhandled_message, bad_setpoint, bad_command, bad_set_mode,
                                       bad_param_set, mission_upload, bad_stream_request, random_reads, other_target,
                                       oversized_payload, flood_frames)}
SIGNED_KINDS = {f.__name__: f for f in (unsigned_valid, mavlink1_valid, wrong_key, replay)}


def kinds(signed: bool) -> dict:
    """Every hostile kind for an unsigned or a signed target, by name."""
    return {**BYTE_KINDS, **FRAME_KINDS, **(SIGNED_KINDS if signed else {})}


def hidden_message(data: bytes) -> bool:
    """Whether a fresh (unsigned) pymavlink parser finds a well-formed, known message in `data` + padding."""
    codec = M.MAVLink(None, 0, 0)
    codec.robust_parsing = True
    for msg in codec.parse_buffer(data + PAD) or ():
        if not isinstance(msg, (M.MAVLink_bad_data, M.MAVLink_unknown)):
            return True
    return False


def draw(kind: str, rng, ctx: Context, table: dict | None = None) -> list[bytes]:
    """Frames of one kind; byte-level kinds are drawn again (up to 20 times) while they hide a real message."""
    make = (table or kinds(ctx.signed))[kind]
    frames = make(rng, ctx)
    if kind in BYTE_KINDS and not ctx.signed:
        for _ in range(20):
            if not hidden_message(b"".join(frames)):
                break
            frames = make(rng, ctx)
        else:
            frames = [b"\x00"]
    return frames


def new_rng(seed: int) -> random.Random:
    return random.Random(seed)


# -- hostile telemetry (what a client such as the bridge must ignore) ---------------------------------------------
TELEMETRY_FLOATS = {"LOCAL_POSITION_NED": ("x", "y", "vx", "vy"), "ATTITUDE": ("yaw", "yawspeed")}


class HostileTelemetry:
    """`inject(index, msg)` for `swarm.faults.proxy.FaultProxy`: after a vehicle's frame, with probability `rate`,
    hostile frames a client must not act on: noise and broken copies of that very frame (bad CRC, a changed byte,
    a changed length, cut short), unknown ids, unknown incompat flags, the frame re-sent from another system or
    component with random contents, and LOCAL_POSITION_NED / ATTITUDE of the vehicle with NaN or infinite fields.
    Each is followed by zero padding, so the next real frame parses; byte-level ones that would hide a real
    message are skipped. `counts` tallies what was sent by kind."""

    KINDS = ("random_bytes", "garbage_frames", "broken_copy", "unknown_msgid", "bad_incompat", "spoofed_source",
             "nan_telemetry")

    def __init__(self, seed: int = 0, rate: float = 0.3, kinds: tuple[str, ...] = KINDS):
        self.rng, self.rate, self.kinds = random.Random(seed), rate, kinds
        self.codec = M.MAVLink(None, 0, 0)
        self.counts: dict[str, int] = {}

    def __call__(self, index: int, msg) -> bytes:
        if isinstance(msg, (M.MAVLink_bad_data, M.MAVLink_unknown)) or self.rng.random() >= self.rate:
            return b""
        kind = self.rng.choice(self.kinds)
        data = getattr(self, "_" + kind)(msg)
        if not data or (kind != "nan_telemetry" and kind != "spoofed_source" and hidden_message(data)):
            return b""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        return data + PAD

    def _random_bytes(self, msg) -> bytes:
        return self.rng.randbytes(self.rng.randint(1, 300))

    def _garbage_frames(self, msg) -> bytes:
        return b"".join(garbage_frames(self.rng, None))

    def _broken_copy(self, msg) -> bytes:
        frame = bytearray(msg.get_msgbuf())
        pick = self.rng.randint(0, 3)
        if pick == 0:
            frame[-2] ^= self.rng.randint(1, 255)                           # CRC
        elif pick == 1:
            frame[self.rng.randint(0, len(frame) - 1)] ^= self.rng.randint(1, 255)
        elif pick == 2:
            frame[1] = (frame[1] + self.rng.randint(1, 255)) & 0xFF         # length
        else:
            cut = self.rng.randint(1, len(frame) - 1)
            while cut > 1 and not any(frame[cut:]):
                cut -= 1
            frame = frame[:cut]
        return bytes(frame)

    def _unknown_msgid(self, msg) -> bytes:
        return unknown_msgid(self.rng, None)[0]

    def _bad_incompat(self, msg) -> bytes:
        payload = bytes(msg.get_payload() or b"\x00")
        return raw_frame(msg.get_msgId(), payload, src=(msg.get_srcSystem(), msg.get_srcComponent()),
                         incompat=self.rng.randint(1, 127) << 1)

    def _spoofed_source(self, msg) -> bytes:
        msg_id = msg.get_msgId()
        if msg_id not in M.mavlink_map or msg.get_type() in ("ADSB_VEHICLE", "OBSTACLE_DISTANCE_3D"):
            return b""                       # the enemy's track may come from any component: not spoofable here
        system, component = msg.get_srcSystem(), msg.get_srcComponent()
        if self.rng.random() < 0.5:
            src = (self.rng.choice([s for s in (1, 2, 3, 7, 200, 255) if s != system]), component)
        else:
            src = (system, self.rng.choice([c for c in (0, 2, 100, 190, 250) if c != component]))
        size = M.mavlink_map[msg_id].unpacker.size
        return raw_frame(msg_id, self.rng.randbytes(size), src=src)

    def _nan_telemetry(self, msg) -> bytes:
        names = TELEMETRY_FLOATS.get(msg.get_type())
        if names is None:
            return b""
        fields = {name: getattr(msg, name) for name in msg.get_fieldnames()}
        fields[self.rng.choice(names)] = self.rng.choice((math.nan, math.inf, -math.inf))
        copy = type(msg)(**fields)
        self.codec.srcSystem, self.codec.srcComponent = msg.get_srcSystem(), msg.get_srcComponent()
        return copy.pack(self.codec)
