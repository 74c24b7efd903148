"""A whole bridge run: open every link, check and set up, take control, fly the control loop, and hold every
vehicle on Ctrl-C or any fatal error before the links close.

    bridge = Bridge(cfg, policy, BridgeOptions(urls=["tcp:127.0.0.1:5760"], arm=True), log=run_log, say=print)
    report = bridge.fly(should_stop=lambda: episode_over)
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

from bridge import setup
from bridge.control import ControlLoop, ControlOptions, ControlReport
from bridge.enemy import EnemyTrack
from bridge.autopilot import identify
from bridge.errors import BridgeError, UnknownAutopilot
from bridge.flight import hold_all, take_control, wait_airborne
from bridge.link import Link
from bridge.placement import Source
from bridge.setpoints import SetpointMode
from bridge.snapshot import Snapshot
from bridge.swarm_link import SwarmLink
from bridge.vehicle import VehicleState
from bridge.wire import DIALECT
from sim.config import ScenarioConfig


@dataclass(frozen=True)
class BridgeOptions:
    urls: list[str]
    mode: SetpointMode = SetpointMode.VELOCITY
    arm: bool = False
    sync: bool = False                 # the vehicles are a lockstep SITL: tick on telemetry
    rate_hz: float | None = None       # control rate; default one tick per world step (1 / dt_s)
    connect_timeout_s: float = 10.0
    airborne_timeout_s: float = 60.0
    alt_m: float = 30.0
    duration_s: float | None = None
    heartbeat_timeout_s: float = 2.0
    enemy_stale_s: float = 2.0
    enemy_icao: int | None = None
    record: bool = False
    signing_key: bytes | None = field(default=None, repr=False)   # MAVLink 2 signing (bridge.signing); never logged
    battlefield_origin_deg: tuple[float, float] | None = None     # the battlefield's south-west corner (lat, lon);
                                                                  # None: the vehicles' shared EKF origin
    sync_wait_s: float = 0.5           # sync: tick anyway when some vehicle's sample is this late (wall s)


BRIDGE_METADATA = "swarm.bridge"     # MCAP metadata record: how the bridge flew (what a replay needs)


def bridge_record(options: BridgeOptions, sysids: list[int | None], period_s: float) -> dict[str, str]:
    """The `swarm.bridge` record: the options, the control period and each slot's system id (slot order is
    link order), so `bridge.replay_check` can fly the same bridge on the recorded frames."""
    opts = {k: (v.value if isinstance(v, SetpointMode) else v) for k, v in asdict(options).items()
            if k != "signing_key"}               # the secret stays out of the log
    return {"options": json.dumps(opts, sort_keys=True), "period_s": repr(float(period_s)),
            "sysids": json.dumps([None if s is None else int(s) for s in sysids]), "dialect": DIALECT}


@dataclass
class FlightReport:
    control: ControlReport
    vehicles: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


class Bridge:
    def __init__(self, cfg: ScenarioConfig, policy: Callable, options: BridgeOptions, log=None,
                 say: Callable[[str], None] = print, clock: Callable[[], float] = time.monotonic):
        if not options.urls:
            raise BridgeError("no vehicle named: give at least one connection string")
        self.cfg, self.policy, self.opt, self.log, self.say = cfg, policy, options, log, say
        self.clock = clock
        self.period_s = 1.0 / options.rate_hz if options.rate_hz else cfg.dt_s
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise BridgeError(f"control rate {options.rate_hz} Hz is not a positive rate")
        self.link: SwarmLink | None = None

    def fly(self, should_stop: Callable[[], bool] | None = None) -> FlightReport:
        links = self._open_links()
        vehicles = [VehicleState(i, url) for i, url in enumerate(self.opt.urls)]
        self.link = link = self._swarm_link(links, vehicles)
        if self.log is not None:
            for lk, v in zip(links, vehicles):
                lk.tap = self._tap(v)
        try:
            return self._fly(link, should_stop)
        except KeyboardInterrupt:
            self._hold_everyone("interrupted")
            raise
        except BaseException as err:
            self._hold_everyone(f"{type(err).__name__}: {err}")
            raise
        finally:
            link.close()

    def _open_links(self) -> list[Link]:
        """One Link per connection string, in slot order (a replay overrides this)."""
        links: list[Link] = []
        try:
            for url in self.opt.urls:
                links.append(Link.open(url, self.opt.connect_timeout_s))
                if self.opt.signing_key is not None:
                    links[-1].enable_signing(self.opt.signing_key, link_id=len(links) - 1)
        except BridgeError:
            for link in links:
                link.close()
            raise
        return links

    def _swarm_link(self, links: list[Link], vehicles: list[VehicleState]) -> SwarmLink:
        return SwarmLink(links, vehicles, EnemyTrack(self.opt.enemy_icao), on_event=self._event, clock=self.clock)

    def _fly(self, link: SwarmLink, should_stop) -> FlightReport:
        opt, cfg, say = self.opt, self.cfg, self.say
        setup.await_heartbeats(link, opt.connect_timeout_s)
        if self.log is not None:
            self.log.log_metadata(BRIDGE_METADATA, bridge_record(opt, [v.sysid for v in link.vehicles],
                                                                 self.period_s))
        if opt.signing_key is not None:
            unsigned = [v.name for v, lk in zip(link.vehicles, link.links) if lk.counters["unsigned_rx"]]
            if unsigned:
                say(f"warning: MAVLink 2 signing is on but {', '.join(unsigned)} send(s) unsigned telemetry: the "
                    f"vehicle does not hold the key (it will refuse our signed commands) or someone else is talking")
        try:
            setup.identify_all(link)
        finally:
            for v in link.vehicles:
                say(f"{v.name}: {v.url}, {v.autopilot.value if v.autopilot else 'unknown autopilot'}, "
                    f"mode {v.mode_name()}, {'armed' if v.armed else 'disarmed'}")
        snapshot = Snapshot(cfg, len(link.vehicles))
        if len(snapshot.teams) > 1:
            say(f"{len(link.vehicles)} vehicles > {cfg.n_pursuer_slots} pursuer slots: flying "
                f"{len(snapshot.teams)} independent teams (they do not see each other)")
        battlefield = opt.battlefield_origin_deg
        origin = setup.place(link, cfg, None if battlefield is None else (battlefield[0], battlefield[1]))
        sources = {v.placement.source for v in link.vehicles}
        if sources != {Source.SHARED_ORIGIN}:
            say(f"battlefield frame: south-west corner ({origin[0]:.7f}, {origin[1]:.7f})")
            for v in link.vehicles:
                say(f"{v.name}: {v.placement.describe()}")
        streams = setup.request_streams(link, self.period_s)
        params = setup.read_params(link, list(setup.LIMIT_PARAMS) + ["SIM_PA_RADIUS"])
        notes = setup.check_limits(params, cfg)
        for note in notes:
            say(note)
        pa_radius = params[link.vehicles[0].sysid].get("SIM_PA_RADIUS", cfg.pa_radius_m)
        fld = setup.download_field(link, origin, pa_radius)
        say(f"fence: {len(fld.nfz_radius_m)} NFZ(s); PA at ({fld.pa_center_enu_m[0]:.1f}, "
            f"{fld.pa_center_enu_m[1]:.1f}) m ENU, radius {fld.pa_radius_m:g} m"
            + (f"; {fld.skipped_items} other fence item(s) ignored" if fld.skipped_items else ""))
        if not streams["enemy_local"]:
            say("enemy from ADSB_VEHICLE only (1e-7 deg, about 1 cm): no float track offered")
        if not streams["wind"]:
            say("no wind estimate offered (WIND / WIND_COV): flying over the ground, a wind will cost speed")
        take_control(link, opt.arm, opt.alt_m, say)
        wait_airborne(link, streams["landed_state"], opt.airborne_timeout_s)
        say(f"flying {len(link.vehicles)} vehicle(s): {opt.mode.value} setpoints at {1 / self.period_s:g} Hz"
            + (" (lockstep: one tick per telemetry instant)" if opt.sync else ""))
        control = ControlLoop(link, snapshot, fld, origin, self.policy, cfg, ControlOptions(
            mode=opt.mode, period_s=self.period_s, sync=opt.sync, heartbeat_timeout_s=opt.heartbeat_timeout_s,
            sync_wait_s=opt.sync_wait_s,
            enemy_stale_s=opt.enemy_stale_s, landed_state=streams["landed_state"],
            enemy_local=streams["enemy_local"], duration_s=opt.duration_s, record=opt.record),
            say, log=self.log, should_stop=should_stop, clock=self.clock)
        report = control.run()
        if report.ended != "stopped":
            self._hold_everyone(report.ended)
        return FlightReport(report, [v.name for v in link.vehicles], notes)

    def _hold_everyone(self, why: str) -> None:
        link = self.link
        if link is None:
            return
        for v in link.vehicles:           # a setup error may come before every autopilot was identified
            if v.autopilot is None and v.heartbeat is not None:
                try:
                    v.autopilot = identify(v.heartbeat, v.name)
                except UnknownAutopilot:
                    pass
        reachable = [v for v in link.vehicles if v.autopilot is not None and not link.links[v.slot].closed]
        if not reachable:
            return
        failed = hold_all(link, reachable)
        names = ", ".join(v.name for v in reachable)
        self.say(f"hold sent to {names} ({why})" + (f"; not confirmed by {', '.join(failed)}" if failed else ""))

    def _event(self, vehicle: VehicleState, kind: str, detail: str) -> None:
        if kind in ("failsafe", "mode_change", "armed", "disarmed"):
            self.say(f"{vehicle.name}: {kind} {detail}".rstrip())
        elif kind == "other" and ("lost" in detail or "ended" in detail):
            self.say(f"{vehicle.name} says: {detail}")
        if self.log is not None and vehicle.sysid is not None:
            self.log.log_link_event(vehicle.sysid, kind, detail, time_s=max(vehicle.link_time_ms, 0) / 1000)

    def _tap(self, vehicle: VehicleState):
        log = self.log

        def tap(frames: list, direction: str, t_ns: int) -> None:
            # from the vehicle: each frame on its sender's channel (its header's system id); to it: the vehicle's
            log.log_mavlink_frames(frames, direction, t_ns, None if direction == "from_vehicle" else vehicle.sysid or 0,
                                   DIALECT)
        return tap
