"""GM-TD3 on the FastTD3 core: a population of actors and the RL actor fly disjoint slices of the same batched
worlds, all their experience trains one distributional critic, and a genetic algorithm runs every generation.

The paper's learner (PAPER.md, "Learning": ERL with a GA, the MMD diversity term of eq. 6-10 and the stable
mutation of eq. 11-12) on the from-scratch core of `policies.fast_td3` (many parallel worlds, n-step returns, a C51
twin critic, observation normalisation folded into the saved actor, a curriculum over speed ratio).

One generation (`GMTD3.generation`), top to bottom:
1. every world is reset; world b is flown by member `owner[b]` (`world_owners`): population actor k < K or, for
   k = K, the RL actor (with FastTD3's per-world exploration noise; the population with `pop_noise_std`). The
   slices are disjoint and cover every world once, so the population costs no extra world steps;
2. `generation_steps` env steps of all worlds; after each, the FastTD3 updates (`Run.learn`: critic on the shared
   n-step replay that every member fills, the RL actor every `policy_delay` critic steps). The last step cuts every
   episode in flight as a truncation (bootstrapped), so no episode spans two generations;
3. fitness of each member: the capture rate of the first episode of each of its worlds (complete when
   `generation_steps` >= the time limit), plus `fitness_return_weight` x its mean scaled return per pursuer;
4. the GA (`policies.evolution.evolve`): ranked by fitness, `n_elite` kept, the others children of two tournament
   winners from the top half, neuron-wise crossover, then mutation: with `stable_mutation` the sensitivity-scaled
   step (eq. 11-12) on states from each individual's genetic memory (the normalised states it flew, passed to its
   children), else a plain Gaussian step;
5. with `mmd` the bottom half keeps its weights and takes `mmd_steps` gradient steps on eq. 10,
   Q(s, pi(s)) / mean|Q| + beta MMD^2(pi_elite(s), pi(s)) (`policies.mmd.mmd2`), s from the shared replay;
6. every `inject_every` generations the RL actor's weights replace the last row (ERL's periodic injection);
7. every `eval_every` generations the RL actor and the elite fly the curriculum's held-out episodes (the better
   one's rate advances the curriculum), and the better one flies the validation episodes at `validation_ratio`
   (seed `validation_seed`, apart from the 1000-1999 test seeds); the best on validation so far is what is saved.

`population_size = 0` is plain TD3 on the FastTD3 core: `Run.collect` / `Run.learn` unchanged, no resets, no GA.
GA on with `mmd` and `stable_mutation` off is GA-TD3; both on is GM-TD3. The budget is env steps of all worlds
(`env_steps`, rounded up to whole generations), so a run is reproducible on the same kind of CPU; `max_minutes`
is an optional extra wall-clock cap (a run it stops is not reproducible, and its record says so).

    python -m policies.gm_td3 --config policies/pretrained/gm_td3_scratch.toml --out runs/gm-scratch
    swarm eval --pursuers runs/gm-scratch/pursuer.pt --evader scripted --speed-ratio 1.4 --episodes 200 --seed 1000

Measured (2026-12-19, shared 2-core AMD EPYC, torch 1 thread; docs/notebook/2026-12-19-gm-td3-scratch.md): the
committed config, seed 0, 8400 env steps in 26.5 min, gives 68.5% [61.8, 74.5] captured at ratio 1.4 and 13.0% at
ratio 2 against the scripted enemy (the eval above, 200 episodes) and 9.0% against the suite's worst member (the
planning attacker) at 1.4. `--population-size 0` at the same budget: 71.0% at 1.4 (paired p = 0.65) and 4.5% at 2
(p = 0.005). The MMD-trained half of the population captured 0-9% nearly every generation.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from logs.metadata import git_commit
from sim.config import ScenarioConfig
from sim.evaluate import wilson_interval
from sim.observe import ACTION_DIM, OBS_DIM
from sim.world import Outcome
from policies import checkpoint as ckpt
from policies.curriculum import Stage
from policies.evolution import EvoConfig, evolve
from policies.fast_td3 import FastTD3, FastTD3Config, Run, evaluate_heldout
from policies.head import actor_action
from policies.mmd import mmd2
from policies.networks import Actor, ActorLayout, actor_to_flat, flat_to_actor_, stacked_actor_forward
from policies.normalize import fold_into_actor
from policies.replay import GeneticMemory
from policies.run_folder import documented as _h, open_run_folder

# the files a checkpoint's git_commit is marked dirty for
SOURCES = ("policies/gm_td3.py", "policies/fast_td3.py", "policies/evolution.py", "policies/goals.py",
           "policies/cornering.py", "sim")


@dataclass(frozen=True)
class GMTD3Config:
    fast: FastTD3Config = field(default_factory=FastTD3Config, metadata={"doc": "the FastTD3 core ([fast])"})
    evo: EvoConfig = field(default_factory=lambda: EvoConfig(population_size=6),
                           metadata={"doc": "the GA and both switches ([evo]: population_size, mmd, "
                                            "stable_mutation, ...)"})
    env_steps: int = _h(7200, "budget: env steps of all worlds (rounded up to whole generations)")
    max_minutes: float = _h(0.0, "extra wall-clock cap (min); 0: none")
    generation_steps: int = _h(600, "env steps per generation (600 = the 300 s time limit: every member's "
                                    "first episodes complete)")
    rl_share: float = _h(0.25, "share of the worlds the RL actor flies (the population splits the rest)")
    pop_noise_std: float = _h(0.05, "exploration noise std of the population's worlds (tanh units)")
    inject_every: int = _h(2, "generations between injections of the RL actor into the population")
    fitness_return_weight: float = _h(0.01, "fitness = capture rate + this x mean scaled return per pursuer")
    memory_per_step: int = _h(4, "states each member adds to its genetic memory per env step")
    eval_every: int = _h(1, "generations between held-out evaluations")
    validation_ratio: float = _h(1.4, "speed ratio of the validation episodes that pick the saved actor")
    validation_episodes: int = _h(64, "validation episodes per evaluation")
    validation_seed: int = _h(30_000, "seed of the validation episodes (apart from 1000-1999 and eval_seed)")
    validation_strong_share: float = _h(0.0, "share of the validation episodes flown against the planning and "
                                             "feinting attackers (half each; the rest the scripted enemy)")

    @property
    def population_size(self) -> int:
        return self.evo.population_size

    @property
    def algo(self) -> str:
        if self.population_size == 0:
            return "td3"
        if not (self.evo.mmd or self.evo.stable_mutation):
            return "ga-td3"
        if self.evo.mmd and self.evo.stable_mutation:
            return "gm-td3"
        return "gm-td3-no-mmd" if not self.evo.mmd else "gm-td3-no-stable-mutation"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict, where: str = "config") -> "GMTD3Config":
        data = dict(data)
        fast = _typed(FastTD3Config, data.pop("fast", {}), f"{where} [fast]")
        evo = _typed(EvoConfig, data.pop("evo", {}), f"{where} [evo]")
        return cls(fast=fast, evo=evo, **_fields(cls, data, f"{where} [gm]", skip=("fast", "evo")))

    @classmethod
    def load(cls, path: str | Path) -> "GMTD3Config":
        path = Path(path)
        data = tomllib.loads(path.read_text())
        unknown = set(data) - {"gm", "fast", "evo"}
        if unknown:
            raise ValueError(f"{path}: unknown table(s) {sorted(unknown)}; known: gm, fast, evo")
        return cls.from_dict({**data.get("gm", {}), "fast": data.get("fast", {}), "evo": data.get("evo", {})},
                             where=str(path))


def _fields(kind: type, data: dict, where: str, skip: tuple[str, ...] = ()) -> dict:
    known = {f.name: f for f in dataclasses.fields(kind) if f.name not in skip}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known: {sorted(known)}")
    out = {}
    for name, value in data.items():
        default = known[name].default
        out[name] = tuple(value) if isinstance(value, list) else type(default)(value) if isinstance(
            default, (int, float)) and not isinstance(default, bool) else value
    return out


def _typed(kind: type, data: dict, where: str):
    return kind(**_fields(kind, data, where))


# -- the population's slices of the worlds -------------------------------------------------------------------------

def world_owners(n_worlds: int, population_size: int, rl_share: float) -> np.ndarray:
    """[n_worlds] which member flies each world: 0..K-1 the population (contiguous equal blocks, sizes differing by
    at most one), K the RL actor (the last round(rl_share x n_worlds) worlds, at least one). K = 0: all RL."""
    if population_size == 0:
        return np.zeros(n_worlds, np.int64)
    n_rl = min(max(int(round(rl_share * n_worlds)), 1), n_worlds - population_size)
    if n_rl < 1:
        raise ValueError(f"{n_worlds} worlds cannot give {population_size} members and the RL actor a world each")
    owner = np.full(n_worlds, population_size, np.int64)
    for k, block in enumerate(np.array_split(np.arange(n_worlds - n_rl), population_size)):
        owner[block] = k
    return owner


def fresh_actor(generator: torch.Generator, last_layer_std: float) -> Actor:
    """An actor initialised as FastTD3's: default init, the last layer near zero (near-zero first actions)."""
    actor = Actor(OBS_DIM, ACTION_DIM, generator)
    with torch.no_grad():
        actor.net[-1].weight.normal_(0.0, last_layer_std, generator=generator)
        actor.net[-1].bias.zero_()
    return actor


