"""Checkpoint files: weights plus everything needed to trust and reuse them.

File layout: the line `SWARM-CHECKPOINT 1`, then the SHA-256 (hex) of the payload, then the payload (a
`torch.save` of a dict of tensors and plain values, read back with `weights_only=True`). A truncated or
altered file fails the hash check with a clear `CheckpointError`.

Every payload holds `kind` ("actor" or "train_state"), the `obs_spec` (`sim.observe.observation_spec`) and the
`scenario` it was trained with. Loading against a scenario whose observation spec differs is refused, naming
the fields that differ.
"""

from __future__ import annotations

import hashlib
import io
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from sim.config import ScenarioConfig
from sim.observe import ACTION_DIM, GOAL_FIELDS_DEFAULT, OBS_DIM, observation_spec
from sim.world import World
from policies.goals import goal_function, observe_with_goals
from policies.head import action_scale, actor_action
from policies.networks import Actor, rowwise_actor
from policies.residual import base_pursuit
from policies.safety import shield_evader

MAGIC = b"SWARM-CHECKPOINT 1\n"


class CheckpointError(ValueError):
    """A checkpoint file is missing, corrupt, of the wrong kind, or incompatible with the scenario."""


def save(path: str | Path, payload: dict[str, Any]) -> Path:
    """Write `payload` atomically (temporary file, then rename) with its hash."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    torch.save(payload, buf)
    body = buf.getvalue()
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(MAGIC + hashlib.sha256(body).hexdigest().encode() + b"\n" + body)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def load(path: str | Path, kind: str | None = None) -> dict[str, Any]:
    """Read and verify a checkpoint; `kind` checks the payload's kind."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise CheckpointError(f"{path}: cannot read checkpoint ({err.strerror})") from None
    if not data.startswith(MAGIC):
        raise CheckpointError(f"{path}: not a swarm checkpoint (missing the '{MAGIC.decode().strip()}' header)")
    digest, sep, body = data[len(MAGIC):].partition(b"\n")
    if not sep or len(digest) != 64:
        raise CheckpointError(f"{path}: checkpoint header is truncated")
    if hashlib.sha256(body).hexdigest().encode() != digest:
        raise CheckpointError(f"{path}: checkpoint is corrupt or truncated (SHA-256 of the contents does not "
                              f"match the header; {len(body)} bytes of payload)")
    try:
        payload = torch.load(io.BytesIO(body), weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unpickling failure means a bad file
        raise CheckpointError(f"{path}: checkpoint payload cannot be read ({err})") from None
    if kind is not None and payload.get("kind") != kind:
        raise CheckpointError(f"{path}: a '{payload.get('kind')}' checkpoint, expected '{kind}'")
    return payload


def check_spec(stored: dict, cfg: ScenarioConfig, where: str) -> None:
    """Refuse a checkpoint whose observation spec differs from the one `cfg` gives (with the checkpoint's goal
    fields, `policies.goals`)."""
    current = observation_spec(cfg, stored.get("goal", GOAL_FIELDS_DEFAULT))
    diffs = [f"{key}: checkpoint {stored.get(key)!r}, scenario {current[key]!r}"
             for key in sorted(set(current) | set(stored)) if stored.get(key) != current.get(key)]
    if diffs:
        raise CheckpointError(f"{where}: trained on an incompatible observation spec; "
                              + "; ".join(diffs))


def actor_payload(actor: Actor, role: str, cfg: ScenarioConfig, meta: dict[str, Any] | None = None,
                  residual_scale: float = 0.0, safety_layer: bool = False, residual_base: str = "scripted",
                  obs_goal: str = GOAL_FIELDS_DEFAULT) -> dict:
    """`residual_scale` > 0: the actor is a correction on the pursuit `residual_base` (`policies.residual`);
    `safety_layer`: an enemy actor trained through `policies.safety`'s layer, and flown through it wherever it is
    loaded (`ActorPolicy`); `obs_goal`: what its goal fields point at (`policies.goals`), kept in the obs spec."""
    return {"kind": "actor", "role": role, "obs_dim": actor.obs_dim, "action_dim": actor.action_dim,
            "actor": actor.state_dict(), "obs_spec": observation_spec(cfg, obs_goal), "scenario": cfg.to_dict(),
            "meta": meta or {}, "residual_scale": float(residual_scale), "safety_layer": bool(safety_layer),
            "residual_base": str(residual_base)}


def load_actor(path: str | Path, cfg: ScenarioConfig) -> tuple[Actor, dict]:
    """The actor of an actor checkpoint (checked against `cfg`), and the payload."""
    payload = load(path, kind="actor")
    check_spec(payload["obs_spec"], cfg, str(path))
    actor = Actor(int(payload["obs_dim"]), int(payload["action_dim"]))
    actor.load_state_dict(payload["actor"])
    actor.requires_grad_(False).eval()
    return actor, payload


class ActorPolicy:
    """Deterministic policy `fn(world, cfg) -> [B, A, 2]` from an actor: observe, run the actor on every agent's
    observation, turn its tanh outputs into actions with `policies.head.actor_action` (the head training flies
    too). The caller keeps the rows of its side.

    With `residual_scale` > 0 (pursuers only; not in the paper) the actor corrects a scripted pursuit, its
    `residual_base` (`policies.residual.BASES`, 'scripted' unless named): action = clip(base / limits +
    residual_scale x actor, -1, 1) x limits, so a zero actor flies exactly the base.

    With `safety` (enemy only; not in the paper) the enemy's action goes through `policies.safety.shield_evader`,
    which keeps it unless it leaves no way to stay clear of the battlefield edge and the NFZs.

    `obs_goal` (pursuers; not in the paper): what the goal fields of the observations point at
    (`policies.goals`), as the actor was trained."""

    def __init__(self, actor: Actor, role: str = "pursuer", residual_scale: float = 0.0, safety: bool = False,
                 residual_base: str = "scripted", obs_goal: str = GOAL_FIELDS_DEFAULT):
        if residual_scale and role != "pursuer":
            raise ValueError(f"residual_scale is for pursuer actors, not {role!r}")
        self.base = base_pursuit(residual_base)
        self.residual_base = residual_base
        if safety and role != "evader":
            raise ValueError(f"the safety layer is for enemy actors, not {role!r}")
        self.actor, self.role, self.residual_scale, self.safety = actor, role, float(residual_scale), bool(safety)
        goal_function(obs_goal)                                  # (an unknown name is refused here)
        if obs_goal != GOAL_FIELDS_DEFAULT and role != "pursuer":
            raise ValueError(f"obs_goal is for pursuer actors, not {role!r}")
        self.obs_goal = obs_goal

    def __call__(self, world: World, cfg: ScenarioConfig) -> np.ndarray:
        obs = observe_with_goals(world, cfg, self.obs_goal)
        # row by row through fixed-shape products: an agent's action does not depend on the batch around it
        out = rowwise_actor(self.actor, obs.reshape(-1, obs.shape[-1])).reshape(*obs.shape[:-1], -1)
        return actor_action(out.astype(np.float64), action_scale(cfg),
                            base=self.base(world, cfg) if self.residual_scale else None,
                            residual_scale=self.residual_scale,
                            shield=(lambda a: shield_evader(world, cfg, a)) if self.safety else None).action


def load_actor_policy(path: str | Path, cfg: ScenarioConfig, safety: bool = False) -> ActorPolicy:
    """A policy callable from an actor checkpoint; raises `CheckpointError` if it does not fit `cfg`. An enemy
    flies through the safety layer if it was trained through it (`safety_layer` in the payload) or `safety`."""
    actor, payload = load_actor(path, cfg)
    if actor.obs_dim != OBS_DIM or actor.action_dim != ACTION_DIM:
        raise CheckpointError(f"{path}: actor is {actor.obs_dim} -> {actor.action_dim}, "
                              f"the scenario needs {OBS_DIM} -> {ACTION_DIM}")
    role = str(payload.get("role", "pursuer"))
    safety = bool(safety or payload.get("safety_layer", False))
    if safety and role != "evader":
        raise CheckpointError(f"{path}: a {role} checkpoint; the safety layer is for enemy actors")
    try:
        return ActorPolicy(actor, role, float(payload.get("residual_scale", 0.0)), safety,
                           str(payload.get("residual_base", "scripted")),   # checkpoints before the key: scripted
                           str(payload["obs_spec"].get("goal", GOAL_FIELDS_DEFAULT)))
    except ValueError as err:
        raise CheckpointError(f"{path}: {err}") from None
