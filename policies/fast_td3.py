"""FastTD3 for the pursuit: one shared actor learned from scratch on many parallel worlds (not the paper's learner;
a recipe for learning on two CPU cores without a warm start).

The recipe (FastTD3, Seo, Sferrazza, Geng, Nauman, Yin & Abbeel 2025, "FastTD3: Simple, Fast, and Capable
Reinforcement Learning for Humanoid Control"; Parallel Q-Learning, Li et al. 2023), on TD3 (Fujimoto et al. 2018):
- many parallel worlds (`sim.env.BatchedPursuitEnv`, auto-reset) stepped together; every alive pursuer of every
  world is one stream of experience, all flown by ONE deterministic tanh actor (`policies.networks.Actor`, so the
  checkpoint flies in `swarm eval` and the bridge) on its own observation (`sim.observe`);
- exploration noise per world: Gaussian with a standard deviation drawn in [std_min, std_max] at each reset, so
  some worlds explore hard and some fly nearly the policy itself;
- n-step returns (`policies.nstep`, stored by `policies.nstep_replay`), cut at episode ends;
- a distributional (C51) twin critic (`policies.distributional`), the clipped double Q taken as the distribution
  of the target critic with the lower mean; target policy smoothing; delayed actor updates; soft target updates;
- large batches and several updates per collected step;
- running observation normalisation (`policies.normalize`) for actor and critic, folded into the saved actor;
- a curriculum over the enemy's speed ratio and strength (`policies.curriculum`) advanced by held-out capture;
  strength is the share of worlds against the weak direct enemy (`direct_shares`) and against the suite's
  planning and feinting attackers (`strong_shares`), drawn per world at each reset (`policies.training_enemies`).
Each evaluation also measures the critic against Monte-Carlo returns of the held-out episodes (mean |Q(s, a) - G|,
beside the error of the best constant guess, mean |G - mean G|), so "the critic learns" is a figure.

    python -m policies.fast_td3 --minutes 12 --seed 0 --out runs/fast-td3-0
    swarm eval --pursuers runs/fast-td3-0/pursuer.pt --evader scripted --speed-ratio 1.4 --episodes 100 --seed 1000

Measured here (one shared core, torch 1 thread, defaults, random start, scripted enemy): after 12 min the eval above
gives 48% [38.5, 57.7] (seed 0) and 50% [40.4, 59.6] (seed 1) captured at ratio 1.4, with the curriculum at 1.4 and
1.2; the held-out capture of successive snapshots swings by tens of points. |Q - G_MC| stays near the error of a
constant guess (a return depends on the whole team's future; a regression fitted on the returns does no better),
while the calibration slope rises toward 1. (Those runs were float32; bf16 became the default after 6-min runs on
the loaded two cores, seeds 0 / 1, same eval: float32 11% / 6%, bf16 33% / 15% captured, the learner 1.3x faster;
docs/notebook/2026-12-19-train-throughput.md. `swarm bench train` measures the throughput.)
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from sim.config import ScenarioConfig
from sim.env import BatchedPursuitEnv
from sim.evaluate import episode_worlds, wilson_interval
from sim.observe import ACTION_DIM, OBS_DIM
from sim.step import step
from sim.world import Outcome, World
from policies import checkpoint as ckpt
from policies.curriculum import Curriculum, Stage, ratio_ladder
from policies.distributional import DistributionalTwinCritic, clipped_double_target, cross_entropy
from policies.head import HeadAction, action_scale, actor_action
from policies.goals import goal_function, observe_with_goals
from policies.networks import Actor, init_module_
from policies.normalize import RunningNormalizer, fold_into_actor
from policies.nstep_replay import NStepReplay
from policies.run_folder import documented as _h, open_run_folder
from policies.training_enemies import KIND_NAMES, TrainingEnemies, draw_kinds, heldout_kinds


SATURATED_Z = float(np.arctanh(0.99))     # |tanh z| > 0.99: the actor sits on its bound


@dataclass(frozen=True)
class FastTD3Config:
    minutes: float = _h(12.0, "wall-clock training budget (min)")
    seed: int = _h(0, "root seed (worlds, noise, replay sampling, initial weights)")
    n_worlds: int = _h(256, "parallel worlds stepped together")
    gamma: float = _h(0.99, "discount per 0.5 s step")
    n_step: int = _h(8, "steps summed in each return target before bootstrapping")
    reward_scale: float = _h(0.1, "the critic learns Q of reward x this (terminal +-50 becomes +-5)")
    v_min: float = _h(-25.0, "lowest atom of the critic's support (scaled return)")
    v_max: float = _h(15.0, "highest atom of the critic's support (scaled return)")
    n_atoms: int = _h(51, "atoms of the categorical critic")
    critic_hidden: tuple = _h((128, 128), "hidden widths of each critic (256-wide ran at half the updates/s)")
    central_critic: bool = _h(False, "the critic also sees the teammates' observations (training only)")
    lr_actor: float = _h(3e-4, "actor learning rate (AdamW)")
    lr_critic: float = _h(3e-4, "critic learning rate (AdamW)")
    weight_decay: float = _h(0.0, "AdamW weight decay of both networks")
    batch_size: int = _h(1024, "transitions per gradient step (on one core: more updates beat larger ones here)")
    actor_batch_size: int = _h(1024, "rows of each batch the actor step uses (its step cost as much as the "
                                     "critic's on the full batch)")
    updates_per_step: int = _h(2, "critic updates per env step of all worlds")
    policy_delay: int = _h(2, "critic updates per actor update")
    tau: float = _h(0.1, "soft target update rate")
    policy_noise: float = _h(0.2, "target policy smoothing noise std (tanh units)")
    noise_clip: float = _h(0.5, "target smoothing noise clip (tanh units)")
    std_min: float = _h(0.05, "least exploration noise std of a world (tanh units)")
    std_max: float = _h(0.5, "largest exploration noise std of a world (tanh units)")
    obs_goal: str = _h("ring", "what a pursuer's goal fields point at: 'ring', the paper's encirclement slot; "
                               "'corner', where the cornering pursuit sends it (policies.goals)")
    goal_reward_per_m: float = _h(0.0, "shaping: reward per metre a pursuer closes on its goal point in a step "
                                       "(the goal fields' point, obs_goal), potential-based (sim.env); 0: none")
    preact_penalty: float = _h(0.0, "adds this x mean |z|^2 of the actor's pre-tanh outputs z to its loss (keeps "
                                    "it off the tanh bounds, where its gradient vanishes; policies.td3.actor_loss)")
    actor_init_scale: float = _h(0.01, "std of the actor's last-layer weights at start (near-zero actions)")
    replay_capacity: int = _h(1_000_000, "stored n-step transitions")
    learning_starts: int = _h(20_000, "transitions stored before the first update")
    ratio_start: float = _h(1.0, "curriculum: first speed ratio")
    ratio_stop: float = _h(3.0, "curriculum: last speed ratio")
    ratio_step: float = _h(0.2, "curriculum: speed ratio step between stages")
    direct_shares: tuple = _h((), "curriculum: stages at ratio_start with this share of worlds against the weak "
                                  "straight-at-the-PA enemy, before the scripted enemy alone (e.g. 0.5)")
    strong_shares: tuple = _h((), "curriculum: after the scripted enemy alone at ratio_start, stages there with this "
                                  "share of worlds against the planning and feinting attackers (half each); every "
                                  "later ratio keeps the last share (e.g. 0.25,0.5)")
    promote_at: float = _h(0.6, "curriculum: held-out capture rate that moves to the next stage")
    patience: int = _h(1, "curriculum: evaluations in a row at or above promote_at")
    eval_every_s: float = _h(60.0, "wall-clock seconds between held-out evaluations")
    eval_episodes: int = _h(64, "held-out episodes per evaluation")
    eval_seed: int = _h(20_000, "seed of the held-out episodes (apart from training and the 1000-1999 test seeds)")
    bf16: bool = _h(True, "updates and the collecting actor under bfloat16 autocast (CPU AVX512-BF16 or AMX: "
                          "faster matrix products; slower on CPUs without them: --no-bf16)")
    torch_threads: int = _h(1, "torch intra-op threads (2 on the two shared cores ran 3-9x slower than 1)")
    fused_adam: bool = _h(True, "AdamW's fused CPU kernel (the same AdamW step in one pass over the "
                                     "parameters; about 7% faster updates)")
    enemy_thread: bool = _h(False, "plan the enemy's next actions in a background thread while the learner "
                                   "updates (numpy and torch release the GIL: the second core; same results)")

    @property
    def stages(self) -> tuple[Stage, ...]:
        return ratio_ladder(self.ratio_start, self.ratio_stop, self.ratio_step, tuple(self.direct_shares),
                            tuple(self.strong_shares))


# -- the learner ---------------------------------------------------------------------------------------------------

class FastTD3:
    """Actor, distributional twin critic, their targets, optimisers and the observation normaliser."""

    def __init__(self, cfg: FastTD3Config, n_pursuer_slots: int, generator: torch.Generator):
        self.cfg, self.generator = cfg, generator
        self.n_slots = n_pursuer_slots
        self.actor = Actor(OBS_DIM, ACTION_DIM, generator)
        with torch.no_grad():      # near-zero first actions: exploration noise decides what is tried first
            last = self.actor.net[-1]
            last.weight.normal_(0.0, cfg.actor_init_scale, generator=generator)
            last.bias.zero_()
        critic_obs = OBS_DIM * (n_pursuer_slots if cfg.central_critic else 1)
        self.critic = DistributionalTwinCritic(critic_obs, ACTION_DIM, tuple(cfg.critic_hidden), cfg.v_min,
                                               cfg.v_max, cfg.n_atoms)
        init_module_(self.critic, generator)     # from the run's seed, not torch's global generator
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = _adamw(self.actor.parameters(), cfg.lr_actor, cfg.weight_decay, cfg.fused_adam)
        self.critic_opt = _adamw(self.critic.parameters(), cfg.lr_critic, cfg.weight_decay, cfg.fused_adam)
        self.norm = RunningNormalizer(OBS_DIM)
        self.n_updates = 0

    @property
    def critic_obs_dim(self) -> int:
        return self.critic.q1[0].in_features - ACTION_DIM

    def normalise(self, obs: torch.Tensor) -> torch.Tensor:
        """Rows [..., k * OBS_DIM] (own observation first, teammates after): each block normalised alike."""
        shape = obs.shape
        return self.norm(obs.reshape(*shape[:-1], -1, OBS_DIM)).reshape(shape)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """[M, ACTION_DIM] deterministic tanh actions of raw pursuer observations [M, OBS_DIM]."""
        with torch.no_grad():
            return self.actor(self.norm(torch.from_numpy(obs))).numpy()

    def explore_act(self, obs: np.ndarray) -> np.ndarray:
        """`act` for collecting: under bfloat16 autocast when `cfg.bf16` (its rounding is far below the
        exploration noise); evaluation and checkpoints fly `act` in float32."""
        if not self.cfg.bf16:
            return self.act(obs)
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
            return self.actor(self.norm(torch.from_numpy(obs))).float().numpy()

    def soft_update(self, name: str) -> None:
        """Target of network `name` ("actor" or "critic") moves by tau toward it (one foreach lerp)."""
        target = list(getattr(self, name + "_target").parameters())
        with torch.no_grad():
            torch._foreach_lerp_(target, list(getattr(self, name).parameters()), self.cfg.tau)

    def q_values(self, critic_obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        """[M] min(Q1, Q2) (scaled return) of raw critic rows and tanh actions."""
        with torch.no_grad():
            q1, q2 = self.critic.values(self.normalise(torch.from_numpy(critic_obs)), torch.from_numpy(action))
            return torch.minimum(q1, q2).numpy()

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One critic step on a batch of n-step transitions; every `policy_delay` steps an actor step; targets
        move by tau."""
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.cfg.bf16):
            return self._update(batch)

    def _update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        cfg = self.cfg
        obs, boot = self.normalise(batch["obs"]), self.normalise(batch["boot_obs"])
        with torch.no_grad():
            noise = (torch.randn(batch["action"].shape, generator=self.generator) * cfg.policy_noise).clamp(
                -cfg.noise_clip, cfg.noise_clip)
            boot_action = (self.actor_target(boot[:, :OBS_DIM]) + noise).clamp(-1.0, 1.0)
            target = clipped_double_target(self.critic_target, boot, boot_action, batch["ret"], batch["discount"])
        logits1, logits2 = self.critic(obs, batch["action"])
        loss_q = cross_entropy(logits1, target) + cross_entropy(logits2, target)
        self.critic_opt.zero_grad(set_to_none=True)
        loss_q.backward()
        self.critic_opt.step()
        self.n_updates += 1
        metrics = {"losses/critic": float(loss_q.detach())}
        if self.n_updates % cfg.policy_delay == 0:
            self.critic.requires_grad_(False)
            rows = obs[:cfg.actor_batch_size]                 # (the batch's rows are drawn at random)
            z = self.actor.net(rows[:, :OBS_DIM])
            q1, q2 = self.critic.values(rows, torch.tanh(z))
            loss_pi = -torch.minimum(q1, q2).mean()
            if cfg.preact_penalty > 0:
                loss_pi = loss_pi + cfg.preact_penalty * (z.float() ** 2).sum(-1).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            loss_pi.backward()
            self.actor_opt.step()
            self.critic.requires_grad_(True)
            self.soft_update("actor")
            metrics["losses/actor"] = float(loss_pi.detach())
            metrics["actor/saturated"] = float((z.detach().abs() > SATURATED_Z).float().mean())
        self.soft_update("critic")
        return metrics

    def folded_actor(self) -> Actor:
        """The actor with the normaliser folded in: flies raw observations."""
        return fold_into_actor(self.actor, self.norm)