def mmd_term(actions: torch.Tensor, elite_actions: torch.Tensor, evo: EvoConfig) -> torch.Tensor:
    """[R] beta MMD^2(elite, pi) of eq. 10 per trained row (actions [R, N, 2]); zeros when `mmd` is off."""
    if not evo.mmd:
        return actions.new_zeros(actions.shape[0])
    return evo.mmd_beta * mmd2(elite_actions.expand_as(actions), actions, evo.mmd_kernel_sigma)


def mmd_loss(learner: FastTD3, theta: torch.Tensor, elite: torch.Tensor, batch: dict[str, torch.Tensor],
             evo: EvoConfig, layout: ActorLayout) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq. 10 for rows theta [R, P]: -(Q(s, pi(s)) / mean|Q| + beta MMD^2(pi_elite(s), pi(s))) summed over rows,
    and the MMD term [R]. The Q term (min of the twin critics' means) is scaled by its batch mean magnitude (not in
    the paper, as in `policies.train`) so beta is scale free."""
    rows = learner.normalise(batch["obs"])                               # [N, critic_obs]
    n = theta.shape[0]
    states = rows[:, :OBS_DIM][None].expand(n, -1, -1)
    actions = stacked_actor_forward(theta, states, layout)              # [R, N, 2]
    with torch.no_grad():
        elite_actions = stacked_actor_forward(elite[None], states[:1], layout)
    q1, q2 = learner.critic.values(rows[None].expand(n, -1, -1), actions)
    q = torch.minimum(q1, q2)                                           # [R, N]
    q_term = q.mean(1) / q.detach().abs().mean(1).clamp_min(1e-6)
    diversity = mmd_term(actions, elite_actions, evo)
    return -(q_term + diversity).sum(), diversity.detach()


# -- the learner ---------------------------------------------------------------------------------------------------

class GMTD3(Run):
    """FastTD3's run (worlds, replay, learner, curriculum) plus the population, its genetic memories and the GA."""

    def __init__(self, cfg: GMTD3Config, scenario: ScenarioConfig | None = None):
        super().__init__(cfg.fast, scenario)
        self.gm = cfg
        K, B = cfg.population_size, cfg.fast.n_worlds
        self.K = K
        self.layout = ActorLayout(OBS_DIM, ACTION_DIM)
        self.owner = world_owners(B, K, cfg.rl_share)
        self.rl_worlds = self.owner == K
        kids = np.random.SeedSequence([cfg.fast.seed, 2]).spawn(2)
        self.rng_ga = np.random.default_rng(kids[0])
        self.gen_ga = torch.Generator().manual_seed(int(kids[1].generate_state(1, np.uint64)[0] >> 1))
        self.pop = torch.stack([actor_to_flat(fresh_actor(self.gen_ga, cfg.fast.actor_init_scale))
                                for _ in range(K)]) if K else torch.zeros(0, self.layout.n_params)
        self.memory = GeneticMemory(max(K, 1), cfg.evo.memory_capacity, OBS_DIM)
        self.fitness = np.zeros(K + 1)
        self.generations = 0
        self.last_mmd = float("nan")

    # -- acting --------------------------------------------------------------------------------------------------

    def member_actions(self, own: np.ndarray) -> np.ndarray:
        """[B, U, 2] deterministic tanh actions of every world's pursuers by the world's owner."""
        B, U = own.shape[:2]
        out = np.zeros((B, U, ACTION_DIM), np.float32)
        with torch.no_grad():
            x = self.learner.norm(torch.from_numpy(own.reshape(B, U * OBS_DIM)).reshape(B, U, OBS_DIM))
            for k in range(self.K + 1):
                rows = np.flatnonzero(self.owner == k)
                xs = x[torch.from_numpy(rows)].reshape(1, -1, OBS_DIM)
                if k == self.K:
                    a = self.learner.actor(xs[0])
                else:
                    a = stacked_actor_forward(self.pop[k:k + 1], xs, self.layout)[0]
                out[rows] = a.reshape(len(rows), U, ACTION_DIM).numpy()
        return out

    def collect_members(self, cut: bool) -> dict:
        """One env step of every world, each flown by its owner; the n-step transitions into the shared replay;
        `cut`: every episode in flight ends here as a truncation. Returns the env's info."""
        U = self.U
        t0 = time.perf_counter()
        own = self.obs[:, :U]
        alive = self.env.world.alive[:, :U]
        self.learner.norm.update(own[alive])
        act = self.member_actions(own)
        sigma = np.where(self.rl_worlds, self.sigma, self.gm.pop_noise_std).astype(np.float32)
        noise = self.rng_noise.standard_normal(act.shape, np.float32) * sigma[:, None, None]
        self._remember(own, alive)
        return self.step_worlds(own, actor_action(act, self.scale, noise=noise), t0, time.perf_counter(), cut=cut)

    def _remember(self, own: np.ndarray, alive: np.ndarray) -> None:
        """A few normalised states each population member flew into its genetic memory (for eq. 11)."""
        if not (self.gm.evo.stable_mutation and self.gm.memory_per_step):
            return
        x = self.learner.normalise(torch.from_numpy(own.reshape(own.shape[0], -1))).numpy().reshape(own.shape)
        for k in range(self.K):
            mine = x[self.owner == k][alive[self.owner == k]]
            if len(mine):
                pick = self.rng_ga.choice(len(mine), min(self.gm.memory_per_step, len(mine)), replace=False)
                self.memory.add(k, mine[np.sort(pick)].astype(np.float32))

    # -- one generation ------------------------------------------------------------------------------------------

    def generation(self) -> dict:
        """Fly one generation, learn after every step, then (K > 0) fitness, GA, MMD and injection."""
        gm, G = self.gm, self.gm.generation_steps
        metrics: dict[str, list[float]] = {}
        if self.K == 0:                                   # plain TD3 on the FastTD3 core
            for _ in range(G):
                self.collect()
                for k, v in self.learn().items():
                    metrics.setdefault(k, []).append(v)
            self.generations += 1
            return {k: float(np.mean(v)) for k, v in metrics.items()}

        # 1. every world starts a fresh episode, flown by its owner
        self.obs = self.env.reset()
        U = self.U
        n_pursuers = np.maximum(self.env.world.alive[:, :U].sum(1), 1)
        first = np.ones(self.cfg.n_worlds, bool)          # the world is still in its first episode
        captured = np.zeros(self.cfg.n_worlds)
        ret = np.zeros(self.cfg.n_worlds)
        # 2. fly and learn
        for t in range(G):
            info = self.collect_members(cut=t == G - 1)
            ret[first] += info["rewards"][first, :U].sum(1) * self.cfg.reward_scale / n_pursuers[first]
            ended = info["done"] & first
            if ended.any():
                captured[ended] = info["final_outcome"][ended] == Outcome.CAPTURED
            first &= ~info["done"]
            for k, v in self.learn().items():
                metrics.setdefault(k, []).append(v)
        # 3. fitness per member from the first episode of each of its worlds
        score = captured + gm.fitness_return_weight * ret
        self.fitness = np.array([score[self.owner == k].mean() for k in range(self.K + 1)])
        self.capture_by_member = np.array([captured[self.owner == k].mean() for k in range(self.K + 1)])
        # 4. GA: elite, tournament, crossover, mutation (stable or Gaussian)
        self.pop, grad_rows = self.ga_step(self.fitness[:self.K])
        # 5. MMD: the bottom half by gradient on eq. 10
        self.last_mmd = self.mmd_train(grad_rows)
        # 6. the RL actor into the population
        self.generations += 1
        if self.generations % gm.inject_every == 0:
            self.pop[-1] = actor_to_flat(self.learner.actor)
        out = {k: float(np.mean(v)) for k, v in metrics.items()}
        out["losses/mmd2"] = self.last_mmd
        return out

    def ga_step(self, fitness: np.ndarray) -> tuple[torch.Tensor, np.ndarray]:
        """`policies.evolution.evolve` on the population: new population (elite first) and the rows for MMD."""
        return evolve(self.pop, fitness, self.gm.evo, self.layout, self.memory, self.rng_ga, self.gen_ga)

    def mmd_train(self, rows: np.ndarray) -> float:
        """`mmd_steps` Adam steps on eq. 10 for `rows` of the population; the mean MMD^2 of the last step."""
        evo = self.gm.evo
        if len(rows) == 0 or len(self.replay) < evo.mmd_batch_size:
            return float("nan")
        theta = self.pop[torch.from_numpy(rows)].clone().requires_grad_(True)
        opt = torch.optim.Adam([theta], lr=self.cfg.lr_actor)
        elite = self.pop[0].clone()
        self.learner.critic.requires_grad_(False)
        diversity = torch.zeros(len(rows))
        for _ in range(evo.mmd_steps):
            loss, diversity = mmd_loss(self.learner, theta, elite, self.replay.sample(self.rng_ga, evo.mmd_batch_size),
                                       evo, self.layout)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        self.learner.critic.requires_grad_(True)
        self.pop[torch.from_numpy(rows)] = theta.detach()
        return float(diversity.mean() / max(evo.mmd_beta, 1e-12))

    # -- candidates, evaluation ----------------------------------------------------------------------------------

    def candidates(self) -> list[tuple[str, Actor]]:
        """The RL actor and (K > 0) the elite, as actors on normalised observations."""
        out = [("rl", self.learner.actor)]
        if self.K:
            out.append(("elite", flat_to_actor_(self.pop[0], Actor(OBS_DIM, ACTION_DIM)).requires_grad_(False)))
        return out

    def evaluate_actor(self, actor: Actor, stage: Stage, episodes: int, seed: int):
        flying = copy.copy(self.learner)
        flying.actor = actor
        t0 = time.perf_counter()
        held = evaluate_heldout(flying, self.base_scenario, stage, episodes, seed, self.cfg.gamma,
                                self.cfg.reward_scale)
        self.timers["eval"] += time.perf_counter() - t0
        return held


