"""The SITL server: one world, its pursuers served as MAVLink vehicles over TCP (and optionally UDP).

Vehicle i (pursuer slot i) has system id i+1, component 1, and listens on TCP host:base+10*i (ArduPilot's
multi-instance convention; base 0 picks free ports, see `endpoints`). With `udp`, it also streams to UDP
host:udp_base+i from local port udp_local_base+i (PX4 SITL's offboard convention). One thread runs a selector
loop: accept, read and handle messages, step the world when the clock says so, send due telemetry, flush.
`serve()` runs until `stop()` (thread-safe) or until `episodes` episodes have ended. With `signing_key`, every
link signs its output and accepts only correctly signed, fresh input (`sim.sitl.signing`). A host other than
loopback needs a signing key or `insecure_bind`.
"""

from __future__ import annotations

import collections
import ipaddress
import selectors
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from sim.config import ScenarioConfig
from sim.mavlink.signing import check_key
from sim.scenario import sample_worlds
from sim.sitl.air import Air, AirOptions
from sim.sitl.clock import LockstepClock, RealTimeClock
from sim.sitl.episode import Episode, Policy
from sim.sitl.fence import fence_items, rally_items
from sim.sitl.geo import Origin
from sim.sitl.link import TcpLink, UdpLink
from sim.sitl.modes import Flavor
from sim.sitl.params import episode_values
from sim.sitl.signing import VehicleSigning
from sim.sitl.vehicle import Kinematics, Vehicle, VehicleSetup
from sim.sitl.wire import mavlink
from sim.world import Outcome, World

M = mavlink
HEARTBEAT_PERIOD_S = 1.0
OUTCOME_TEXT = {
    Outcome.CAPTURED: "enemy captured",
    Outcome.BREACHED: "PA breached by the enemy",
    Outcome.TIMEOUT: "time limit: not captured",
    Outcome.EVADER_LOST: "enemy lost (NFZ or boundary)",
}


class SitlError(RuntimeError):
    """The SITL cannot start (port in use, bad option)."""


@dataclass(frozen=True)
class SitlOptions:
    n_pursuers: int = 3
    seed: int = 0
    host: str = "127.0.0.1"
    tcp_base_port: int = 5760          # 0: a free port per vehicle
    udp: bool = False
    udp_base_port: int = 14540         # remote (client) port of vehicle i: base + i
    udp_local_base_port: int = 14580   # local port of vehicle i: base + i (0: free ports)
    lockstep: bool = False
    speedup: float = 1.0
    lockstep_timeout_s: float = 1.0    # wall seconds a silent client can hold a lockstep step
    enemy_delay_s: float | None = None  # simulated s after an episode's reset until the enemy starts anyway
    episodes: int = 0                  # 0: serve until stopped
    stream_all_hz: float = 0.0         # > 0: every link streams all telemetry at this rate from the start
    flavor: Flavor = Flavor.ARDUPILOT
    origin: Origin = field(default_factory=Origin)
    alt_m: float = 30.0                # project choice: flight altitude above the origin (the world is 2D)
    enemy_icao: int = 0xC0FFEE
    signing_key: bytes | None = None   # 32-byte MAVLink 2 signing secret: sign all output, accept only signed input
    insecure_bind: bool = False        # allow a non-loopback host without a signing key
    per_vehicle_origin: bool = False   # each vehicle's EKF origin is its own first start point, as on a real
                                       # autopilot (False: all share the battlefield's south-west corner)
    air: AirOptions = field(default_factory=AirOptions)   # latency, noise, wind, loss (sim.sitl.air; off)