def _adamw(params, lr: float, weight_decay: float, fused: bool) -> torch.optim.AdamW:
    """AdamW; the fused CPU kernel (one pass over all parameters) when asked for and this torch has it."""
    params = list(params)
    if fused:
        try:
            return torch.optim.AdamW(params, lr=lr, weight_decay=weight_decay, fused=True)
        except (RuntimeError, TypeError, ValueError):
            pass
    return torch.optim.AdamW(params, lr=lr, weight_decay=weight_decay)


def critic_rows(obs: np.ndarray) -> np.ndarray:
    """[B, U, U * OBS_DIM] centralised critic rows from pursuer observations [B, U, OBS_DIM]: each pursuer's own
    observation first, then its teammates' in slot order after it (wrapping round), zeros for absent slots."""
    B, U, D = obs.shape
    order = (np.arange(U)[:, None] + np.arange(U)[None]) % U                           # [U, U]: row i -> i, i+1, ...
    return obs[:, order].reshape(B, U, U * D)


# -- acting in the worlds ------------------------------------------------------------------------------------------

@dataclass
class HeldOut:
    """One held-out evaluation: capture rate and the critic against Monte-Carlo returns."""

    episodes: int
    captured: int
    breached: int
    mc_abs_err: float        # mean |min(Q1, Q2)(s, a) - G_MC| over pursuer steps (scaled return units)
    mc_bias: float           # mean (Q - G_MC)
    mc_abs_dev: float        # mean |G_MC - mean G_MC|: the error of the best constant guess
    mc_explained: float      # 1 - mean (Q - G_MC)^2 / var G_MC (1: Q predicts every return, 0: no better than
                             # the mean, < 0: worse). A return depends on the whole team's future, so even a
                             # regression fitted on these returns from (obs, action) stays near 0 (measured)
    mc_slope: float          # cov(Q, G_MC) / var Q: 1 when Q is calibrated (G rises one for one with Q)
    mc_steps: int            # pursuer steps compared (those whose discounted tail the time limit did not cut)
    seconds: float
    by_enemy: dict = dataclasses.field(default_factory=dict)   # enemy kind name -> [captured, episodes]

    @property
    def capture_rate(self) -> float:
        return self.captured / max(self.episodes, 1)