# -- the training run ----------------------------------------------------------------------------------------------

def train(cfg: GMTD3Config, out: Path, log: Callable[[str], None] = print,
          scenario: ScenarioConfig | None = None, config_path: str | None = None) -> dict:
    """Generations until the env-step budget (or `max_minutes`); writes config.json, metrics.jsonl, pursuer.pt
    (the best actor on validation, normaliser folded in: a plain `Actor` checkpoint) and learner.pt."""
    torch.set_num_threads(cfg.fast.torch_threads)
    out, metrics_path = open_run_folder(out, cfg.to_dict())
    run = GMTD3(cfg, scenario)
    start = time.perf_counter()
    validation = Stage(cfg.validation_ratio, strong_share=cfg.validation_strong_share)
    best: dict = {"capture": -1.0}
    record: dict = {}
    stopped_by = "env_steps"
    while run.env_steps < cfg.env_steps:
        metrics = run.generation()
        if run.generations % cfg.eval_every and run.env_steps < cfg.env_steps:
            continue
        stage = run.curriculum.stage
        held = {name: run.evaluate_actor(actor, stage, cfg.fast.eval_episodes, cfg.fast.eval_seed)
                for name, actor in run.candidates()}
        pick = max(held, key=lambda n: (held[n].capture_rate, n == "rl"))
        actor = dict(run.candidates())[pick]
        val = run.evaluate_actor(actor, validation, cfg.validation_episodes, cfg.validation_seed)
        if val.capture_rate > best["capture"]:
            best = {"capture": val.capture_rate, "captured": val.captured, "episodes": val.episodes,
                    "which": pick, "generation": run.generations, "env_steps": run.env_steps,
                    "actor": fold_into_actor(actor, run.learner.norm)}
        wall = time.perf_counter() - start
        record = _record(run, held, pick, val, best, metrics, wall)
        record["curriculum/promoted"] = run.advance_curriculum(held[pick].capture_rate)
        with open(metrics_path, "a") as f:
            f.write(json.dumps(record) + "\n")
        log(_progress_line(record))
        if cfg.max_minutes and wall >= cfg.max_minutes * 60.0 and run.env_steps < cfg.env_steps:
            stopped_by = "max_minutes"
            break
    save(run, out, record, best, stopped_by, config_path, time.perf_counter() - start)
    return record


