"""The policy head: the one function that turns an actor's tanh output into the action a vehicle flies.

Evaluation and the bridge (`policies.checkpoint.ActorPolicy`), the generation rollouts of GA-TD3 / GM-TD3
(`policies.rollout.fly`), FastTD3 and GM-TD3's exploring worlds (`policies.fast_td3`, `policies.gm_td3`) and the
imitation rollouts (`policies.imitation`) all call `actor_action`; what differs between them (exploration noise, a
residual base, the enemy's safety layer, whether the action flown is the one a transition records) is a parameter.

    limits = action_scale(cfg)                                   # [2]: accel m/s^2, heading rate rad/s per tanh unit
    act = actor_action(tanh_out, limits)                         # act.action: [..., 2] in physical units
    act = actor_action(tanh_out, limits, base=scripted.pursuers(world, cfg), residual_scale=0.5)
    act = actor_action(tanh_out, limits, noise=sigma * eps)      # training: act.tanh is what the replay keeps

Every step works in the float type of `tanh_out` (float32 in training, float64 in evaluation) and in the order
below, so a caller that passes the same arrays gets the same bits as before the head was one function.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from sim.config import ScenarioConfig


def action_scale(cfg: ScenarioConfig) -> np.ndarray:
    """[2] float64 multipliers from tanh units to (accel m/s^2, heading rate rad/s): the action limits."""
    return np.array([cfg.accel_max_m_s2, cfg.heading_rate_max_rad_s])


class HeadAction(NamedTuple):
    """What `actor_action` gives: the actor's own action and the action that flies."""

    tanh: np.ndarray     # [..., 2] the actor's action in tanh units, in the dtype of its output: after the noise
                         # and the clip (with `record`, the safety layer's action brought back to tanh units); a
                         # residual actor's is its correction, not the sum. What a training transition records.
    action: np.ndarray   # [..., 2] float64 (accel m/s^2, heading rate rad/s): what flies


def actor_action(tanh_out: np.ndarray, scale: np.ndarray, *, noise: np.ndarray | None = None,
                 base: np.ndarray | None = None, residual_scale: float = 0.0,
                 shield: Callable[[np.ndarray], np.ndarray] | None = None, record: bool = False,
                 rows: np.ndarray | None = None) -> HeadAction:
    """The action of actor output `tanh_out` [..., 2] (tanh units, in [-1, 1]) under the limits `scale` [2]
    (`action_scale`: m/s^2 and rad/s per tanh unit). In this order:

    1. `noise` (training's exploration, tanh units, broadcast to `tanh_out`) is added, in `tanh_out`'s dtype;
    2. the sum is clipped to [-1, 1] (a bare tanh output passes unchanged): `tanh`, the actor's action;
    3. with `base` (not in the paper: a residual pursuer actor), the action is the correction of that pursuit's
       action `base` (physical units): clip(base / scale + residual_scale x tanh, -1, 1), in `tanh_out`'s dtype,
       so a zero actor flies the base exactly;
    4. it is scaled to physical units: x scale, float64;
    5. `shield` (not in the paper: the enemy's safety layer, e.g. `policies.safety.shield_evader` of the world),
       a function from physical actions to physical actions, replaces it with the action that keeps the enemy
       clear. With `record` (training) the shielded action is brought back to tanh units in `tanh_out`'s dtype,
       and that is what `tanh` holds and what flies: a transition records exactly the action flown.

    `rows` (a boolean mask over the leading axes of `tanh_out`) limits the residual or the shield to those rows:
    `base` then holds those rows only, and the shield sees only theirs; the other rows fly `tanh`. A residual base
    and a shield are never combined (the residual is the pursuers', the safety layer the enemy's).
    """
    if base is not None and shield is not None:
        raise ValueError("actor_action: a residual base and a safety shield are not combined")
    tanh = np.array(tanh_out, copy=True)
    if noise is not None:
        tanh += noise
    np.clip(tanh, -1.0, 1.0, out=tanh)
    rows = Ellipsis if rows is None else rows
    flown = tanh
    if base is not None:
        flown = tanh.copy()
        flown[rows] = np.clip(base / scale + residual_scale * tanh[rows], -1.0, 1.0)
    action = flown * scale
    if shield is not None:
        safe = shield(action[rows])
        if record:
            tanh[rows] = safe / scale
            action[rows] = tanh[rows] * scale
        else:
            action[rows] = safe
    return HeadAction(tanh, action)