def evaluate_heldout(learner: FastTD3, scenario: ScenarioConfig, stage: Stage, episodes: int, seed: int,
                     gamma: float, reward_scale: float) -> HeldOut:
    """Fly `episodes` held-out worlds (episode i of `seed` as in `sim.evaluate`) with the deterministic actor; the
    enemies split by `policies.training_enemies.heldout_kinds` (the first direct, then the attackers, then the
    scripted enemy). Returns capture (also per enemy kind) and critic-vs-MC figures.
    Finished worlds drop out of the batch (episodes last 100 to 600 steps)."""
    t0 = time.perf_counter()
    cfg = stage.scenario(scenario)
    world = episode_worlds(cfg, seed, 0, episodes)
    goal = learner.cfg.obs_goal
    obs = observe_with_goals(world, cfg, goal)
    U, T = cfg.n_pursuer_slots, cfg.max_steps
    kinds = heldout_kinds(episodes, stage.direct_share, stage.strong_share)
    enemies = TrainingEnemies()
    scale = action_scale(cfg)
    r = np.zeros((T, episodes, U))                 # scaled rewards, per step, world, pursuer slot
    e = np.zeros((T, episodes, U), bool)           # the pursuer's episode ended at this step
    v = np.zeros((T, episodes, U), bool)           # the pursuer acted at this step
    qv = np.zeros((T, episodes, U))                # min(Q1, Q2)(s, a) of what it flew
    outcome = np.zeros(episodes, np.int8)
    rows = np.arange(episodes)                     # worlds still running
    for t in range(T):
        own = obs[:, :U]
        B = len(rows)
        act = learner.act(own.reshape(-1, OBS_DIM)).reshape(B, U, ACTION_DIM)
        crit = critic_rows(own) if learner.cfg.central_critic else own
        qv[t, rows] = learner.q_values(crit.reshape(B * U, -1), act.reshape(-1, ACTION_DIM)).reshape(B, U)
        actions = np.zeros((B, U + 1, ACTION_DIM))
        actions[:, :U] = actor_action(act, scale).action
        actions[:, U] = enemies(world, cfg, kinds[rows])
        acting = world.alive[:, :U] & (world.outcome == Outcome.RUNNING)[:, None]
        world, result = step(world, actions, cfg)
        done = world.outcome != Outcome.RUNNING
        r[t, rows] = result.rewards[:, :U] * reward_scale
        e[t, rows] = acting & (result.lost[:, :U] | done[:, None])
        v[t, rows] = acting
        if done.any():
            outcome[rows[done]] = world.outcome[done]
            keep = np.flatnonzero(~done)
            rows, world = rows[keep], world.index(keep)
            if not len(rows):
                break
            result_geom = None
        else:
            result_geom = result.geometry
        obs = observe_with_goals(world, cfg, goal, result_geom)
    T_run = t + 1
    r, e, v, qv = r[:T_run], e[:T_run], v[:T_run], qv[:T_run]
    g = np.zeros_like(r)
    to_end = np.zeros(r.shape, np.int64)        # steps from t to the stream's episode end
    running, steps = np.zeros(r.shape[1:]), np.zeros(r.shape[1:], np.int64)
    for t in range(T_run - 1, -1, -1):
        running = r[t] + gamma * running * ~e[t]
        steps = np.where(e[t], 0, steps + 1)
        g[t], to_end[t] = running, steps
    # steps whose discounted tail the time limit cut (gamma^k >= 5% of the weight) are left out
    horizon = int(math.ceil(math.log(0.05) / math.log(gamma)))
    timed_out = (outcome == Outcome.TIMEOUT)[None, :, None]
    keep = v & ~(timed_out & (to_end < horizon))
    err = qv[keep] - g[keep]
    nan = float("nan")
    by_enemy = {KIND_NAMES[int(k)]: [int((outcome[kinds == k] == Outcome.CAPTURED).sum()), int((kinds == k).sum())]
                for k in np.unique(kinds)}
    if not keep.any():
        return HeldOut(episodes, int((outcome == Outcome.CAPTURED).sum()), int((outcome == Outcome.BREACHED).sum()),
                       nan, nan, nan, nan, nan, 0, time.perf_counter() - t0, by_enemy)
    dev = g[keep] - g[keep].mean()
    q_dev = qv[keep] - qv[keep].mean()
    return HeldOut(episodes, int((outcome == Outcome.CAPTURED).sum()), int((outcome == Outcome.BREACHED).sum()),
                   float(np.abs(err).mean()), float(err.mean()), float(np.abs(dev).mean()),
                   float(1.0 - (err ** 2).mean() / max((dev ** 2).mean(), 1e-12)),
                   float((q_dev * dev).mean() / max((q_dev ** 2).mean(), 1e-12)), int(keep.sum()),
                   time.perf_counter() - t0, by_enemy)


