"""One generation's rollout as a pure function of its plan and a slice of its worlds: any split of the worlds over
workers gives the same transitions, fitness and outcomes, bit for bit.

World w of a generation is the work item (group, episode). Group g < G is pursuer actor g (the population, then the
TD3 actor); group G is the scripted demonstration (the residual base's pursuit). Each world's scenario draw and its
exploration noise come from generators seeded by (run seed, generation, group, episode) alone (`world_seeds`), as
`sim.evaluate` seeds episode i of seed S by (S, i). Actors run through `policies.networks.RowwiseForward`: every
row goes through matrix products of one fixed shape, so a row's action does not depend on which other worlds share
the batch (which `nn.Linear` on a varying number of rows does not promise: GEMM kernels round by shape). Transitions come back as bulk arrays keyed by
(step, world, agent); `merge` puts the parts of any split back into that order, the order one worker produces.

    plan = RolloutPlan(...)                      # weights and work items of one generation
    part = fly(plan, np.arange(plan.n_worlds))   # in this process: all worlds at once
    parts = [fly(plan, ids) for ids in np.array_split(np.arange(plan.n_worlds), 4)]
    assert merge(parts) == part                  # (array for array)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from sim.air import AIR_STREAM, AirRanges, AirState
from sim.config import ScenarioConfig
from sim.env import BatchedPursuitEnv
from sim.observe import ACTION_DIM, OBS_DIM, observe
from sim.scenario import sample_worlds
from sim.world import World
from policies import scripted
from policies.head import action_scale, actor_action
from policies.networks import ActorLayout, RowwiseForward, unflatten
from policies.residual import base_pursuit
from policies.safety import safe_evader_action
from policies.training_enemies import TrainingEnemies

TRANSITION_KEYS = ("obs", "act", "rew", "nxt", "term")


@dataclass(frozen=True)
class RolloutPlan:
    """Everything a worker needs to fly any subset of one generation's worlds (sent once per generation)."""

    scenario: ScenarioConfig      # this generation's scenario
    seed: int                     # the run's root seed
    generation: int
    actors: torch.Tensor          # [G, P] flat pursuer actors: the population, then the TD3 actor
    group: np.ndarray             # [B] group of each world: actor index, or G for a scripted demonstration
    episode: np.ndarray           # [B] episode index of each world within its group
    noisy_group: int              # the group flown with exploration noise (the TD3 actor)
    exploration_noise: float      # std of the Gaussian noise on tanh actions
    evader: torch.Tensor | None   # [P] flat enemy actor (co-trained or a frozen checkpoint), or [E, P] frozen
                                  # enemies that take turns (`evader_index`); None: scripted
    evader_noisy: bool            # the co-trained enemy explores too
    seed_group: np.ndarray | None = None  # [B] the group whose seeds a world takes (None: its own group); the
                                          # trainer's `common_worlds` gives the whole population the same worlds
    scripted_evader: np.ndarray | None = None  # [B] worlds flown against the scripted enemy although `evader` is
                                               # set (`scripted_evader_share`); None: none
    residual_scale: float = 0.0   # > 0: pursuer actors correct `residual_base` (`policies.head`); the
                                  # transitions keep the actor's own (noisy, clipped) output as the action
    residual_base: str = "scripted"  # the pursuit the residual actors correct and the demonstrations fly
                                     # (`policies.residual`)
    evader_safety: bool | tuple = False  # the enemy actor flies through `policies.safety`'s layer (one flag, or
                                         # one per enemy of an [E, P] `evader`); its transitions keep the action
                                         # it flew
    evader_index: np.ndarray | None = None  # [B] which of an [E, P] `evader` each world flies against; None: 0
    air: AirRanges | None = None  # the imperfect world the pursuers fly in (`sim.air`: wind, GPS noise, latency,
                                  # loss, drawn per world from its own seed); None: still air, perfect sensors
    enemy_kind: np.ndarray | None = None  # [B] int8 `policies.training_enemies` kind of each world's hand-written
                                          # enemy (scripted, direct, planning, feinting), with `evader` None;
                                          # None: the scripted enemy in every world

    @property
    def n_worlds(self) -> int:
        return len(self.group)

    @property
    def n_groups(self) -> int:
        return self.actors.shape[0]


def world_seeds(seed: int, generation: int, group: int, episode: int) -> tuple[np.random.Generator,
                                                                                 np.random.Generator]:
    """(scenario generator, exploration-noise generator) of one world of one generation."""
    world, noise = np.random.SeedSequence([seed, generation, group, episode]).spawn(2)
    return np.random.default_rng(world), np.random.default_rng(noise)