def _record(run: GMTD3, held: dict, pick: str, val, best: dict, metrics: dict, wall: float) -> dict:
    stage = run.curriculum.stage
    h = held[pick]
    lo, hi = wilson_interval(h.captured, h.episodes)
    vlo, vhi = wilson_interval(val.captured, val.episodes)
    rec = {"time/wall_s": wall, "generation": run.generations, "env_steps": run.env_steps,
           "world_steps": run.world_steps, "updates": run.learner.n_updates, "transitions": run.replay.size,
           "stage/speed_ratio": stage.speed_ratio, "stage/direct_share": stage.direct_share,
           "stage/strong_share": stage.strong_share, "stage/index": run.curriculum.index, "eval/picked": pick,
           "eval/by_enemy": h.by_enemy, "val/by_enemy": val.by_enemy,
           "eval/episodes": h.episodes, "eval/capture_rate": h.capture_rate, "eval/capture_ci95": [lo, hi],
           "eval/breach_rate": h.breached / max(h.episodes, 1),
           "val/speed_ratio": run.gm.validation_ratio, "val/capture_rate": val.capture_rate,
           "val/capture_ci95": [vlo, vhi], "val/best": best["capture"], "val/best_generation": best["generation"],
           "critic/mc_abs_err": h.mc_abs_err, "critic/mc_abs_dev": h.mc_abs_dev, "critic/mc_slope": h.mc_slope,
           "train/episodes": run.episodes, "train/capture_rate": run.captures / max(run.episodes, 1),
           "speed/world_steps_per_s": run.world_steps / max(wall, 1e-9)}
    rec.update({f"eval/{n}_capture_rate": v.capture_rate for n, v in held.items()})
    if run.K:
        rec["fitness/members"] = run.fitness.tolist()
        rec["fitness/capture_by_member"] = run.capture_by_member.tolist()
    rec.update({f"time/{k}_s": v for k, v in run.timers.items()})
    rec.update(metrics)
    run.episodes = run.captures = 0
    return rec