# -- the training run ----------------------------------------------------------------------------------------------

class Run:
    """The batched worlds, per-world exploration and enemy draws, the replay, the learner and the curriculum."""

    def __init__(self, cfg: FastTD3Config, scenario: ScenarioConfig | None = None):
        self.cfg = cfg
        self.base_scenario = scenario or ScenarioConfig()
        kids = np.random.SeedSequence(cfg.seed).spawn(4)
        self.rng_noise, self.rng_replay, self.rng_enemy = (np.random.default_rng(k) for k in kids[:3])
        self.generator = torch.Generator().manual_seed(int(kids[3].generate_state(1, np.uint64)[0] >> 1))
        self.curriculum = Curriculum(cfg.stages, cfg.promote_at, cfg.patience)
        self.env = BatchedPursuitEnv(self.scenario, cfg.n_worlds, seed=np.random.SeedSequence([cfg.seed, 1]),
                                     pursuer_goals=goal_function(cfg.obs_goal),
                                     goal_reward_per_m=cfg.goal_reward_per_m)
        self.U = self.scenario.n_pursuer_slots
        self.learner = FastTD3(cfg, self.U, self.generator)
        self.replay = NStepReplay(cfg.replay_capacity, self.learner.critic_obs_dim, ACTION_DIM, cfg.n_step,
                                  cfg.gamma)
        self.obs = self.env.reset()
        self.sigma = self._draw_sigma(cfg.n_worlds)
        self.enemies = TrainingEnemies()
        self.enemy_kind = self._draw_enemies(cfg.n_worlds)          # [B] each world's enemy (training_enemies)
        self.scale = action_scale(self.scenario)
        self.env_steps = self.world_steps = self.samples = 0
        self.episodes = self.captures = 0
        # enemy_thread: the enemy's actions of the next step, planned in the background after each collect
        self._enemy_pool = ThreadPoolExecutor(1, thread_name_prefix="enemy") if cfg.enemy_thread else None
        self._next_enemy: tuple | None = None
        # seconds spent: sim = the worlds' own step (BatchedPursuitEnv.step), enemy = its policy, act = the actor
        # and exploration noise, store = the replay, learn = sampling and updates, eval = held-out evaluations
        # (with enemy_thread, enemy is only the wait for the background plan)
        self.timers = {"sim": 0.0, "enemy": 0.0, "act": 0.0, "store": 0.0, "learn": 0.0, "eval": 0.0}

    @property
    def scenario(self) -> ScenarioConfig:
        return self.curriculum.stage.scenario(self.base_scenario)

    def _draw_sigma(self, k: int) -> np.ndarray:
        return self.rng_noise.uniform(self.cfg.std_min, self.cfg.std_max, k)

    def _draw_enemies(self, k: int) -> np.ndarray:
        stage = self.curriculum.stage
        return draw_kinds(self.rng_enemy, k, stage.direct_share, stage.strong_share)

    def collect(self) -> None:
        """One env step of every world with the exploring actor; its n-step transitions into the replay."""
        U, B = self.U, self.cfg.n_worlds
        t0 = time.perf_counter()
        own = self.obs[:, :U]                                                            # [B, U, OBS_DIM]
        alive = self.env.world.alive[:, :U]
        flown = own[alive]                                   # the actor flies alive pursuers only (the others'
        self.learner.norm.update(flown)                      # actions are not stored and move nothing)
        act = np.zeros((B, U, ACTION_DIM), np.float32)
        act[alive] = self.learner.explore_act(flown)
        noise = self.rng_noise.standard_normal(act.shape, np.float32) * self.sigma[:, None, None].astype(np.float32)
        self.step_worlds(own, actor_action(act, self.scale, noise=noise), t0, time.perf_counter())

    def step_worlds(self, own: np.ndarray, head: HeadAction, t0: float, t1: float, cut: bool = False) -> dict:
        """Step every world with the pursuers' actions `head` (`policies.head.actor_action` of their actors'
        [B, U, ACTION_DIM] outputs, flown from `own`, their observations) and the enemy's; store the n-step
        transitions (with the tanh actions). `cut`: every episode in flight ends here as a truncation (a
        generation's end). t0 / t1: when acting began and ended (timers). Returns the env's info, with "rewards"."""
        cfg, U, B = self.cfg, self.U, self.cfg.n_worlds
        act = head.tanh
        actions = np.zeros((B, U + 1, ACTION_DIM))
        actions[:, :U] = head.action
        actions[:, U] = self._enemy_now()
        t_enemy = time.perf_counter()
        nxt, rew, term, trunc, info = self.env.step(actions)
        t2 = time.perf_counter()
        done = info["done"]
        boot = nxt.copy()
        if done.any():
            boot[done] = info["final_obs"][done]
            self.episodes += int(done.sum())
            self.captures += int((info["final_outcome"][done] == Outcome.CAPTURED).sum())
            self.sigma[done] = self._draw_sigma(int(done.sum()))
            self.enemy_kind[done] = self._draw_enemies(int(done.sum()))
        acting = info["acting"][:, :U]
        truncated = acting & ~term[:, :U] if cut else trunc[:, None] & acting
        rows_now = critic_rows(own) if cfg.central_critic else own
        rows_boot = critic_rows(boot[:, :U]) if cfg.central_critic else boot[:, :U]
        flat = lambda x: x.reshape(B * U, *x.shape[2:])
        self.replay.add_step(flat(rows_now), flat(act), flat(rew[:, :U] * cfg.reward_scale), flat(term[:, :U]),
                             flat(truncated), flat(rows_boot), flat(acting))
        self.obs = nxt
        self.env_steps += 1
        self.world_steps += B
        if self._enemy_pool is not None:
            world, scen, kinds = self.env.world, self.env.cfg, self.enemy_kind.copy()
            self._next_enemy = (world, scen, kinds, self._enemy_pool.submit(self.enemies, world, scen, kinds))
        t3 = time.perf_counter()
        self.timers["act"] += t1 - t0
        self.timers["enemy"] += t_enemy - t1
        self.timers["sim"] += t2 - t_enemy
        self.timers["store"] += t3 - t2
        info["rewards"] = rew
        return info

    def _enemy_now(self) -> np.ndarray:
        """[B, 2] the enemy's actions in the current worlds: the background plan when it was made for exactly these
        worlds, scenario and enemy draws (a curriculum promotion or a reset in between makes it stale)."""
        pending, self._next_enemy = self._next_enemy, None
        if pending is not None:
            world, scen, kinds, future = pending
            out = future.result()
            if world is self.env.world and scen is self.env.cfg and np.array_equal(kinds, self.enemy_kind):
                return out
        return self.enemies(self.env.world, self.env.cfg, self.enemy_kind)

    def learn(self) -> dict[str, float]:
        cfg = self.cfg
        if len(self.replay) < max(cfg.learning_starts, cfg.batch_size):
            return {}
        t0 = time.perf_counter()
        metrics: dict[str, float] = {}
        for _ in range(cfg.updates_per_step):
            metrics.update(self.learner.update(self.replay.sample(self.rng_replay, cfg.batch_size)))
        self.samples += cfg.updates_per_step * cfg.batch_size
        self.timers["learn"] += time.perf_counter() - t0
        return metrics

    def evaluate(self) -> HeldOut:
        t0 = time.perf_counter()
        cfg = self.cfg
        held = evaluate_heldout(self.learner, self.base_scenario, self.curriculum.stage, cfg.eval_episodes,
                                cfg.eval_seed, cfg.gamma, cfg.reward_scale)
        self.timers["eval"] += time.perf_counter() - t0
        return held

    def advance_curriculum(self, capture_rate: float) -> bool:
        """Record a held-out rate; on promotion the env flies the new stage (worlds in flight carry on)."""
        if not self.curriculum.record(capture_rate):
            return False
        self.env.cfg = self.scenario
        self.enemy_kind = self._draw_enemies(self.cfg.n_worlds)
        return True