def is_loopback(host: str) -> bool:
    """Whether `host` (an IP address or a name) is a loopback address."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Sitl:
    """Serve one world. `evader` flies the enemy; `world_factory(k)` gives episode k's world (B = 1); the
    default samples it from `np.random.default_rng(seed + k)` for a fixed team of `options.n_pursuers`
    (`cfg.with_team_size`), as the env does.
    Hooks (called in the serving thread): `on_step(episode, step_result, sim_time_s)` after every world step,
    `on_episode_end(episode)` when an episode ends."""

    def __init__(self, cfg: ScenarioConfig, options: SitlOptions, evader: Policy,
                 world_factory: Callable[[int], World] | None = None,
                 on_episode_end: Callable[[Episode], None] | None = None,
                 on_step: Callable[[Episode, object, float], None] | None = None):
        if world_factory is None and not 1 <= options.n_pursuers <= cfg.n_pursuer_slots:
            raise SitlError(f"n_pursuers = {options.n_pursuers} must be in [1, {cfg.n_pursuer_slots}] "
                            f"(the scenario's pursuer slots, n_pursuers_max)")
        if options.signing_key is not None:
            try:
                check_key(options.signing_key)
            except ValueError as err:
                raise SitlError(str(err)) from None
        if not is_loopback(options.host) and options.signing_key is None and not options.insecure_bind:
            raise SitlError(f"listening on {options.host} without a signing key lets anyone who can reach that "
                            f"address command the vehicles: give a signing key, or allow it explicitly "
                            f"(insecure_bind, swarm sitl --insecure-bind)")
        self.cfg, self.options, self.evader = cfg, options, evader
        self._team_cfg = cfg.with_team_size(options.n_pursuers) if world_factory is None else None
        self._signing: dict[int, VehicleSigning] = {}   # by system id, when signing
        self.world_factory = world_factory or self._sample_world
        self.on_episode_end = on_episode_end
        self.on_step = on_step
        self.clock = (LockstepClock(cfg.dt_s, options.lockstep_timeout_s, options.speedup) if options.lockstep
                      else RealTimeClock(cfg.dt_s, options.speedup))
        self.selector = selectors.DefaultSelector()
        self.vehicles: list[Vehicle] = []
        self.endpoints: list[dict] = []
        self.episode: Episode | None = None
        self.episodes_done: list[tuple[int, Outcome, int]] = []   # (index, outcome, steps)
        self.counters: collections.Counter[str] = collections.Counter()
        self._listeners: list[socket.socket] = []
        self._wake_r, self._wake_w = socket.socketpair()
        self._stop = threading.Event()
        self._lock = threading.Lock()      # guards the world/episode references read by other threads
        self._last_hb_wall = 0.0
        self._last_hb_us = 0
        self._episode_reset_us = 0
        self._opened = False
        self.air: Air | None = None

    def _sample_world(self, k: int) -> World:
        rng = np.random.default_rng(self.options.seed + k)
        return sample_worlds(self._team_cfg, rng, 1)

    # -- life ---------------------------------------------------------------------------------------
    def open(self) -> list[dict]:
        """Bind every endpoint and load the first episode; returns the endpoints."""
        opt = self.options
        setup = VehicleSetup(self.cfg, opt.flavor, opt.origin, opt.alt_m, int(time.time() * 1e6), opt.enemy_icao,
                             opt.per_vehicle_origin)
        self._wake_r.setblocking(False)
        self.selector.register(self._wake_r, selectors.EVENT_READ, ("wake", None, None))
        first = self.world_factory(0)
        slots = [int(i) for i in np.flatnonzero(first.present[0, :-1])]
        self.air = Air(opt.air, slots) if opt.air.active else None
        try:
            for i in slots:
                vehicle = Vehicle(i, i + 1, setup)
                vehicle.air = self.air
                self.vehicles.append(vehicle)
                if opt.signing_key is not None:
                    self._signing[vehicle.sysid] = VehicleSigning(opt.signing_key)
                endpoint = {"sysid": i + 1, "slot": i, "tcp": self._listen_tcp(vehicle, i)}
                if opt.udp:
                    endpoint["udp"] = self._open_udp(vehicle, i)
                self.endpoints.append(endpoint)
        except OSError as err:
            self.close()
            raise SitlError(f"cannot bind {opt.host}: {err.strerror or err} (another SITL running? "
                            f"choose another base port)") from None
        self._load_episode(0, first)
        self._opened = True
        return self.endpoints

    def _listen_tcp(self, vehicle: Vehicle, i: int) -> str:
        port = self.options.tcp_base_port + 10 * i if self.options.tcp_base_port else 0
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((self.options.host, port))
        sock.listen(8)
        sock.setblocking(False)
        self._listeners.append(sock)
        self.selector.register(sock, selectors.EVENT_READ, ("listen", vehicle, None))
        return f"tcp:{self.options.host}:{sock.getsockname()[1]}"

    def _open_udp(self, vehicle: Vehicle, i: int) -> str:
        opt = self.options
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        local = opt.udp_local_base_port + i if opt.udp_local_base_port else 0
        sock.bind((opt.host, local))
        sock.setblocking(False)
        link = UdpLink(vehicle.sysid, sock, (opt.host, opt.udp_base_port + i), self._signing.get(vehicle.sysid))
        vehicle.add_link(link, stream_all_hz=opt.stream_all_hz or 4.0)   # PX4 streams on its offboard link
        self.selector.register(sock, selectors.EVENT_READ, ("link", vehicle, link))
        return f"udpin:{opt.host}:{opt.udp_base_port + i}"

    def stop(self) -> None:
        """Ask `serve` to return (from any thread)."""
        self._stop.set()
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass

    def close(self) -> None:
        for vehicle in self.vehicles:
            for link in vehicle.links:
                link.close()
        for sock in self._listeners:
            sock.close()
        self.selector.close()
        self._wake_r.close()
        self._wake_w.close()

    # -- episodes -------------------------------------------------------------------------------------
    def _load_episode(self, k: int, world: World) -> None:
        episode = Episode(world, self.cfg, self.evader, k)
        if episode.pursuer_slots != [v.index for v in self.vehicles]:
            raise SitlError(f"episode {k} has pursuer slots {episode.pursuer_slots}, the SITL serves "
                            f"{[v.index for v in self.vehicles]}: the pursuer count must not change")
        fence, rally = fence_items(world, self.options.origin), rally_items(world, self.options.origin,
                                                                            self.options.alt_m)
        enemy = self._kin(world, -1)
        for v in self.vehicles:
            v.reset(self._kin(world, v.index))
            v.fix_ekf_origin()
            v.enemy = enemy
            v.missions.load(fence, rally)
            for name, value in episode_values(self.options.flavor, self.cfg, v.home_enu_m, len(fence), len(rally),
                                              float(world.pa_radius_m[0])).items():
                v.params.update(name, value)
        with self._lock:
            self.episode = episode
        self._episode_reset_us = self.clock.tick_us
        if self.air is not None:
            self.air.reset()
            self._record_air(self.clock.tick_us)

    def _record_air(self, t_us: int) -> None:
        """The air model's view of every UAV at t_us (after a tick): what telemetry will show, latency_s later."""
        ep = self.episode
        for v in self.vehicles:
            k = v.kin
            self.air.record(v.index, t_us, k.pos_enu_m, k.speed_m_s, k.heading_enu_rad, k.heading_rate_enu_rad_s,
                            v.in_air)
        e = self._kin(ep.world, -1, ep.heading_rate(ep.world.evader) if ep.started else 0.0)
        self.air.record(-1, t_us, e.pos_enu_m, e.speed_m_s, e.heading_enu_rad, e.heading_rate_enu_rad_s, True)

    def _blow(self, slots: list[int]) -> None:
        """The wind pushes UAVs `slots` over one step."""
        if self.air is not None and self.air.options.windy:
            self.episode.drift(slots, self.air.wind_m_s() * self.cfg.dt_s)

    @staticmethod
    def _kin(world: World, slot: int, rate: float = 0.0) -> Kinematics:
        x, y = world.pos_m[0, slot]
        return Kinematics((float(x), float(y)), float(world.speed_m_s[0, slot]), float(world.heading_rad[0, slot]),
                          rate)

    def _all_ready(self) -> bool:
        return all(v.ready_for_start for v in self.vehicles)

    def _maybe_start(self, now_us: int) -> None:
        ep = self.episode
        delay = self.options.enemy_delay_s
        waited = delay is not None and now_us - self._episode_reset_us >= delay * 1e6
        if self._all_ready() or waited:
            ep.start(now_us)
            for v in self.vehicles:
                v.setpoint_fresh = False
                if v.armed and not v.lost:
                    v.in_air = True
                v.statustext(M.MAV_SEVERITY_NOTICE, f"episode {ep.index} started: enemy inbound")

    def _remove_crashed(self, ep: Episode) -> None:
        for v in self.vehicles:
            if v.crash_requested:
                v.crash_requested = False
                ep.remove(v.index)
                v.mark_lost("disarmed in flight")

    def _fly_before_start(self, now_us: int) -> None:
        """Before the episode starts, each vehicle that took off flies on its own; the rest sit on the ground."""
        ep = self.episode
        self._remove_crashed(ep)
        flying = [v for v in self.vehicles if v.in_air]
        if not flying:
            return
        ep.fly_before_start({v.index: v.action(now_us) for v in flying})
        self._blow([v.index for v in flying])
        for v in flying:
            v.kin = self._kin(ep.world, v.index, ep.heading_rate(v.index))

    def _step_world(self, now_us: int) -> None:
        ep = self.episode
        self._remove_crashed(ep)
        for v in self.vehicles:
            if v.armed and not v.in_air and not v.lost:
                v.in_air = True
        flying = {v.index for v in self.vehicles if v.in_air}
        actions = {v.index: v.action(now_us) for v in self.vehicles if v.in_air}
        result = ep.step(actions, flying)
        if ep.outcome is Outcome.RUNNING:
            self._blow(sorted(flying) + ([ep.world.evader] if ep.world.alive[0, -1] else []))
        world = ep.world
        enemy = self._kin(world, -1, ep.heading_rate(world.evader))
        for v in self.vehicles:
            v.kin = self._kin(world, v.index, ep.heading_rate(v.index) if v.in_air else 0.0)
            v.enemy = enemy
            if result.lost[0, v.index]:
                v.mark_lost(_loss_reason(result, v.index))
        self.counters["steps"] += 1
        if self.on_step is not None:
            self.on_step(ep, result, (now_us + self.clock.dt_us) / 1e6)
        if ep.outcome is not Outcome.RUNNING:
            self._end_episode(ep)

    def _end_episode(self, ep: Episode) -> None:
        text = f"episode {ep.index} ended: {OUTCOME_TEXT[ep.outcome]} at step {int(ep.world.step[0])}"
        for v in self.vehicles:
            v.statustext(M.MAV_SEVERITY_NOTICE, text)
        self.episodes_done.append((ep.index, ep.outcome, int(ep.world.step[0])))
        if self.on_episode_end is not None:
            self.on_episode_end(ep)
        if self.options.episodes and len(self.episodes_done) >= self.options.episodes:
            self._stop.set()
            return
        self._load_episode(ep.index + 1, self.world_factory(ep.index + 1))

    # -- the loop ---------------------------------------------------------------------------------------
    def _lockstep_ready(self) -> bool | None:
        """None when no vehicle is awaited, else whether every awaited vehicle has a fresh setpoint."""
        ep = self.episode
        if not ep.started and self._all_ready():
            return None        # the episode starts at this tick: it paces itself, as it always has
        # with an air model, a vehicle whose position telemetry was lost or not due since the last step cannot
        # answer this instant: it flies on with its last setpoint, as a vehicle on a slow or lossy link does
        awaited = [v for v in self.vehicles if v.awaited and (self.air is None or v.position_sent)]
        if not awaited:
            return None
        return all(v.setpoint_fresh for v in awaited)

    def _tick(self, wall: float, ready: bool | None) -> None:
        ep = self.episode
        now_us = self.clock.tick_us
        if ep.started:
            self._step_world(now_us)
        elif not self._all_ready():
            # Vehicles already flying move on their own; when every pursuer is ready the episode starts at this
            # tick instead, and its first step is the game's (as before a vehicle could fly alone).
            self._fly_before_start(now_us)
        self.clock.advance(wall, ready is not False)
        if self.air is not None and self.episode is ep:
            self.air.advance(self.cfg.dt_s)
            self._record_air(self.clock.tick_us)
        if not self._stop.is_set():
            ep = self.episode
            if not ep.started:
                self._maybe_start(self.clock.tick_us)
            for v in self.vehicles:
                v.setpoint_fresh = False
                v.position_sent = False

    def _heartbeats(self, wall: float, now_us: int) -> None:
        if wall - self._last_hb_wall >= HEARTBEAT_PERIOD_S or now_us - self._last_hb_us >= HEARTBEAT_PERIOD_S * 1e6:
            self._last_hb_wall, self._last_hb_us = wall, now_us
            for v in self.vehicles:
                v.send_heartbeat()

    def _wait_s(self, wall: float, ready: bool | None) -> float:
        deadline = min(self.clock.next_tick_wall(ready), self._last_hb_wall + HEARTBEAT_PERIOD_S)
        if not self.options.lockstep:
            for v in self.vehicles:
                for link in v.links:
                    due = link.streams.next_due_us()
                    if due is not None:
                        deadline = min(deadline, self.clock.wall_of(due))
        return min(max(0.0, deadline - wall), 0.25)

    def serve(self) -> None:
        """Run until `stop()` or the last episode; then close everything."""
        if not self._opened:
            self.open()
        self.clock.start(time.monotonic())
        try:
            while not self._stop.is_set():
                ready = self._lockstep_ready()
                wall = time.monotonic()
                for key, _mask in self.selector.select(self._wait_s(wall, ready)):
                    self._on_event(key)
                wall = time.monotonic()
                ready = self._lockstep_ready()
                if self.clock.tick_due(wall, ready):
                    self._tick(wall, ready)
                now_us = self.clock.now_us(wall)
                self._heartbeats(wall, now_us)
                if self.air is not None:
                    enemy = self.air.report(-1, now_us)
                    for v in self.vehicles:
                        v.reported, v.reported_enemy = self.air.report(v.index, now_us), enemy
                for v in self.vehicles:
                    v.emit_due(now_us)
                self._flush()
        finally:
            self._flush()
            self.close()

    def _on_event(self, key) -> None:
        kind, vehicle, link = key.data
        if kind == "wake":
            try:
                self._wake_r.recv(4096)
            except OSError:
                pass
        elif kind == "listen":
            self._accept(key.fileobj, vehicle)
        else:
            if key.events & selectors.EVENT_WRITE:
                link.flush()
            if key.events & selectors.EVENT_READ:
                now_us = self.clock.now_us(time.monotonic())
                for msg in link.read_ready():
                    vehicle.handle(msg, link, now_us)
            if link.closed:
                self._drop(vehicle, link)

    def _accept(self, listener: socket.socket, vehicle: Vehicle) -> None:
        try:
            sock, addr = listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        link = TcpLink(vehicle.sysid, sock, f"tcp:{addr[0]}:{addr[1]}", self._signing.get(vehicle.sysid))
        vehicle.add_link(link, self.options.stream_all_hz)
        self.selector.register(sock, selectors.EVENT_READ, ("link", vehicle, link))
        self.counters["connections"] += 1

    def _drop(self, vehicle: Vehicle, link) -> None:
        try:
            self.selector.unregister(link.sock)
        except (KeyError, ValueError):
            pass
        for name, count in link.counters.items():
            self.counters[f"closed_links_{name}"] += count
        vehicle.drop_closed_links()

    def _flush(self) -> None:
        for v in self.vehicles:
            for link in v.links:
                if not link.wants_write and not link.write_registered:
                    continue
                link.flush()
                if link.closed:
                    self._drop(v, link)
                    continue
                want = link.wants_write
                if want != link.write_registered:
                    link.write_registered = want
                    events = selectors.EVENT_READ | (selectors.EVENT_WRITE if want else 0)
                    try:
                        self.selector.modify(link.sock, events, self.selector.get_key(link.sock).data)
                    except (KeyError, ValueError):
                        pass

    # -- views for other threads ---------------------------------------------------------------------
    def world(self) -> World:
        with self._lock:
            return self.episode.world

    def stats(self) -> dict[str, int]:
        """Counters of the server, every vehicle and every open link (bad input included)."""
        out = collections.Counter(self.counters)
        for v in self.vehicles:
            out.update(v.counters)
            for link in v.links:
                out.update(link.counters)
                out["stream_missed"] += link.streams.missed
        out["lockstep_timeouts"] = getattr(self.clock, "timeouts", 0)
        out["late_ticks"] = self.clock.late_ticks
        return dict(out)

    def silence(self, sysid: int, silent: bool = True) -> None:
        """Fault injection (any thread): vehicle `sysid` stops sending and drops what it receives, as with a dead
        radio; its UAV keeps flying its last mode in the world."""
        for v in self.vehicles:
            if v.sysid == sysid:
                v.silenced = silent
                return
        raise SitlError(f"no vehicle with system id {sysid}")

    def start_thread(self) -> threading.Thread:
        """Open (if needed) and serve in a daemon thread; `stop()` then `join()` it."""
        if not self._opened:
            self.open()
        thread = threading.Thread(target=self.serve, name="sitl", daemon=True)
        thread.start()
        return thread


def _loss_reason(result, slot: int) -> str:
    ev = result.events
    if ev.uav_collision[0, slot]:
        return "collision with a UAV"
    if ev.nfz_collision[0, slot]:
        return "NFZ collision"
    return "left the battlefield"