def _progress_line(r: dict) -> str:
    lo, hi = r["eval/capture_ci95"]
    vlo, vhi = r["val/capture_ci95"]
    fit = ""
    if "fitness/capture_by_member" in r:
        c = r["fitness/capture_by_member"]
        fit = f" | gen capture pop max {max(c[:-1]):.0%} rl {c[-1]:.0%}"
    return (f"[{r['time/wall_s']:6.0f} s] gen {r['generation']} ({r['env_steps']} env steps)"
            f" | ratio {r['stage/speed_ratio']:.1f}"
            + (f" (attackers {r['stage/strong_share']:.0%})" if r["stage/strong_share"] else "") +
            f" held-out {r['eval/capture_rate']:.0%} [{lo:.0%}, {hi:.0%}]"
            f" ({r['eval/picked']}; rl {r['eval/rl_capture_rate']:.0%})"
            f" | val @{r['val/speed_ratio']:.1f} {r['val/capture_rate']:.0%} [{vlo:.0%}, {vhi:.0%}]"
            f" best {r['val/best']:.0%} (gen {r['val/best_generation']})" + fit +
            f" | loss q {r.get('losses/critic', float('nan')):.3f} pi {r.get('losses/actor', float('nan')):+.2f}"
            f" mmd2 {r.get('losses/mmd2', float('nan')):.3f}"
            f" | {r['speed/world_steps_per_s']:.0f} world-steps/s"
            + (" | promoted" if r["curriculum/promoted"] else ""))