def train(cfg: FastTD3Config, out: Path, log: Callable[[str], None] = print,
          scenario: ScenarioConfig | None = None) -> dict:
    """Train for `cfg.minutes`, evaluating every `eval_every_s`; writes metrics.jsonl, pursuer.pt (the folded actor,
    a plain `Actor` checkpoint), learner.pt (actor, critic, normaliser). Returns the last record."""
    torch.set_num_threads(cfg.torch_threads)
    out, metrics_path = open_run_folder(out, dataclasses.asdict(cfg))
    run = Run(cfg, scenario)
    start = time.perf_counter()
    budget_s = cfg.minutes * 60.0
    next_eval = cfg.eval_every_s
    interval: dict[str, list[float]] = {}
    record: dict = {}
    while True:
        run.collect()
        for k, v in run.learn().items():
            interval.setdefault(k, []).append(v)
        elapsed = time.perf_counter() - start
        if elapsed < next_eval and elapsed < budget_s:
            continue
        record = _record(run, run.evaluate(), interval, time.perf_counter() - start)
        interval = {}
        record["curriculum/promoted"] = run.advance_curriculum(record["eval/capture_rate"])
        with open(metrics_path, "a") as f:
            f.write(json.dumps(record) + "\n")
        log(_progress_line(record))
        next_eval = (time.perf_counter() - start) + cfg.eval_every_s
        if time.perf_counter() - start >= budget_s:
            break
    save(run, out, record)
    return record