def fly(plan: RolloutPlan, ids: np.ndarray) -> dict[str, np.ndarray]:
    """Fly worlds `ids` (indices into the plan, ascending) to their end in one batched env.

    Returns bulk arrays: pursuer transitions `obs act rew nxt term` with their keys `step world agent`, the
    enemy's as `enemy_*` (co-trained enemy only), and per world `world`-ordered `ids`, `ret` (team return: sum
    over steps of the mean reward of its pursuers), `outcome`, `enemy_steps` (steps the enemy acted), plus
    `steps` (the longest episode)."""
    sc = plan.scenario
    ids = np.asarray(ids, np.int64)
    B, U, T = len(ids), sc.n_pursuer_slots, sc.max_steps
    group, G = plan.group[ids], plan.n_groups
    demo = group == G
    scripted_enemy = (np.zeros(B, bool) if plan.scripted_evader is None or plan.evader is None
                      else np.asarray(plan.scripted_evader, bool)[ids])
    scale = action_scale(sc)
    base = base_pursuit(plan.residual_base)   # the demonstrations' pursuit and the residual actors' base
    seed_group = plan.group if plan.seed_group is None else plan.seed_group
    rngs = [world_seeds(plan.seed, plan.generation, int(seed_group[i]), int(plan.episode[i])) for i in ids]
    world = World.concat([sample_worlds(sc, r, 1) for r, _ in rngs])
    noisy = group == plan.noisy_group
    needs_noise = noisy | plan.evader_noisy
    noise = np.zeros((B, T + 1, U + 1, ACTION_DIM), np.float32)
    for b in np.flatnonzero(needs_noise):
        noise[b] = rngs[b][1].standard_normal((T + 1, U + 1, ACTION_DIM), dtype=np.float32)
    env = BatchedPursuitEnv(sc, B, auto_reset=False)
    env.world = world
    sky = None if plan.air is None else AirState.draw(plan.air, [air_seed(plan, int(seed_group[i]), int(plan.episode[i]))
                                                                 for i in ids], world.n_agents)
    seen = world if sky is None else sky.perceive(world, sc)     # the pursuers' view (`sim.air`)
    obs = observe(world, sc) if sky is None else _pursuers_view(observe(world, sc), observe(seen, sc), U)
    layout = ActorLayout(OBS_DIM, ACTION_DIM)
    pursuers = RowwiseForward(unflatten(plan.actors, layout), np.repeat(group, U))   # demonstrations: zeros
    enemy = safe_enemy = None
    if plan.evader is not None:
        evaders = plan.evader if plan.evader.dim() == 2 else plan.evader[None]
        enemy_of = (np.zeros(B, np.int64) if plan.evader_index is None
                    else np.asarray(plan.evader_index, np.int64)[ids])
        enemy = RowwiseForward(unflatten(evaders, layout), enemy_of)
        safe_enemy = np.broadcast_to(np.asarray(plan.evader_safety, bool), (evaders.shape[0],))[enemy_of]
        safe_enemy = safe_enemy & ~scripted_enemy
    if plan.enemy_kind is not None and plan.evader is not None:
        raise ValueError("RolloutPlan.enemy_kind names hand-written enemies: it needs evader = None")
    hand_written = None if plan.enemy_kind is None else _HandWrittenEnemies(plan, ids)
    ret = np.zeros(B)
    enemy_steps = np.zeros(B, np.int64)
    n_present = np.maximum(world.n_pursuers, 1)
    p_parts, e_parts = [], []
    steps = 0
    while B:
        act = np.zeros((B, U + 1, ACTION_DIM), np.float32)   # tanh units: what the transitions record
        flown = np.zeros((B, U + 1, ACTION_DIM))              # physical units: what flies
        step_noise = noise[:, min(steps, T)]
        own = pursuers(obs[:, :U].reshape(B * U, OBS_DIM)).reshape(B, U, ACTION_DIM)
        if demo.any():
            own[demo] = base(seen.index(demo).read_only(), sc)[:, :U] / scale
        # one head for every row: with a residual the actors' rows (~demo) correct the base, the demonstrations
        # fly it; the scripted enemy's rows pass the same clip and scale below
        residual = plan.residual_scale and (~demo).any()
        act[:, :U], flown[:, :U] = actor_action(
            own, scale, noise=noisy[:, None, None] * plan.exploration_noise * step_noise[:, :U],
            base=base(seen.index(~demo).read_only(), sc)[:, :U] if residual else None,
            residual_scale=plan.residual_scale, rows=~demo)
        if plan.residual_scale:
            act[demo, :U] = 0.0         # as a correction, a demonstration's action is none
        scripted_rows = np.ones(B, bool) if enemy is None else scripted_enemy
        if enemy is not None:
            learned = ~scripted_enemy
            safe = safe_enemy[learned]
            shield = ((lambda a: safe_evader_action(env.world.index(safe_enemy).read_only(), sc, a))
                      if safe.any() else None)
            act[learned, U], flown[learned, U] = actor_action(
                enemy(obs[:, U])[learned], scale, noise=plan.evader_noisy * plan.exploration_noise
                * step_noise[learned, U], shield=shield, record=True, rows=safe)
        if scripted_rows.any():
            rows_world = env.world if enemy is None else env.world.index(scripted_rows)
            enemy_action = (scripted.evader(rows_world.read_only(), sc)[:, -1] if hand_written is None
                            else hand_written(rows_world, sc))
            act[scripted_rows, U], flown[scripted_rows, U] = actor_action(
                (enemy_action / scale).astype(np.float32), scale)
        before = env.world
        if sky is not None:     # the autopilots fly the pursuers' setpoints in the wind
            flown = sky.command(before, seen, flown, sc)
        nxt, rew, term, _, info = env.step(flown)
        if sky is not None:     # the wind pushes every flying UAV; the pursuers see the next state as sensed
            env.world = sky.drift(before, env.world, sc)
            seen = sky.perceive(env.world, sc)
            nxt = _pursuers_view(observe(env.world, sc), observe(seen, sc), U)
        else:
            seen = env.world
        acting = info["acting"]
        b, a = np.nonzero(acting[:, :U])
        p_parts.append(_transitions(obs, act, rew, nxt, term, b, a, steps, ids))
        if plan.evader_noisy:
            (be,) = np.nonzero(acting[:, U] & ~scripted_enemy)   # the enemy learns from its own worlds only
            e_parts.append(_transitions(obs, act, rew, nxt, term, be, np.full(len(be), U), steps, ids))
        ret += rew[:, :U].sum(axis=1) / n_present
        enemy_steps += acting[:, U]
        steps += 1
        obs = nxt
        if info["done"].all():
            break
    out = {"ids": ids, "ret": ret, "outcome": env.world.outcome.copy(), "enemy_steps": enemy_steps,
           "steps": np.array(steps)}
    out.update(_concat(p_parts, ""))
    if plan.evader_noisy:
        out.update(_concat(e_parts, "enemy_"))
    return out