def save(run: GMTD3, out: Path, record: dict, best: dict, stopped_by: str, config_path: str | None,
         wall_s: float) -> None:
    """pursuer.pt: the best actor on validation with the normaliser of its time folded in (a plain `Actor`
    checkpoint for `swarm eval --pursuers`), recording how it was made; learner.pt: the final learner state."""
    cfg = run.gm
    actor = best.get("actor") or fold_into_actor(run.learner.actor, run.learner.norm)
    meta = {"algo": cfg.algo, "trainer": "policies.gm_td3", "seed": cfg.fast.seed, "config": cfg.to_dict(),
            "config_path": config_path, "budget_env_steps": cfg.env_steps, "env_steps": run.env_steps,
            "world_steps": run.world_steps, "updates": run.learner.n_updates, "generations": run.generations,
            "stopped_by": stopped_by, "wall_s": wall_s, "git_commit": git_commit(paths=SOURCES),
            "torch": str(torch.__version__), "torch_threads": cfg.fast.torch_threads,
            "selected": {k: v for k, v in best.items() if k != "actor"},
            "selection": f"best validation capture at ratio {cfg.validation_ratio}, {cfg.validation_episodes} "
                         f"episodes of seed {cfg.validation_seed}"
                         + (f", {cfg.validation_strong_share:.0%} of them against the planning and feinting attackers"
                            if cfg.validation_strong_share else ""),
            "curriculum_stage": dataclasses.asdict(run.curriculum.stage), "last_eval": record,
            "init": "random (no scripted base, no clone, no residual)", "folded_normalizer": True}
    scenario = run.base_scenario.replace(speed_ratio=cfg.validation_ratio)
    ckpt.save(out / "pursuer.pt", ckpt.actor_payload(actor, "pursuer", scenario, meta, obs_goal=cfg.fast.obs_goal))
    ckpt.save(out / "learner.pt", {"kind": "gm_td3_learner", "config": cfg.to_dict(),
                                   "actor": run.learner.actor.state_dict(), "critic": run.learner.critic.state_dict(),
                                   "normalizer": run.learner.norm.state_dict(), "population": run.pop.clone(),
                                   "curriculum": run.curriculum.state_dict()})