def _record(run: Run, held: HeldOut, interval: dict[str, list[float]], wall_s: float) -> dict:
    stage = run.curriculum.stage
    lo, hi = wilson_interval(held.captured, held.episodes)
    learn_s = max(run.timers["learn"], 1e-9)
    rec = {"time/wall_s": wall_s, "env_steps": run.env_steps, "world_steps": run.world_steps,
           "transitions": run.replay.size, "updates": run.learner.n_updates, "train/episodes": run.episodes,
           "train/capture_rate": run.captures / max(run.episodes, 1),
           "stage/speed_ratio": stage.speed_ratio, "stage/direct_share": stage.direct_share,
           "stage/strong_share": stage.strong_share, "stage/index": run.curriculum.index,
           "eval/episodes": held.episodes, "eval/by_enemy": held.by_enemy, "eval/capture_rate": held.capture_rate,
           "eval/capture_ci95": [lo, hi],
           "eval/breach_rate": held.breached / max(held.episodes, 1),
           "critic/mc_abs_err": held.mc_abs_err, "critic/mc_bias": held.mc_bias,
           "critic/mc_abs_dev": held.mc_abs_dev, "critic/mc_explained": held.mc_explained,
           "critic/mc_slope": held.mc_slope,
           "critic/mc_steps": held.mc_steps,
           "speed/world_steps_per_s": run.world_steps / max(wall_s, 1e-9),
           "speed/sim_world_steps_per_s": run.world_steps / max(run.timers["sim"], 1e-9),
           "speed/samples_per_s": run.samples / max(wall_s, 1e-9),
           "speed/learner_samples_per_s": run.samples / learn_s}
    rec.update({f"time/{k}_s": v for k, v in run.timers.items()})
    rec.update({k: float(np.mean(v)) for k, v in interval.items()})
    run.episodes = run.captures = 0      # the training capture rate is per interval
    return rec


