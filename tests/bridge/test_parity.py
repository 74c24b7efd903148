"""Parity: a policy flown through MAVLink (lockstep SITL, real sockets, pymavlink framing) follows the in-process
env's trajectory within 1e-3 m at every step of a whole episode, with the same outcome; as ArduPilot copters and
as PX4 vehicles (setpoints streamed first, then OFFBOARD); with the battlefield's corner as every vehicle's EKF
origin and with each vehicle's own (`--per-vehicle-origin`), where the flight is bit for bit the same."""

from __future__ import annotations

import numpy as np
import pytest

from bridge.session import Bridge, BridgeOptions
from bridge.setpoints import SetpointMode
from sim.policy import combine
from sim.sitl.modes import Flavor
from sim.step import step
from sim.world import Outcome
from tests.bridge.policies import to_slots, weaving_enemy


def reference(world, cfg, policy):
    """In-process env: [steps+1, A, 2] positions, alive per step, and the outcome."""
    pos, alive = [world.pos_m[0].copy()], [world.alive[0].copy()]
    while not world.done[0]:
        world, _ = step(world, combine(world.read_only(), cfg, policy, weaving_enemy), cfg)
        pos.append(world.pos_m[0].copy())
        alive.append(world.alive[0].copy())
    return np.array(pos), np.array(alive), Outcome(int(world.outcome[0]))


@pytest.mark.parametrize("n, mode", [(3, "velocity"), (6, "acceleration"), (3, "acceleration"), (6, "velocity")])
def test_mavlink_flight_equals_the_env(serve, cfg, n, mode):
    fly_and_compare(serve, cfg, n, mode, Flavor.ARDUPILOT)


@pytest.mark.parametrize("n, mode", [(3, "velocity"), (4, "acceleration")])
def test_px4_flight_equals_the_env(serve, cfg, n, mode):
    fly_and_compare(serve, cfg, n, mode, Flavor.PX4)


@pytest.mark.parametrize("flavor", [Flavor.ARDUPILOT, Flavor.PX4])
def test_per_vehicle_origins_fly_the_same_flight_bit_for_bit(serve, cfg, flavor):
    """Each vehicle reports its own EKF origin (its start point) and local positions around it; the bridge places
    each from its own origin and flies exactly the flight it flies when all share the battlefield's corner."""
    shared = fly_and_compare(serve, cfg, 4, "velocity", flavor)
    own = fly_and_compare(serve, cfg, 4, "velocity", flavor, per_vehicle_origin=True)
    assert len(own.records) == len(shared.records)
    for a, b in zip(shared.records, own.records):
        assert a.step == b.step and (a.alive == b.alive).all()
        np.testing.assert_array_equal(a.pos_enu_m, b.pos_enu_m)
        np.testing.assert_array_equal(a.enemy_enu_m, b.enemy_enu_m)


def fly_and_compare(serve, cfg, n: int, mode: str, flavor: Flavor, per_vehicle_origin: bool = False):
    seed = 11 + n
    sitl = serve(weaving_enemy, n_pursuers=n, seed=seed, lockstep=True, speedup=50, episodes=1, flavor=flavor,
                 per_vehicle_origin=per_vehicle_origin)
    ref_pos, ref_alive, ref_outcome = reference(sitl.world_factory(0), cfg, to_slots)
    corner = sitl.options.origin
    said: list[str] = []
    bridge = Bridge(cfg, to_slots, BridgeOptions([e["tcp"] for e in sitl.endpoints], mode=SetpointMode(mode),
                                                 arm=True, sync=True, record=True,
                                                 battlefield_origin_deg=(corner.lat_deg, corner.lon_deg)
                                                 if per_vehicle_origin else None), say=said.append)
    report = bridge.fly(should_stop=lambda: bool(sitl.episodes_done)).control
    placed = [line for line in said if "own EKF origin" in line]
    assert len(placed) == (n if per_vehicle_origin else 0), said
    (_, outcome, steps), = sitl.episodes_done
    assert outcome == ref_outcome and steps == len(ref_pos) - 1
    assert sitl.stats()["lockstep_timeouts"] == 0
    records = report.records
    assert [r.step for r in records] == list(range(steps))          # one tick per step, none missed
    worst = 0.0
    for r in records:
        live = r.alive
        assert (live == ref_alive[r.step, :n]).all()
        err = np.abs(r.pos_enu_m[live] - ref_pos[r.step, :n][live]).max(initial=0.0)
        enemy_err = np.abs(r.enemy_enu_m - ref_pos[r.step, -1]).max()
        worst = max(worst, err, enemy_err)
    assert worst < 1e-3, f"largest position difference {worst:.2e} m"
    return report
