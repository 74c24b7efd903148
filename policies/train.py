"""The training loop shared by TD3, GA-TD3 and GM-TD3 (paper Algorithm 1), on one batched world per generation.

One generation:
1. Roll out: every individual of the population flies `worlds_per_individual` episodes and the TD3 actor flies
   `td3_worlds` (with exploration noise), each world seeded by (seed, generation, group, episode) and flown by
   `policies.rollout.fly`, in this process or split over Ray workers (`policies.distributed`): the result is the
   same for any split. Pursuers share one actor per individual (parameter sharing); every alive pursuer's
   transition goes into the shared replay buffer R, the enemy's into its own. Fitness = mean episode return of
   the team (mean over its pursuers).
2. TD3: `grad_steps_per_generation` updates of the pursuer learner (and of the enemy, if co-trained).
3. Every `sync_period` generations the TD3 actor replaces the worst individual if its fitness is higher.
4. GA (`policies.evolution.evolve`): elite kept, crossover and mutation on the top half; with MMD the bottom half
   is trained by gradient on eq. 10 against the elite.
Everything random comes from generators split from `seed`; a resumable checkpoint holds them all, so a resumed run
equals an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from sim.config import ScenarioConfig
from sim.evaluate import evaluate
from sim.observe import ACTION_DIM, OBS_DIM, observation_spec
from sim.world import Outcome
from policies import checkpoint as ckpt
from policies import scripted
from policies.config import TrainConfig, algo_preset
from policies.enemies import ATTACKERS
from policies.evolution import evolve, rank_order
from policies.loader import SAFETY_SUFFIX, spec_name
from policies.mmd import mmd2
from policies.networks import Actor, ActorLayout, actor_to_flat, flat_to_actor_, stacked_actor_forward
from policies.replay import GeneticMemory, ReplayBuffer
from policies.residual import base_pursuit
from policies.rollout import TRANSITION_KEYS, RolloutPlan, fly, transfer_bytes
from policies.td3 import TD3Agent, td3_update
from policies.training_enemies import heldout_kinds

STATE_FILE = "state.pt"
METRICS_FILE = "metrics.jsonl"


@dataclass
class Streams:
    """Every generator of a run, split from one root seed."""

    replay: np.random.Generator    # buffer sampling (TD3 and MMD)
    ga: np.random.Generator        # selection, genetic-memory sampling
    torch_init: torch.Generator
    torch_td3: torch.Generator
    torch_enemy: torch.Generator
    torch_ga: torch.Generator

    @classmethod
    def from_seed(cls, seed: int) -> "Streams":
        # Children 0 and 1 once seeded the worlds and the exploration noise; those are now seeded per world
        # (`policies.rollout.world_seeds`). The other streams keep their children.
        kids = np.random.SeedSequence(seed).spawn(8)
        np_gens = [np.random.default_rng(k) for k in kids[2:4]]
        torch_gens = [torch.Generator().manual_seed(int(k.generate_state(1, np.uint64)[0] >> 1)) for k in kids[4:]]
        return cls(*np_gens, *torch_gens)

    def state_dict(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            g = getattr(self, f.name)
            out[f.name] = json.dumps(g.bit_generator.state) if isinstance(g, np.random.Generator) else g.get_state()
        return out

    def load_state_dict(self, state: dict) -> None:
        for f in dataclasses.fields(self):
            g = getattr(self, f.name)
            if isinstance(g, np.random.Generator):
                g.bit_generator.state = json.loads(state[f.name])
            else:
                g.set_state(state[f.name])


def evader_policy(spec: str, cfg: ScenarioConfig, safety: bool = False) -> Callable | None:
    """None for a co-trained (TD3) enemy, else the frozen enemy's policy callable (PATH or PATH+safety; `safety`
    flies it through `policies.safety`'s layer)."""
    if spec == "td3":
        return None
    if spec == "scripted":
        return scripted.evader
    if spec.endswith(SAFETY_SUFFIX):
        spec, safety = spec.removesuffix(SAFETY_SUFFIX), True
    return ckpt.load_actor_policy(spec, cfg, safety=safety)


