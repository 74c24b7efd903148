"""`swarm faults parity` (swarm/faults/parity.py): the same episode in-process and through MAVLink; the first tick
differs by the wire's precision only, and the table says when the flights part."""

from __future__ import annotations

from policies.scripted import evader, pursuers
from sim.config import ScenarioConfig
from swarm.faults.parity import THRESHOLDS_M, compare, table


def test_the_first_tick_differs_by_the_wire_only_and_the_table_reports_the_parting():
    cfg = ScenarioConfig()
    row = compare(cfg.with_team_size(3), pursuers, evader, seed=2000, k=0)
    assert row.pursuers == 3 and row.steps_in_process > 0 and row.steps_mavlink > 0
    assert 0 < row.first_tick_error_m < 1e-4          # float32 and the 0.06 mm wire grid, nothing more
    assert row.max_error_m >= row.first_tick_error_m
    over = row.first_step_over_m
    assert set(over) == set(THRESHOLDS_M)
    if over[1.0] is not None:
        assert over[1e-3] is not None and over[1e-3] <= over[1.0]
    text = table([row])
    assert "same outcome and step count" in text and f"| {row.pursuers} |" in text