def _progress_line(r: dict) -> str:
    lo, hi = r["eval/capture_ci95"]
    return (f"[{r['time/wall_s']:6.0f} s] ratio {r['stage/speed_ratio']:.1f} (direct {r['stage/direct_share']:.0%},"
            f" attackers {r['stage/strong_share']:.0%})"
            f" | held-out capture {r['eval/capture_rate']:.0%} [{lo:.0%}, {hi:.0%}] of {r['eval/episodes']}"
            f" | train capture {r['train/capture_rate']:.0%} of {r['train/episodes']}"
            f" | critic |Q-G| {r['critic/mc_abs_err']:.2f}"
            f" (const {r['critic/mc_abs_dev']:.2f}, bias {r['critic/mc_bias']:+.2f},"
            f" R2 {r['critic/mc_explained']:+.2f}, slope {r['critic/mc_slope']:.2f})"
            f" | loss q {r.get('losses/critic', float('nan')):.3f} pi {r.get('losses/actor', float('nan')):+.2f}"
            f" | {r['speed/world_steps_per_s']:.0f} world-steps/s, {r['speed/samples_per_s']:.0f} samples/s"
            f" | {r['updates']} updates" + (" | promoted" if r["curriculum/promoted"] else ""))


def save(run: Run, out: Path, record: dict) -> None:
    """pursuer.pt: the actor with the normaliser folded into its first layer (a plain Actor checkpoint that
    `swarm eval` loads); learner.pt: the unfolded actor, the critic and the normaliser statistics."""
    cfg = run.cfg
    meta = {"algo": "fast-td3", "seed": cfg.seed, "updates": run.learner.n_updates, "world_steps": run.world_steps,
            "curriculum_stage": dataclasses.asdict(run.curriculum.stage), "last_eval": record,
            "normalizer": {"count": run.learner.norm.count, "mean": run.learner.norm.mean.tolist(),
                           "scale": run.learner.norm.scale.tolist()}, "folded_normalizer": True}
    ckpt.save(out / "pursuer.pt", ckpt.actor_payload(run.learner.folded_actor(), "pursuer", run.scenario, meta,
                                                     obs_goal=cfg.obs_goal))
    ckpt.save(out / "learner.pt", {"kind": "fast_td3_learner", "config": dataclasses.asdict(cfg),
                                   "actor": run.learner.actor.state_dict(), "critic": run.learner.critic.state_dict(),
                                   "normalizer": run.learner.norm.state_dict(),
                                   "curriculum": run.curriculum.state_dict()})


