"""Resolve a policy spec given on the command line to a callable of the `sim.policy` interface.

Specs:
- `scripted`: the scripted baseline for that side (`policies.scripted.pursuers` or `.evader`);
- `hunting` (pursuers only): the scripted pursuit with a hunter sent after an enemy that stands off
  (`policies.hunting.pursuers`);
- `guard` (pursuers only): one pursuer holds the post on the enemy's line in to the PA, the others hunt; above speed
  ratio 1.5 the hunting pursuit (`policies.guard_ring.pursuers`);
- `corner` (pursuers only): the same post, and the others squeeze the enemy's Voronoi cell to corner it; above
  speed ratio 2.5 the hunting pursuit (`policies.cornering.pursuers`);
- `planning`, `feinting` (enemy only): reference attackers of our own (`policies.enemies.ATTACKERS`): one that
  re-plans its approach to the PA edge every step by its time advantage over the pursuers' reach, one that threatens
  a side and attacks the far one; each load is a fresh policy (they keep a little state per episode);
- `suite` (enemy only): the reference suite, several enemies (`policies.enemies.suite.SUITE`); not one policy, so
  `load_policy` refuses it and `swarm eval --evader suite` flies each member on the same episodes;
- `module:function`: any importable callable `fn(world, cfg) -> [B, A, 2]`;
- a path to a checkpoint (`.pt`): a trained actor, loaded against the scenario's observation spec;
- `pretrained`: the shipped checkpoint for that side under `policies/pretrained/` (`PRETRAINED`): for the pursuers
  the residual GM-TD3 policy on the hunting base trained against three enemies (level with `hunting` on paired
  held-out episodes, and so well ahead of the ring of `scripted` against the enemies that wait outside it;
  docs/RESULTS.md, Learning); no enemy is shipped as a default (the scripted enemy is the reference);
- `SPEC+safety` (enemy only): the enemy SPEC flown through the safety layer of `policies.safety` (it keeps the
  enemy's action unless that leaves no way to stay clear of the battlefield edge and the NFZs), e.g.
  `policies/pretrained/cotrained_evader.pt+safety`.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Callable

from sim.config import ScenarioConfig
from sim.policy import Policy

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
PRETRAINED = {"pursuers": PRETRAINED_DIR / "residual_hunting_three_enemies_pursuer.pt",
              "evader": PRETRAINED_DIR / "evader.pt"}
SIDES = ("pursuers", "evader")
SAFETY_SUFFIX = "+safety"
SUITE_SPEC = "suite"          # the reference enemy suite (policies.enemies.suite)


def spec_name(spec: str) -> str:
    """A short name for a policy spec: a checkpoint by its file stem, keeping `+safety`
    ('policies/pretrained/cotrained_evader.pt+safety' -> 'cotrained_evader+safety'); other specs as given."""
    core = spec.removesuffix(SAFETY_SUFFIX)
    name = Path(core).stem if core.endswith(".pt") or Path(core).exists() else core
    return name + spec[len(core):]


class PolicySpecError(ValueError):
    """A policy spec that names nothing loadable."""


def load_policy(spec: str, cfg: ScenarioConfig, side: str) -> Policy:
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    safety = spec.endswith(SAFETY_SUFFIX)
    if safety:
        if side != "evader":
            raise PolicySpecError(f"policy {spec!r}: {SAFETY_SUFFIX} is the enemy's safety layer "
                                  f"(policies.safety); the pursuit has its own rules")
        spec = spec.removesuffix(SAFETY_SUFFIX)
    from policies.enemies import ATTACKERS
    if spec in ATTACKERS or spec == SUITE_SPEC:
        if side != "evader":
            raise PolicySpecError(f"policy {spec!r} is an enemy (policies.enemies); the pursuit has none")
        if spec == SUITE_SPEC:
            raise PolicySpecError(f"policy {spec!r} is several enemies (policies.enemies.suite.SUITE), not one: "
                                  f"fly it with `swarm eval --evader {SUITE_SPEC}`")
        policy = ATTACKERS[spec]()
        if safety:
            from policies.safety import shielded
            return shielded(policy)
        return policy
    if spec == "pretrained":
        path = PRETRAINED[side]
        if not path.exists():
            raise PolicySpecError(f"no shipped {side} policy at {path}; train one (see README) or pass 'scripted'")
        spec = str(path)
    path = Path(spec)
    if spec != "scripted" and (path.suffix == ".pt" or path.exists()):
        if not path.exists():
            raise PolicySpecError(f"policy checkpoint {path} does not exist")
        from policies.checkpoint import load_actor_policy
        return load_actor_policy(path, cfg, safety=safety)   # an actor policy keeps its actor visible (training)
    from policies.residual import BASES       # the named pursuits: 'scripted', 'hunting', 'guard', 'corner'
    if spec == "scripted" and side == "evader":
        from policies import scripted
        policy = scripted.evader
    elif spec in BASES:
        if side != "pursuers":
            raise PolicySpecError(f"policy {spec!r} is a pursuit (policies.residual.BASES); the enemy has none")
        policy = BASES[spec]
    elif ":" in spec:
        policy = _import_callable(spec)
    else:
        raise PolicySpecError(f"policy {spec!r} is neither 'scripted', 'hunting', 'guard', 'corner', 'planning', "
                              f"'feinting', 'pretrained', a checkpoint path nor 'module:function'")
    if safety:
        from policies.safety import shielded
        return shielded(policy)
    return policy


def _import_callable(spec: str) -> Callable:
    module_name, _, attr = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise PolicySpecError(f"cannot import module {module_name!r} for policy {spec!r}: {err}") from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise PolicySpecError(f"{module_name!r} has no callable {attr!r} (policy {spec!r})")
    return fn


def default_spec(side: str) -> str:
    """The shipped policy where there is one, else the scripted baseline."""
    return "pretrained" if PRETRAINED[side].exists() else "scripted"
