"""The scripted pursuits a residual pursuer actor can correct (project choice, not in the paper).

A residual actor's action is clip(base / limits + residual_scale x actor, -1, 1) x limits (`policies.head`), so a zero
actor flies its base exactly. The base is named in the training config (`residual_base`) and in the checkpoint, so
a checkpoint always flies on the base it was trained on:
- `scripted`: the guard-and-intercept pursuit of `policies.scripted.pursuers`;
- `hunting`: the same with a hunter sent after an enemy that stands off (`policies.hunting.pursuers`);
- `guard`: one pursuer on the post on the enemy's line in, the others hunting (`policies.guard_ring.pursuers`);
- `corner`: the same post, the others squeezing the enemy's Voronoi cell (`policies.cornering.pursuers`).
"""

from __future__ import annotations

from typing import Callable

from policies import cornering, guard_ring, hunting, scripted

BASES: dict[str, Callable] = {"scripted": scripted.pursuers, "hunting": hunting.pursuers,
                              "guard": guard_ring.pursuers, "corner": cornering.pursuers}


def base_pursuit(name: str) -> Callable:
    """The base pursuit `fn(world, cfg) -> [B, A, 2]` called `name`; ValueError naming the choices otherwise."""
    try:
        return BASES[name]
    except KeyError:
        raise ValueError(f"residual base {name!r}: must be one of {sorted(BASES)}") from None
