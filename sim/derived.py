"""The one cache of values derived from a scenario config.

A `ScenarioConfig` is frozen, so a table computed from it never changes; the step computes a few such tables
and reads them every step. They are kept here, one `Derived` per config object, and never written into the
config: `derived(cfg)` returns that config's `Derived`, made empty on first use. Each of its tables is a dict
from the size it was built for (agents or pursuer slots, taken from the world's arrays) to read-only arrays; the
module that owns a table fills it with its own arithmetic on first use:

- `speed_limits[n_agents]`: ([A] min, [A] max) speed, pursuers first, the enemy last (sim.world.speed_limits)
- `chord_table[U]`: [U + 1, U + 1] d_expect_ij by (slots on the circle, slot gap) (sim.encircle.chord_table)
- `guard_post_tables[U]` (`[(U, True)]` for the full ring): the guard posts by team size and rotation, and their
  penalty (sim.guard._post_tables)
- `reward_weights[U]`: [4, U + 1] per-agent reward weights (sim.rewards._weights)

The entry is keyed by the config object's id and dropped when the config is collected, so two equal configs
have their own tables (equal fields give equal tables; the id keeps 0.0 and -0.0 apart) and the lookup costs
one dict read, not a hash of every field. Nothing here is pickled with a config: a config sent to another
process (a Ray worker, the log writer) builds its tables there on first use.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sim.config import ScenarioConfig


@dataclass(frozen=True, eq=False)
class Derived:
    """The derived tables of one config, by size (see the module docstring); filled by their owners."""

    speed_limits: dict[int, Any] = field(default_factory=dict)
    chord_table: dict[int, Any] = field(default_factory=dict)
    guard_post_tables: dict[int, Any] = field(default_factory=dict)
    reward_weights: dict[int, Any] = field(default_factory=dict)


_BY_CONFIG: dict[int, Derived] = {}


def derived(cfg: "ScenarioConfig") -> Derived:
    """The `Derived` of this config object (made on first use, dropped with the config)."""
    entry = _BY_CONFIG.get(id(cfg))
    if entry is None:   # two threads may both get here: each fills equal tables, the last one stays
        entry = _BY_CONFIG[id(cfg)] = Derived()
        weakref.finalize(cfg, _BY_CONFIG.pop, id(cfg), None)
    return entry


def cached_configs() -> int:
    """How many configs have derived tables now (for tests)."""
    return len(_BY_CONFIG)
