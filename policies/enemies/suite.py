"""The reference enemy suite: the enemies every pursuit is measured against, one after the other on the same
episodes, the worst case (the member the pursuit captures least often) the headline. Spec: `--evader suite`.

Members, in table order (add a learned league member by appending its spec to `SUITE`):
- `scripted`: the scripted enemy (`policies.scripted.evader`); it circles outside the guard ring and presses late;
- `planning`, `feinting`: the attackers of `policies.enemies`;
- the learned league: the co-trained enemy flown through its safety layer (it loses itself when flown raw) and the
  enemy trained through that layer (it waits).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from policies.loader import PRETRAINED_DIR, SAFETY_SUFFIX, SUITE_SPEC, spec_name
from sim.config import ScenarioConfig
from sim.evaluate import EvalReport, run_episodes, summarise
from sim.world import Outcome

SUITE: tuple[str, ...] = (
    "scripted",
    "planning",
    "feinting",
    str(PRETRAINED_DIR / "cotrained_evader.pt") + SAFETY_SUFFIX,
    str(PRETRAINED_DIR / "cotrained_safe_evader.pt"),
)


def member_names(specs: tuple[str, ...] = SUITE) -> list[str]:
    """Short names of the members, as the tables print them ('cotrained_evader+safety', ...)."""
    return [spec_name(s) for s in specs]


def fly_suite(cfg: ScenarioConfig, pursuers, episodes: int, seed: int, batch_size: int = 500, load: Callable | None = None, run: Callable = run_episodes,
              progress: Callable[[str], Callable[[int], None] | None] | None = None,
              specs: tuple[str, ...] = SUITE) -> dict[str, dict[str, np.ndarray]]:
    """Fly `pursuers` against every member on episodes 0..episodes-1 of `seed` (the same episodes for each: episode i
    is drawn from its own generator, `sim.evaluate.episode_worlds`). Returns per member name the per-episode
    results of `run` (`sim.evaluate.run_episodes` or a pool's). `load(spec, cfg, side)` loads a member (default
    `policies.loader.load_policy`); `progress(name)` may return a callback for that member's episodes."""
    if load is None:
        from policies.loader import load_policy as load
    out = {}
    for spec, name in zip(specs, member_names(specs)):
        enemy = load(spec, cfg, "evader")
        out[name] = run(cfg, pursuers, enemy, episodes, seed, batch_size=batch_size,
                        progress=progress(name) if progress else None)
    return out


def worst_case(reports: dict[str, EvalReport]) -> str:
    """The member the pursuit captured least often (ties: more breaches first, then suite order)."""
    return min(reports, key=lambda k: (reports[k].success.rate, -reports[k].breach.rate))


def most_breached(reports: dict[str, EvalReport]) -> str:
    """The member that breached the PA most often (ties: fewer captures first, then suite order): the defence's worst
    case, beside the capture's (`worst_case`)."""
    return max(reports, key=lambda k: (reports[k].breach.rate, -reports[k].success.rate))


def summarise_suite(cfg: ScenarioConfig, results: dict[str, dict[str, np.ndarray]], seed: int) -> dict:
    """{"members": {name: EvalReport}, "worst": name}."""
    reports = {name: summarise(cfg, r, seed) for name, r in results.items()}
    return {"members": reports, "worst": worst_case(reports)}


def captured(results: dict[str, np.ndarray]) -> np.ndarray:
    """[episodes] bool: the pursuit captured the enemy."""
    return results["outcome"] == Outcome.CAPTURED