class _HandWrittenEnemies:
    """The hand-written enemies of a plan with `enemy_kind` (`policies.training_enemies`), flown so that a world's
    enemy depends on its own episode alone, whatever the split of the worlds.

    The attackers recognise an episode by its constants (`policies.enemies.memory`) and tell identical worlds in one
    call apart by their order in it. With `seed_group` (common worlds) the population's worlds are identical group
    for group, so each group is one call with its own instance: in any split every world meets the same enemy, and
    every member of the population meets the same feints."""

    def __init__(self, plan: RolloutPlan, ids: np.ndarray):
        self.kinds = np.asarray(plan.enemy_kind, np.int8)[ids]
        by = plan.group[ids] if plan.seed_group is not None else np.zeros(len(ids), np.int64)
        self.calls = [(np.flatnonzero(by == g), TrainingEnemies()) for g in np.unique(by)]

    def __call__(self, world: World, sc: ScenarioConfig) -> np.ndarray:
        """[B, ACTION_DIM] every world's enemy action (physical units)."""
        if len(self.calls) == 1:
            return self.calls[0][1](world.read_only(), sc, self.kinds)
        out = np.empty((world.batch_size, ACTION_DIM))
        for rows, enemies in self.calls:
            out[rows] = enemies(world.index(rows).read_only(), sc, self.kinds[rows])
        return out


def air_seed(plan: RolloutPlan, group: int, episode: int) -> np.random.Generator:
    """The air generator of one world (its conditions and noise), apart from its scenario and exploration ones."""
    return np.random.default_rng(np.random.SeedSequence([plan.seed, plan.generation, group, episode, AIR_STREAM]))


def _pursuers_view(true_obs: np.ndarray, seen_obs: np.ndarray, n_pursuers: int) -> np.ndarray:
    """Observations with the pursuers' rows as their sensors show the world and the enemy's row as it is."""
    out = true_obs.copy()
    out[:, :n_pursuers] = seen_obs[:, :n_pursuers]
    return out


def merge(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The parts of one generation (any split of its worlds) as one part, in the order of a single worker:
    worlds ascending, transitions by (step, world, agent)."""
    parts = [p for p in parts if len(p["ids"])]
    if len(parts) == 1:
        return parts[0]
    order = np.argsort(np.concatenate([p["ids"] for p in parts]), kind="stable")
    out = {k: np.concatenate([p[k] for p in parts])[order] for k in ("ids", "ret", "outcome", "enemy_steps")}
    out["steps"] = np.array(max(int(p["steps"]) for p in parts))
    for prefix in ("", "enemy_"):
        if prefix + "obs" not in parts[0]:
            continue
        cat = {k: np.concatenate([p[prefix + k] for p in parts])
               for k in (*TRANSITION_KEYS, "step", "world", "agent")}
        order = np.lexsort((cat["agent"], cat["world"], cat["step"]))
        out.update({prefix + k: v[order] for k, v in cat.items()})
    return out


def transfer_bytes(part: dict[str, np.ndarray]) -> int:
    """Bytes of a part's arrays (what a worker sends back)."""
    return int(sum(v.nbytes for v in part.values()))


def _transitions(obs, act, rew, nxt, term, b, a, step, ids) -> dict[str, np.ndarray]:
    return {"obs": obs[b, a], "act": act[b, a], "rew": rew[b, a].astype(np.float32), "nxt": nxt[b, a],
            "term": term[b, a], "step": np.full(len(b), step, np.int32), "world": ids[b].astype(np.int32),
            "agent": np.asarray(a, np.int8)}


def _concat(parts: list[dict], prefix: str) -> dict[str, np.ndarray]:
    keys = (*TRANSITION_KEYS, "step", "world", "agent")
    if not parts:
        return {}
    return {prefix + k: np.concatenate([p[k] for p in parts]) for k in keys}