# -- command line --------------------------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m policies.gm_td3", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=None, help="TOML with tables [gm], [fast], [evo]")
    parser.add_argument("--out", type=Path, required=True, help="run folder")
    parser.add_argument("--seed", type=int, default=None, help="override [fast] seed")
    parser.add_argument("--env-steps", type=int, default=None, help="override the env-step budget")
    parser.add_argument("--max-minutes", type=float, default=None, help="override the wall-clock cap")
    parser.add_argument("--population-size", type=int, default=None, help="override [evo] population_size")
    parser.add_argument("--mmd", action=argparse.BooleanOptionalAction, default=None, help="override [evo] mmd")
    parser.add_argument("--stable-mutation", action=argparse.BooleanOptionalAction, default=None,
                        help="override [evo] stable_mutation")
    args = parser.parse_args(argv)
    cfg = GMTD3Config.load(args.config) if args.config else GMTD3Config()
    if args.seed is not None:
        cfg = dataclasses.replace(cfg, fast=dataclasses.replace(cfg.fast, seed=args.seed))
    evo = {k: v for k, v in {"population_size": args.population_size, "mmd": args.mmd,
                             "stable_mutation": args.stable_mutation}.items() if v is not None}
    if evo:
        cfg = dataclasses.replace(cfg, evo=dataclasses.replace(cfg.evo, **evo))
    if args.env_steps is not None:
        cfg = dataclasses.replace(cfg, env_steps=args.env_steps)
    if args.max_minutes is not None:
        cfg = dataclasses.replace(cfg, max_minutes=args.max_minutes)
    print(f"{cfg.algo}: seed {cfg.fast.seed}, {cfg.fast.n_worlds} worlds, population {cfg.population_size}, "
          f"budget {cfg.env_steps} env steps ({cfg.generation_steps} per generation)", flush=True)
    train(cfg, args.out, log=lambda s: print(s, flush=True), config_path=str(args.config) if args.config else None)
    print(f"wrote {args.out / 'pursuer.pt'} (best on validation, normaliser folded in) and {args.out / 'learner.pt'}")


if __name__ == "__main__":
    main()