class Trainer:
    """State of one training run; `run_generation` advances it; `state_dict` makes it resumable.

    `pool`, if set, flies each generation's worlds (`fly(plan) -> part`, e.g. `policies.distributed.RayPool`);
    None flies them in this process. Either gives the same run."""

    pool = None

    def __init__(self, cfg: TrainConfig):
        self.cfg = cfg = algo_preset(cfg)
        self.scenario = cfg.scenario_config()
        self.layout = ActorLayout(OBS_DIM, ACTION_DIM)
        self.rng = Streams.from_seed(cfg.seed)
        self.pursuer = TD3Agent(OBS_DIM, ACTION_DIM, cfg.td3, self.rng.torch_td3)
        init = self.rng.torch_init
        self.pursuer.actor.load_state_dict(Actor(OBS_DIM, ACTION_DIM, init).state_dict())
        self.pursuer.actor_target.load_state_dict(self.pursuer.actor.state_dict())
        k = cfg.population_size
        self.pop = (torch.stack([actor_to_flat(Actor(OBS_DIM, ACTION_DIM, init)) for _ in range(k)])
                    if k else torch.zeros(0, self.layout.n_params))
        self.memory = GeneticMemory(max(k, 1), cfg.evo.memory_capacity, OBS_DIM)
        self.replay = ReplayBuffer(cfg.replay_capacity, OBS_DIM, ACTION_DIM)
        self.frozen_evader = evader_policy(cfg.evader, self.scenario, cfg.evader_safety)
        # a frozen checkpoint trained through the layer (or named PATH+safety) flies through it here too
        self.evader_safety = cfg.evader_safety or bool(getattr(self.frozen_evader, "safety", False))
        # further frozen enemies (`more_evaders`) take turns with the first over the worlds; each policy carries its
        # own layer flag (PATH+safety, the checkpoint's, or evader_safety)
        self.more_evaders = [evader_policy(spec, self.scenario, cfg.evader_safety) for spec in cfg.more_evaders]
        self.enemy = None
        self.enemy_replay = None
        if self.frozen_evader is None:
            self.enemy = TD3Agent(OBS_DIM, ACTION_DIM, cfg.td3, self.rng.torch_enemy)
            self.enemy_replay = ReplayBuffer(max(cfg.replay_capacity // 3, 1), OBS_DIM, ACTION_DIM)
        self.generation = 0
        self.episodes_done = 0
        self.env_steps = 0      # world-steps simulated
        self.grad_steps = 0
        self.fitness = np.zeros(k)
        # elite_mean_fitness: fitness summed over the generations each row has flown unchanged, and their count
        self.fit_sum, self.fit_count = np.zeros(k), np.zeros(k, np.int64)
        self.scale = ckpt.action_scale(self.scenario)
        if cfg.init_actor == "zero":
            self.zero_last_layers()
        elif cfg.init_actor not in ("", "imitation"):
            self.warm_start(ckpt.load_actor(cfg.init_actor, self.scenario)[0])

    def warm_start(self, actor: Actor) -> None:
        """Start the TD3 actor (and its target) and every individual from `actor` (`init_actor`, not in the paper)."""
        self.pursuer.actor.load_state_dict(actor.state_dict())
        self.pursuer.actor_target.load_state_dict(actor.state_dict())
        if self.pop.shape[0]:
            self.pop[:] = actor_to_flat(actor)[None]

    def zero_last_layers(self) -> None:
        """`init_actor = 'zero'`: every actor keeps its random layers but outputs 0 (a zero last layer), so with
        `residual_scale` every individual starts as the scripted pursuit itself."""
        last = self.pursuer.actor.net[-1]
        with torch.no_grad():
            last.weight.zero_()
            last.bias.zero_()
        self.pursuer.actor_target.load_state_dict(self.pursuer.actor.state_dict())
        weight, bias = self.layout.slices()[-1]
        self.pop[:, weight] = 0.0
        self.pop[:, bias] = 0.0

    def scenario_for(self, generation: int) -> ScenarioConfig:
        """The scenario of a generation: `speed_ratios`, if given, are cycled through generation by generation."""
        ratios = self.cfg.speed_ratios
        return self.scenario.replace(speed_ratio=ratios[generation % len(ratios)]) if ratios else self.scenario

    # -- rollout -------------------------------------------------------------------------------
    def _groups(self) -> tuple[int, int]:
        """(actor groups, worlds per group): the population then the TD3 actor."""
        cfg = self.cfg
        if cfg.algo == "td3":
            return 1, (cfg.evo.population_size + 1) * cfg.worlds_per_individual
        return self.pop.shape[0] + 1, cfg.worlds_per_individual

    def rollout_plan(self, ratio_index: int | None = None) -> RolloutPlan:
        """This generation's work: the actors' weights and the (group, episode) of every world. `ratio_index`
        (with `mix_speed_ratios`): the worlds flown at `speed_ratios[ratio_index]`, episodes numbered on from
        the previous ratios' so every world has its own seed."""
        cfg = self.cfg
        n_groups, per = self._groups()
        td3_worlds = per if cfg.algo == "td3" else cfg.td3_worlds
        sizes = [per] * (n_groups - 1) + [td3_worlds, cfg.demo_worlds]
        group = np.repeat(np.arange(n_groups + 1), sizes)              # [B] actor group; n_groups = demo
        first = 0 if ratio_index is None else ratio_index * max(sizes)
        episode = np.concatenate([first + np.arange(n) for n in sizes])
        scenario = (self.scenario_for(self.generation) if ratio_index is None
                    else self.scenario.replace(speed_ratio=cfg.speed_ratios[ratio_index]))
        actors = torch.cat([self.pop, actor_to_flat(self.pursuer.actor)[None]])
        seed_group = np.where(group < self.pop.shape[0], 0, group) if cfg.common_worlds else None
        scripted_evader, n_scripted = None, 0
        if cfg.scripted_evader_share > 0:  # the first share of each group's worlds (config: evader is not scripted)
            n_scripted = np.repeat([round(cfg.scripted_evader_share * n) for n in sizes], sizes)
            scripted_evader = episode - first < n_scripted
        evader = self.enemy.actor if self.enemy is not None else getattr(self.frozen_evader, "actor", None)
        evader_flat = None if evader is None else actor_to_flat(evader).detach().clone()
        evader_safety, evader_index = evader is not None and self.evader_safety, None
        if self.more_evaders:       # [E, P] enemies, world by world in turn (config: evader is a frozen PATH)
            frozen = [self.frozen_evader, *self.more_evaders]
            evader_flat = torch.stack([actor_to_flat(e.actor).detach() for e in frozen])
            evader_safety = tuple(bool(e.safety) for e in frozen)   # each loaded with its own layer flag
            evader_index = np.maximum(episode - first - n_scripted, 0) % len(frozen)   # over each group's own worlds
        enemy_kind = None
        if cfg.attacker_share > 0:  # the first share of each group's worlds (config: evader is scripted)
            enemy_kind = np.concatenate([heldout_kinds(n, 0.0, cfg.attacker_share) for n in sizes])
        return RolloutPlan(scenario=scenario, seed=cfg.seed, generation=self.generation,
                           actors=actors.detach().clone(), group=group, episode=episode, noisy_group=n_groups - 1,
                           exploration_noise=cfg.td3.exploration_noise,
                           evader=evader_flat, evader_noisy=self.enemy is not None, seed_group=seed_group,
                           scripted_evader=scripted_evader, residual_scale=cfg.residual_scale,
                           residual_base=cfg.residual_base, evader_safety=evader_safety, evader_index=evader_index,
                           air=cfg.air_ranges(), enemy_kind=enemy_kind)

    def rollout(self) -> dict:
        if not (self.cfg.mix_speed_ratios and self.cfg.speed_ratios):
            return self._rollout(None)
        # every ratio every generation; fitness and rates are means over the ratios (each ratio weighs the same)
        rolls, demos, sent = [], [], {"weights_out": 0, "transitions_back": 0}
        for j in range(len(self.cfg.speed_ratios)):
            rolls.append(self._rollout(j))
            demos.append(getattr(self, "last_demo", None))
            sent = {k: v + self.last_rollout_bytes[k] for k, v in sent.items()}
        self.last_rollout_bytes = sent
        if self.cfg.demo_worlds:
            self.last_demo = {k: float(np.mean([d[k] for d in demos])) for k in demos[0]}
        out = {k: np.mean([r[k] for r in rolls], axis=0) for k in ("fitness", "captured")}
        out.update({k: float(np.mean([r[k] for r in rolls])) for k in ("success_all", "defended")})
        out["by_ratio"] = {float(r): float(roll["success_all"]) for r, roll in zip(self.cfg.speed_ratios, rolls)}
        out["steps"] = int(max(r["steps"] for r in rolls))
        return out

    def _rollout(self, ratio_index: int | None) -> dict:
        plan = self.rollout_plan(ratio_index)
        part = self.pool.fly(plan) if self.pool is not None else fly(plan, np.arange(plan.n_worlds))
        self.last_rollout_bytes = {"weights_out": int(plan.actors.nbytes) + (int(plan.evader.nbytes) if
                                                                              plan.evader is not None else 0),
                                   "transitions_back": transfer_bytes(part)}
        group, n_groups = plan.group, plan.n_groups
        demo_rows = group == n_groups
        ret, outcome = part["ret"], part["outcome"]
        self.env_steps += int(part["enemy_steps"].sum())
        self._store(part, "", self.replay)
        if self.enemy is not None:
            self._store(part, "enemy_", self.enemy_replay)
        if self.pop.shape[0]:  # genetic memory: each individual's own states (demonstrations excluded)
            obs_group = group[part["world"]]
            for k in range(self.pop.shape[0]):
                self.memory.add(k, part["obs"][obs_group == k])
        self.episodes_done += plan.n_worlds
        fit = np.array([ret[group == g].mean() for g in range(n_groups)])
        if self.cfg.demo_worlds:
            self.last_demo = {"fitness": float(ret[demo_rows].mean()),
                              "captured": float((outcome[demo_rows] == Outcome.CAPTURED).mean())}
        captured = outcome == Outcome.CAPTURED
        learner = ~demo_rows
        return {"fitness": fit, "success_all": float(captured[learner].mean()),
                "captured": np.array([captured[group == g].mean() for g in range(n_groups)]),
                "defended": float((outcome[learner] != Outcome.BREACHED).mean()), "steps": int(part["steps"])}

    @staticmethod
    def _store(part: dict, prefix: str, buffer: ReplayBuffer) -> None:
        o, a, r, n, d = (part[prefix + k] for k in TRANSITION_KEYS)
        if len(o):
            buffer.add(o, a, r, n, d.astype(np.float32))

    # -- learning ------------------------------------------------------------------------------
    def train_td3(self) -> dict:
        cfg = self.cfg
        metrics: dict[str, float] = {}
        if len(self.replay) < max(cfg.warmup_transitions, cfg.td3.batch_size):
            return metrics
        for _ in range(cfg.grad_steps_per_generation):
            m = td3_update(self.pursuer, self.replay.sample(self.rng.replay, cfg.td3.batch_size))
            if self.enemy is not None and len(self.enemy_replay) >= cfg.td3.batch_size:
                e = td3_update(self.enemy, self.enemy_replay.sample(self.rng.replay, cfg.td3.batch_size))
                m.update({f"enemy_{k}": v for k, v in e.items()})
            metrics.update(m)
        self.grad_steps += cfg.grad_steps_per_generation
        return metrics

    def mmd_train(self, rows: np.ndarray) -> float | None:
        """Gradient steps on eq. 10 for `rows` of the population: maximise Q_1(s, pi(s)) / mean|Q_1| + beta MMD^2
        (elite, pi). The Q term is scaled by its batch mean magnitude (not in the paper) so beta is scale free."""
        evo = self.cfg.evo
        if len(rows) == 0 or len(self.replay) < evo.mmd_batch_size:
            return None
        theta = self.pop[torch.from_numpy(rows)].clone().requires_grad_(True)
        opt = torch.optim.Adam([theta], lr=self.cfg.td3.lr_actor)
        elite = self.pop[:1]
        critic = self.pursuer.critic.requires_grad_(False)
        n = len(rows)
        total = 0.0
        for _ in range(evo.mmd_steps):
            s = self.replay.sample_obs(self.rng.replay, evo.mmd_batch_size)
            states = s.expand(n, -1, -1)
            actions = stacked_actor_forward(theta, states, self.layout)                  # [n, N, 2]
            with torch.no_grad():
                elite_actions = stacked_actor_forward(elite, s[None], self.layout).expand(n, -1, -1)
            q = critic.q1_value(states, actions)                                          # [n, N]
            q_term = q.mean(1) / q.detach().abs().mean(1).clamp_min(1e-6)
            diversity = mmd2(elite_actions, actions, evo.mmd_kernel_sigma)
            loss = -(q_term + evo.mmd_beta * diversity).sum()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total = float(diversity.mean().detach())
        critic.requires_grad_(True)
        self.pop[torch.from_numpy(rows)] = theta.detach()
        return total

    def run_generation(self) -> dict:
        t0 = time.perf_counter()
        env_steps_before = self.env_steps
        roll = self.rollout()
        t1 = time.perf_counter()
        metrics = self.train_td3()
        k = self.pop.shape[0]
        fit_pop, fit_td3 = roll["fitness"][:k], float(roll["fitness"][-1])
        record = {"generation": self.generation + 1, "episodes": self.episodes_done, "env_steps": self.env_steps,
                  "grad_steps": self.grad_steps, "charts/fitness_td3": fit_td3,
                  "charts/success_td3": float(roll["captured"][-1]), "charts/defended": roll["defended"],
                  "charts/success_all": roll["success_all"],
                  "charts/steps": roll["steps"]}
        if k:
            captured = roll["captured"][:k].copy()
            fit_now = fit_pop
            if self.cfg.elite_mean_fitness:  # rows carried over unchanged: the mean over their generations
                fit_pop = (self.fit_sum + fit_now) / (self.fit_count + 1)
            injected = False
            if (self.generation + 1) % self.cfg.sync_period == 0 and fit_td3 > fit_pop.min():
                worst = int(np.argmin(fit_pop))
                self.pop[worst] = actor_to_flat(self.pursuer.actor)
                fit_pop, fit_now = fit_pop.copy(), fit_now.copy()
                fit_pop[worst] = fit_now[worst] = fit_td3
                self.fit_sum[worst] = self.fit_count[worst] = 0
                captured[worst] = roll["captured"][-1]
                injected = True
            best = int(np.argmax(fit_pop))
            self.fit_sum, self.fit_count = self._carried(self.fit_sum + fit_now, self.fit_count + 1,
                                                         rank_order(fit_pop))
            record.update({"charts/fitness_best": float(fit_pop.max()), "charts/fitness_mean": float(fit_now.mean()),
                           "charts/success_best": float(captured[best]),
                           "charts/elite_generations": int(self.fit_count[0]),
                           "charts/success_pop": float(roll["captured"][:k].mean()), "charts/injected": injected})
            self.pop, grad_rows = evolve(self.pop, fit_pop, self.cfg.evo, self.layout, self.memory, self.rng.ga,
                                         self.rng.torch_ga)
            self.fitness = np.sort(fit_pop)[::-1].copy()
            mmd = self.mmd_train(grad_rows)
            if mmd is not None:
                record["losses/mmd2"] = mmd
        if self.cfg.demo_worlds:
            record.update({"charts/fitness_demo": self.last_demo["fitness"],
                           "charts/success_demo": self.last_demo["captured"]})
        if self.cfg.speed_ratios and not self.cfg.mix_speed_ratios:
            record["charts/speed_ratio"] = self.scenario_for(self.generation).speed_ratio
        for ratio, rate in roll.get("by_ratio", {}).items():
            record[f"charts/success_ratio_{ratio:g}"] = rate
        t2 = time.perf_counter()
        self.generation += 1
        record.update(metrics)
        record.update({f"transfer/{k}_bytes": v for k, v in self.last_rollout_bytes.items()})
        if self.pool is not None:
            record.update({"workers/n": self.pool.n_workers, "workers/replaced": self.pool.last_replaced})
        record.update({"time/rollout_s": t1 - t0, "time/learn_s": t2 - t1,
                       "charts/env_steps_per_s": (self.env_steps - env_steps_before) / max(t1 - t0, 1e-9),
                       "charts/grad_steps_per_s": (self.cfg.grad_steps_per_generation * (2 if self.enemy else 1))
                       / max(t2 - t1, 1e-9) if metrics else 0.0})
        return record

    def _carried(self, fit_sum: np.ndarray, fit_count: np.ndarray, order: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The fitness history after `evolve` sorted the rows by `order`: the elite rows keep theirs (they are
        copied unchanged); every other row is a new child or gradient-trained, so it starts afresh."""
        new_sum, new_count = np.zeros_like(fit_sum), np.zeros_like(fit_count)
        n = min(self.cfg.evo.n_elite, len(order))
        new_sum[:n], new_count[:n] = fit_sum[order[:n]], fit_count[order[:n]]
        return new_sum, new_count

    @property
    def finished(self) -> bool:
        return self.episodes_done >= self.cfg.episodes

    # -- the result ------------------------------------------------------------------------------
    def candidates(self) -> dict[str, Actor]:
        """The TD3 actor, the elite and the next `validation_candidates - 1` ranks (`rank2`, ...)."""
        out = {"td3": self.pursuer.actor}
        for rank in range(min(self.cfg.validation_candidates, self.pop.shape[0])):
            actor = flat_to_actor_(self.pop[rank], Actor(OBS_DIM, ACTION_DIM))
            out["elite" if rank == 0 else f"rank{rank + 1}"] = actor
        return out

    def validation_evaders(self) -> dict[str, Callable]:
        """The enemies the validation flies against: the frozen one, or the co-trained one (and the scripted one
        too with `scripted_evader_share`, the suite's attackers with `attacker_share`). A fresh instance of each
        attacker per call: they keep a plan per episode, so each evaluation gets its own."""
        enemy = (self.frozen_evader if self.enemy is None
                 else ckpt.ActorPolicy(self.enemy.actor, "evader", safety=self.evader_safety))
        if self.more_evaders:       # each frozen enemy by its file name
            enemies = {spec_name(spec) + " ": policy for spec, policy in
                       zip((self.cfg.evader, *self.cfg.more_evaders), (enemy, *self.more_evaders))}
            return enemies | ({"scripted enemy ": scripted.evader} if self.cfg.scripted_evader_share > 0 else {})
        if self.cfg.attacker_share > 0:            # (the config asks evader = 'scripted' for it)
            return {"scripted enemy ": scripted.evader} | {f"{name} ": make() for name, make in ATTACKERS.items()}
        if self.cfg.scripted_evader_share == 0:    # (the config refuses a share with evader = 'scripted')
            return {"": enemy}
        return {("td3 enemy " if self.enemy is not None else "frozen enemy "): enemy, "scripted enemy ": scripted.evader}

    def choose_champion(self) -> tuple[str, Actor, dict]:
        """The candidate with the best capture rate on validation episodes (seed `validation_seed`), at every one
        of `speed_ratios` if given (each ratio `validation_episodes`), else at the scenario's ratio. Rule 'mean':
        the highest mean capture rate; 'vs_scripted': the largest worst-ratio margin over the scripted pursuit
        flown on the same episodes (its scores are returned as 'scripted'); 'vs_base': the same over the residual's
        base (returned as 'base (NAME)')."""
        cfg = self.cfg
        ratios = tuple(dict.fromkeys(cfg.speed_ratios)) or (self.scenario.speed_ratio,)  # a repeated ratio once
        candidates = self.candidates()
        policies = {name: ckpt.ActorPolicy(actor, residual_scale=cfg.residual_scale,
                                               residual_base=cfg.residual_base)
                    for name, actor in candidates.items()}
        # the reference pursuit flown on the same episodes: the ring, or the residual's own base ('vs_base')
        reference = {"vs_scripted": ("scripted", scripted.pursuers),
                     "vs_base": (f"base ({cfg.residual_base})", base_pursuit(cfg.residual_base))}.get(cfg.validation_rule)
        if reference is not None:
            policies[reference[0]] = reference[1]
        scores = {}
        for name, policy in policies.items():
            by_ratio = {}
            for enemy_name in self.validation_evaders():
                for ratio in ratios:
                    enemy = self.validation_evaders()[enemy_name]   # fresh attackers for every evaluation
                    rep = evaluate(self.scenario.replace(speed_ratio=ratio), policy, enemy,
                                   cfg.validation_episodes, cfg.validation_seed, air=cfg.air_ranges())
                    by_ratio[f"{enemy_name}{ratio:g}"] = {"success": float(rep.success.rate),
                                                          "defended": float(rep.defended.rate)}
            scores[name] = {"success": float(np.mean([v["success"] for v in by_ratio.values()])),
                            "defended": float(np.mean([v["defended"] for v in by_ratio.values()])),
                            "by_ratio": by_ratio}
        if reference is not None:
            margin_key = "margin_" + cfg.validation_rule        # margin_vs_scripted | margin_vs_base
            base = scores[reference[0]]["by_ratio"]
            for name in candidates:
                scores[name][margin_key] = min(v["success"] - base[r]["success"]
                                               for r, v in scores[name]["by_ratio"].items())
            key = lambda n: (scores[n][margin_key], scores[n]["success"], scores[n]["defended"])
        else:
            key = lambda n: (scores[n]["success"], scores[n]["defended"])
        best = max(candidates, key=key)
        return best, candidates[best], scores

    # -- checkpoints -----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "kind": "train_state", "config": self.cfg.to_dict(), "obs_spec": observation_spec(self.scenario),
            "scenario": self.scenario.to_dict(), "generation": self.generation, "episodes_done": self.episodes_done,
            "env_steps": self.env_steps, "grad_steps": self.grad_steps, "pop": self.pop.clone(),
            "fitness": torch.from_numpy(self.fitness.copy()), "pursuer": self.pursuer.state_dict(),
            "fit_sum": torch.from_numpy(self.fit_sum.copy()), "fit_count": torch.from_numpy(self.fit_count.copy()),
            "enemy": self.enemy.state_dict() if self.enemy else None, "replay": self.replay.state_dict(),
            "enemy_replay": self.enemy_replay.state_dict() if self.enemy_replay else None,
            "memory": self.memory.state_dict(), "rng": self.rng.state_dict(),
        }

    def load_state_dict(self, state: dict, where: str = "checkpoint") -> None:
        # The episode budget may grow (extending a finished run equals a longer uninterrupted one); nothing else.
        stored, current = dict(state["config"]), self.cfg.to_dict()
        stored.pop("episodes"), current.pop("episodes")
        if stored != current:
            diff = sorted(k for k in set(stored) | set(current) if stored.get(k) != current.get(k))
            raise ckpt.CheckpointError(f"{where}: the run was started with a different config "
                                       f"(differs in: {', '.join(diff)}); resume without changing options")
        ckpt.check_spec(state["obs_spec"], self.scenario, where)
        self.generation, self.episodes_done = int(state["generation"]), int(state["episodes_done"])
        self.env_steps, self.grad_steps = int(state["env_steps"]), int(state["grad_steps"])
        self.pop = state["pop"].clone()
        self.fitness = state["fitness"].numpy().copy()
        self.fit_sum, self.fit_count = state["fit_sum"].numpy().copy(), state["fit_count"].numpy().copy()
        self.pursuer.load_state_dict(state["pursuer"])
        if self.enemy is not None:
            self.enemy.load_state_dict(state["enemy"])
            self.enemy_replay.load_state_dict(state["enemy_replay"])
        self.replay.load_state_dict(state["replay"])
        self.memory.load_state_dict(state["memory"])
        self.rng.load_state_dict(state["rng"])

    def save_state(self, out: Path) -> Path:
        return ckpt.save(out / STATE_FILE, self.state_dict())

    def save_actors(self, out: Path, champion: tuple[str, Actor, dict] | None = None) -> dict[str, Path]:
        meta = {"algo": self.cfg.algo, "seed": self.cfg.seed, "generation": self.generation,
                "episodes": self.episodes_done, "env_steps": self.env_steps}
        paths = {}
        for name, actor in self.candidates().items():
            paths[name] = ckpt.save(out / f"pursuer_{name}.pt",
                                    ckpt.actor_payload(actor, "pursuer", self.scenario, {**meta, "candidate": name},
                                                       self.cfg.residual_scale,
                                                       residual_base=self.cfg.residual_base))
        if champion is not None:
            name, actor, scores = champion
            paths["pursuer"] = ckpt.save(out / "pursuer.pt", ckpt.actor_payload(
                actor, "pursuer", self.scenario, {**meta, "candidate": name, "validation": scores},
                self.cfg.residual_scale, residual_base=self.cfg.residual_base))
        if self.enemy is not None:
            paths["evader"] = ckpt.save(out / "evader.pt", ckpt.actor_payload(self.enemy.actor, "evader",
                                                                                self.scenario, meta,
                                                                                safety_layer=self.evader_safety))
        return paths


def train(cfg: TrainConfig, out: Path, resume: bool = False, progress: Callable[[dict], None] | None = None,
          log: Callable[[str], None] = print, pool=None) -> Trainer:
    """Run (or resume) a training run into `out`: metrics.jsonl, state.pt, actor checkpoints. `pool` (e.g. a
    `policies.distributed.RayPool`) flies the rollouts; the result is the same without it."""
    torch.set_num_threads(cfg.torch_threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    trainer = Trainer(cfg)
    trainer.pool = pool
    metrics_path = out / METRICS_FILE
    if resume:
        state_path = out / STATE_FILE
        if not state_path.exists():
            raise ckpt.CheckpointError(f"{state_path}: no checkpoint to resume from")
        trainer.load_state_dict(ckpt.load(state_path, kind="train_state"), str(state_path))
        _truncate_metrics(metrics_path, trainer.generation)
        log(f"resumed {out} at generation {trainer.generation} ({trainer.episodes_done} episodes)")
    else:
        if metrics_path.exists():
            metrics_path.unlink()
        if cfg.init_actor == "imitation":
            trainer.warm_start(_imitation_actor(trainer, out, log))
    (out / "config.json").write_text(json.dumps(trainer.cfg.to_dict(), indent=2))
    start = time.perf_counter()
    while not trainer.finished:
        record = trainer.run_generation()
        record["time/wall_s"] = time.perf_counter() - start
        with open(metrics_path, "a") as f:
            f.write(json.dumps(_jsonable(record)) + "\n")
        if progress:
            progress(record)
        if trainer.generation % cfg.checkpoint_every == 0 or trainer.finished:
            trainer.save_state(out)
            trainer.save_actors(out)
    champion = trainer.choose_champion()
    trainer.save_actors(out, champion)
    log(_champion_summary(champion, cfg.validation_episodes))
    return trainer


def _imitation_actor(trainer: Trainer, out: Path, log: Callable[[str], None]) -> Actor:
    """Behaviour cloning of the scripted pursuit (`policies.imitation`) against the run's enemy; written to
    `out/imitation.pt` and reused from there if present (a restarted run does not redo it)."""
    from policies.imitation import imitate

    path = out / "imitation.pt"
    if path.exists():
        log(f"warm start from {path}")
        return ckpt.load_actor(path, trainer.scenario)[0]
    evader = trainer.frozen_evader or scripted.evader
    t0 = time.perf_counter()
    actor, report = imitate(trainer.scenario, trainer.cfg.imitation, evader=evader,
                            progress=lambda row: log(f"imitation round {row['round']}: {row['samples']} states, "
                                                     f"loss {row['loss']:.4f}, learner captured "
                                                     f"{row['learner_captured']}"))
    ckpt.save(path, ckpt.actor_payload(actor, "pursuer", trainer.scenario,
                                       {"imitation": report.rounds, "wall_s": time.perf_counter() - t0}))
    log(f"imitation: {report.samples} states in {time.perf_counter() - t0:.0f} s -> {path}")
    return actor


def _champion_summary(champion: tuple[str, Actor, dict], episodes: int) -> str:
    """The validation as a few readable lines: the champion, then each candidate's capture rate per case."""
    name, _, scores = champion
    lines = [f"champion: {name} (validation capture, {episodes} episodes per case)"]
    for cand, score in scores.items():
        cases = ", ".join(f"{case} {v['success']:.1%}" for case, v in score["by_ratio"].items())
        margin = "".join(f"; worst margin over {what} {score[key]:+.1%}"
                         for key, what in (("margin_vs_scripted", "scripted"), ("margin_vs_base", "the base"))
                         if key in score)
        lines.append(f"  {cand}: mean {score['success']:.1%} ({cases}){margin}")
    return "\n".join(lines)


def _truncate_metrics(path: Path, generation: int) -> None:
    if not path.exists():
        return
    lines = [ln for ln in path.read_text().splitlines() if ln and json.loads(ln)["generation"] <= generation]
    path.write_text("".join(ln + "\n" for ln in lines))


def _jsonable(record: dict) -> dict:
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in record.items()}
