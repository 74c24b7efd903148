"""Fuzz the bridge's telemetry input: the same lockstep episode flown twice, once clean and once with hostile frames
injected after real telemetry (`swarm.fuzz.frames.HostileTelemetry` through a `swarm.faults.proxy.FaultProxy`).

In lockstep the bridge is deterministic in what it reads, so if it ignores every hostile frame the two runs give
the same trajectory bit for bit. Figures: frames injected (by kind), crashes (the bridge raised, ended otherwise
than stopped, or lost a vehicle), state changes (steps at which any UAV's position differs between the runs), and
what the bridge counted (bad frames, messages of other systems or components it ignored).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.config import ScenarioConfig


@dataclass
class Flight:
    trajectory: np.ndarray          # [steps + 1, A, 2] ENU positions from the SITL
    ended: str = ""
    lost: dict = field(default_factory=dict)
    error: str = ""
    bad_frames: int = 0
    ignored: int = 0
    lockstep_timeouts: int = 0
    injected: int = 0


@dataclass
class BridgeFuzzReport:
    steps: int
    injected: int
    by_kind: dict
    crashes: int
    state_changes: int
    first_difference_step: int | None
    bad_frames_counted: int
    ignored_counted: int
    findings: list[str]

    @property
    def ok(self) -> bool:
        return self.crashes == 0 and self.state_changes == 0


def fly_once(cfg: ScenarioConfig, pursuers, evader, seed: int, n_pursuers: int, steps: int, inject=None) -> Flight:
    from bridge.errors import BridgeError
    from bridge.session import Bridge, BridgeOptions
    from swarm.faults.proxy import FaultProxy
    from sim.sitl.server import Sitl, SitlOptions

    sitl = Sitl(cfg, SitlOptions(n_pursuers=n_pursuers, seed=seed, tcp_base_port=0, lockstep=True, speedup=50.0,
                                 episodes=1), evader)
    sitl.open()
    thread = sitl.start_thread()
    flight = Flight(np.zeros((0, 0, 2)))
    try:
        with FaultProxy([e["tcp"] for e in sitl.endpoints], inject=inject) as proxy:
            bridge = Bridge(cfg, pursuers, BridgeOptions(proxy.urls, arm=True, sync=True, connect_timeout_s=10.0),
                            say=lambda s: None)
            try:
                report = bridge.fly(should_stop=lambda: sitl.counters["steps"] >= steps or bool(sitl.episodes_done))
                flight.ended, flight.lost = report.control.ended, dict(report.control.lost)
            except (BridgeError, ValueError, RuntimeError, ArithmeticError) as err:
                flight.error = f"{type(err).__name__}: {err}"
            if bridge.link is not None:
                flight.bad_frames = sum(link.counters["bad_frame"] for link in bridge.link.links)
                flight.ignored = sum(v.ignored for v in bridge.link.vehicles)
        flight.injected = proxy.counters["from_vehicle_injected"]
    finally:
        sitl.stop()
        thread.join(5)
    flight.trajectory = np.array(sitl.episode.trajectory)
    flight.lockstep_timeouts = sitl.stats().get("lockstep_timeouts", 0)
    return flight


def fuzz_bridge(cfg: ScenarioConfig, pursuers, evader, steps: int = 100, seed: int = 0, n_pursuers: int = 3,
                rate: float = 0.3, kinds: tuple[str, ...] | None = None) -> BridgeFuzzReport:
    from swarm.fuzz.frames import HostileTelemetry

    clean = fly_once(cfg, pursuers, evader, seed, n_pursuers, steps)
    hostile = HostileTelemetry(seed, rate, kinds or HostileTelemetry.KINDS)
    fuzzed = fly_once(cfg, pursuers, evader, seed, n_pursuers, steps, inject=hostile)
    findings = []
    crashes = 0
    for name, f in (("clean", clean), ("fuzzed", fuzzed)):
        if f.error or f.lost or f.ended not in ("stopped", ""):
            crashes += name == "fuzzed"
            findings.append(f"{name} run: {f.error or f.ended}; lost {f.lost or 'none'}")
    n = min(len(clean.trajectory), len(fuzzed.trajectory), steps + 1)
    differ = [k for k in range(n) if not np.array_equal(clean.trajectory[k], fuzzed.trajectory[k])]
    if n < min(steps + 1, len(clean.trajectory)):
        findings.append(f"the fuzzed run flew {len(fuzzed.trajectory) - 1} steps, the clean one {len(clean.trajectory) - 1}")
    if differ:
        k = differ[0]
        gap = float(np.abs(clean.trajectory[k] - fuzzed.trajectory[k]).max())
        findings.append(f"positions differ from step {k} on ({len(differ)} steps; {gap:.3g} m at step {k})")
    if fuzzed.lockstep_timeouts != clean.lockstep_timeouts:
        findings.append(f"lockstep timeouts: clean {clean.lockstep_timeouts}, fuzzed {fuzzed.lockstep_timeouts}")
    return BridgeFuzzReport(n - 1, fuzzed.injected, dict(hostile.counts), crashes, 1 if differ else 0,
                            differ[0] if differ else None, fuzzed.bad_frames, fuzzed.ignored, findings)