# -- command line --------------------------------------------------------------------------------------------------

def parse_args(argv: list[str] | None = None) -> tuple[FastTD3Config, Path]:
    parser = argparse.ArgumentParser(prog="python -m policies.fast_td3", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--out", type=Path, default=None, help="run folder (default runs/fast-td3-SEED)")
    for f in dataclasses.fields(FastTD3Config):
        flag = "--" + f.name.replace("_", "-")
        if isinstance(f.default, bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default, help=f.metadata["doc"])
        elif isinstance(f.default, tuple):
            parser.add_argument(flag, type=lambda s: tuple(float(x) for x in s.split(",") if x), default=f.default,
                                help=f.metadata["doc"] + " (comma-separated)")
        else:
            parser.add_argument(flag, type=type(f.default), default=f.default, help=f.metadata["doc"])
    args = vars(parser.parse_args(argv))
    out = args.pop("out")
    if "critic_hidden" in args:
        args["critic_hidden"] = tuple(int(x) for x in args["critic_hidden"])
    cfg = FastTD3Config(**args)
    return cfg, out or Path(f"runs/fast-td3-{cfg.seed}")


def main(argv: list[str] | None = None) -> None:
    cfg, out = parse_args(argv)
    train(cfg, out)
    print(f"wrote {out / 'pursuer.pt'} (normaliser folded into the actor) and {out / 'learner.pt'}")


if __name__ == "__main__":
    main()
