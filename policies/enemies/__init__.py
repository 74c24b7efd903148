"""Reference enemies of our own (not in the paper) and the reference suite they belong to.

- `planning`: `policies.enemies.planning.PlanningAttacker`, re-plans two-leg approaches to the PA edge every step
  and flies the one with the most time in hand over the pursuers' reach (`policies.enemies.reach`);
- `feinting`: `policies.enemies.feint.FeintingAttacker`, threatens one side, then attacks the far one;
- `suite`: `policies.enemies.suite.SUITE`, every reference enemy, flown one after the other on the same episodes
  (`swarm eval --evader suite`), the worst case the headline.
Both attackers keep a little state per episode (`policies.enemies.memory`); a fresh instance per evaluation.
"""

from __future__ import annotations


def _planning():
    from policies.enemies.planning import PlanningAttacker
    return PlanningAttacker()


def _feinting():
    from policies.enemies.feint import FeintingAttacker
    return FeintingAttacker()


# enemy spec -> a factory of a fresh policy (`sim.policy` interface)
ATTACKERS = {"planning": _planning, "feinting": _feinting}
