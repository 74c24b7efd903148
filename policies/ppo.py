"""IPPO for the pursuit: independent PPO with one Gaussian actor shared by every pursuer (not the paper's learner: a
baseline, the on-policy method a practitioner tries first, to compare with TD3 / GA-TD3 / GM-TD3 at equal budget).

The recipe (PPO, Schulman, Wolski, Dhariwal, Radford & Klimov 2017; GAE, Schulman et al. 2016; IPPO, de Witt et al.
2020, "Is Independent Learning All You Need in the StarCraft Multi-Agent Challenge?"):
- many parallel worlds (`sim.env.BatchedPursuitEnv`, auto-reset) against the scripted enemy
  (`policies.scripted.evader`; with `attacker_share`, that share of the worlds against the suite's planning and
  feinting attackers instead, drawn per world at each reset), the project's rewards (the scenario's weights), no
  curriculum; every alive pursuer of every world is one stream of experience; dead or absent pursuers add no
  samples;
- ONE actor for all pursuers, the project's `policies.networks.Actor` (TD3's layers): its tanh output is the mean
  of a Gaussian with a learned state-independent log-std. The sample (unclipped) is what the log-probability is
  of; `policies.head.actor_action` clips it to [-1, 1] and scales it, as everywhere else. The checkpoint flies the
  mean (deterministic), so `swarm eval --pursuers runs/.../pursuer.pt` and the bridge fly it like any actor;
- a value network V(own observation) (independent critics, shared weights);
- GAE(lambda) per pursuer stream (`gae`): an episode that ends by capture, breach or the pursuer's loss is
  terminal (no bootstrap); one cut by the time limit bootstraps from V of its final observation; the rollout's
  last step bootstraps from V of the next observation;
- per iteration: `rollout_steps` env steps of all worlds, then `epochs` passes of shuffled minibatches over the
  batch: clipped surrogate (`clipped_surrogate`), value loss, entropy bonus, one Adam, gradient-norm clipping;
  advantages normalised over the batch;
- running observation normalisation (`policies.normalize`) updated each step with the observations flown, as the
  FastTD3 core does; the normalised observations are stored, so the ratio compares the same inputs; the saved
  actor has the normaliser folded into its first layer.
The budget is env steps of all worlds (`env_steps`, rounded up to whole iterations): same config, seed and CPU
kind give the same actor bit for bit. `max_minutes` is an extra wall-clock cap (a run it stops is not
reproducible, and its checkpoint says so).

    swarm train --config policies/pretrained/ippo.toml --out runs/ippo
    swarm eval --pursuers runs/ippo/pursuer.pt --evader scripted --speed-ratio 1.4 --episodes 300 --seed 1000

Measured (2026-12-20, shared 2-core machine, torch 1 thread; docs/RESULTS.md, "Learning from scratch"): the
committed budget (24,576 env steps, 3.1 M world steps) ran in 16 min at about 3,300 world steps/s; held out
(`swarm eval ... --episodes 200 --seed 1000`) it captures 43.0% [36.3, 49.9] of the scripted enemy at ratio 1.4
(losing 2.8 pursuers per episode), 2.5% at ratio 2, and 18.0% of the planning enemy at 1.4.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from logs.metadata import git_commit
from sim.config import ScenarioConfig
from sim.env import BatchedPursuitEnv
from sim.evaluate import evaluate
from sim.observe import ACTION_DIM, OBS_DIM
from sim.world import Outcome
from policies import checkpoint as ckpt
from policies import scripted
from policies.goals import goal_function
from policies.head import action_scale, actor_action
from policies.networks import Actor, init_module_
from policies.normalize import RunningNormalizer, fold_into_actor
from policies.run_folder import documented as _h, open_run_folder
from policies.training_enemies import TrainingEnemies, draw_kinds

LOG_2PI = math.log(2.0 * math.pi)
# a checkpoint's git_commit is marked dirty if these have uncommitted changes
SOURCES = ("policies/ppo.py", "policies/goals.py", "policies/cornering.py", "sim")


@dataclass(frozen=True)
class PPOConfig:
    """Every field is a choice of this baseline, not in the paper (the paper trains GM-TD3 only)."""

    seed: int = _h(0, "root seed (worlds, action noise, minibatch order, initial weights)")
    env_steps: int = _h(4096, "budget: env steps of all worlds (rounded up to whole iterations)")
    max_minutes: float = _h(0.0, "extra wall-clock cap (min); 0: none. A run it stops is not reproducible")
    n_worlds: int = _h(128, "parallel worlds stepped together (auto-reset)")
    rollout_steps: int = _h(64, "env steps of all worlds per iteration (32 s of flight at dt 0.5 s)")
    speed_ratio: float = _h(0.0, "enemy/pursuer speed ratio of the training worlds; 0: the scenario's own")
    attacker_share: float = _h(0.0, "share of the worlds flown against the suite's planning and feinting attackers "
                                    "(half each, drawn per world at each reset, policies.training_enemies); the "
                                    "rest against the scripted enemy")
    obs_goal: str = _h("ring", "what a pursuer's goal fields point at: 'ring', the paper's encirclement slot; "
                               "'corner', where the cornering pursuit sends it (policies.goals)")
    goal_reward_per_m: float = _h(0.0, "shaping: reward per metre a pursuer closes on its goal point in a step "
                                       "(the goal fields' point, obs_goal), potential-based (sim.env); 0: none")
    gamma: float = _h(0.99, "discount per 0.5 s step")
    gae_lambda: float = _h(0.95, "GAE lambda (1: Monte-Carlo advantages, 0: one-step TD)")
    reward_scale: float = _h(0.1, "the value net learns returns of reward x this (terminal +-50 becomes +-5)")
    clip: float = _h(0.2, "PPO ratio clip epsilon")
    epochs: int = _h(4, "passes over each iteration's batch")
    minibatch_size: int = _h(4096, "pursuer steps per gradient step")
    lr: float = _h(3e-4, "Adam learning rate (actor, log-std and value net together)")
    vf_coef: float = _h(0.5, "weight of the value loss 0.5 (V - G)^2 (scaled return units)")
    ent_coef: float = _h(0.0, "weight of the entropy bonus (nats per pursuer step)")
    max_grad_norm: float = _h(0.5, "global gradient-norm clip")
    log_std_init: float = _h(-0.5, "initial log-std of the Gaussian, tanh units (-0.5: std 0.61)")
    actor_init_scale: float = _h(0.01, "std of the actor's last-layer weights at start (near-zero means)")
    value_hidden: tuple = _h((128, 128), "hidden widths of the value network")
    torch_threads: int = _h(1, "torch intra-op threads (1 on the two shared cores, as the FastTD3 core)")
    final_eval_episodes: int = _h(64, "held-out episodes flown by the saved actor at the end (0: none)")
    final_eval_ratio: float = _h(1.4, "speed ratio of those episodes")
    final_eval_seed: int = _h(30_000, "their seed (apart from the 1000-1999 test seeds)")

    def __post_init__(self):
        for name in ("env_steps", "n_worlds", "rollout_steps", "epochs", "minibatch_size", "torch_threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"[ppo] {name} must be at least 1, not {getattr(self, name)}")
        if not (0.0 <= self.gamma <= 1.0 and 0.0 <= self.gae_lambda <= 1.0):
            raise ValueError("[ppo] gamma and gae_lambda must lie in [0, 1]")
        if self.clip <= 0.0:
            raise ValueError(f"[ppo] clip must be positive, not {self.clip}")
        if not 0.0 <= self.attacker_share <= 1.0:
            raise ValueError(f"[ppo] attacker_share must lie in [0, 1], not {self.attacker_share}")

    @property
    def iterations(self) -> int:
        return -(-self.env_steps // self.rollout_steps)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict, where: str = "config") -> "PPOConfig":
        known = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown}; known: {sorted(known)}")
        out = {}
        for name, value in data.items():
            default = known[name].default
            if isinstance(default, tuple):
                out[name] = tuple(int(x) for x in value)
            elif isinstance(default, bool) or not isinstance(default, (int, float)):
                out[name] = value
            elif isinstance(default, int) and not (isinstance(value, int) and not isinstance(value, bool)):
                raise ValueError(f"{where}: {name} must be an integer, not {value!r}")
            else:
                out[name] = type(default)(value)
        return cls(**out)

    @classmethod
    def load(cls, path: str | Path) -> "PPOConfig":
        path = Path(path)
        data = tomllib.loads(path.read_text())
        unknown = set(data) - {"ppo"}
        if unknown:
            raise ValueError(f"{path}: unknown table(s) {sorted(unknown)}; known: ppo")
        return cls.from_dict(data.get("ppo", {}), where=f"{path} [ppo]")


# -- the pieces ----------------------------------------------------------------------------------------------------

def gae(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray, terminated: np.ndarray,
        ended: np.ndarray, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and returns [T, N] of N streams over T steps (GAE(lambda)).

    rewards, values: r_t and V(s_t); next_values: V of the state after step t (for a step the time limit cut, V of
    that episode's final observation); terminated: the stream's episode ended at t with no future (no bootstrap);
    ended: the episode ended at t for any reason (terminated or truncated: the next row is another episode, so the
    advantage does not carry over). Steps that are not the stream's (invalid) must be marked ended."""
    T = rewards.shape[0]
    adv = np.zeros(rewards.shape, np.float64)
    carry = np.zeros(rewards.shape[1:], np.float64)
    for t in range(T - 1, -1, -1):
        delta = rewards[t] + gamma * next_values[t] * ~terminated[t] - values[t]
        carry = delta + gamma * lam * carry * ~ended[t]
        adv[t] = carry
    return adv, adv + values


def clipped_surrogate(ratio: torch.Tensor, adv: torch.Tensor, clip: float) -> torch.Tensor:
    """PPO's loss -mean(min(ratio A, clip(ratio, 1 - eps, 1 + eps) A))."""
    return -torch.minimum(ratio * adv, ratio.clamp(1.0 - clip, 1.0 + clip) * adv).mean()


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """[...] log N(x; mean, diag exp(log_std)^2), summed over the last axis."""
    z = (x - mean) * torch.exp(-log_std)
    return (-0.5 * z * z - log_std - 0.5 * LOG_2PI).sum(-1)


def gaussian_entropy(log_std: torch.Tensor) -> torch.Tensor:
    return (log_std + 0.5 * (LOG_2PI + 1.0)).sum()


class PPOLearner:
    """The shared actor (mean), its log-std, the value network, one Adam and the observation normaliser."""

    def __init__(self, cfg: PPOConfig, generator: torch.Generator):
        self.cfg, self.generator = cfg, generator
        self.actor = Actor(OBS_DIM, ACTION_DIM, generator)
        with torch.no_grad():       # near-zero first means: the Gaussian decides what is tried first
            self.actor.net[-1].weight.normal_(0.0, cfg.actor_init_scale, generator=generator)
            self.actor.net[-1].bias.zero_()
        self.log_std = nn.Parameter(torch.full((ACTION_DIM,), float(cfg.log_std_init)))
        layers: list[nn.Module] = []
        last = OBS_DIM
        for width in cfg.value_hidden:
            layers += [nn.Linear(last, width), nn.Tanh()]
            last = width
        self.value = nn.Sequential(*layers, nn.Linear(last, 1))
        init_module_(self.value, generator)
        self.params = [*self.actor.parameters(), self.log_std, *self.value.parameters()]
        self.opt = torch.optim.Adam(self.params, lr=cfg.lr)
        self.norm = RunningNormalizer(OBS_DIM)
        self.n_updates = 0

    def v(self, x: torch.Tensor) -> torch.Tensor:
        return self.value(x).squeeze(-1)

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """`epochs` passes of shuffled minibatches over a batch of normalised observations, unclipped samples,
        their old log-probs, advantages and returns."""
        cfg = self.cfg
        n = batch["obs"].shape[0]
        adv = batch["adv"]
        adv = (adv - adv.mean()) / (adv.std() + 1e-8) if n > 1 else adv - adv.mean()
        sums = {"losses/policy": 0.0, "losses/value": 0.0, "losses/entropy": 0.0, "ppo/approx_kl": 0.0,
                "ppo/clip_fraction": 0.0, "ppo/grad_norm": 0.0}
        steps = 0
        for _ in range(cfg.epochs):
            perm = torch.randperm(n, generator=self.generator)
            for lo in range(0, n, cfg.minibatch_size):
                idx = perm[lo:lo + cfg.minibatch_size]
                obs = batch["obs"][idx]
                logp = gaussian_log_prob(batch["sample"][idx], self.actor(obs), self.log_std)
                log_ratio = logp - batch["logp"][idx]
                ratio = torch.exp(log_ratio)
                loss_pi = clipped_surrogate(ratio, adv[idx], cfg.clip)
                loss_v = 0.5 * ((self.v(obs) - batch["ret"][idx]) ** 2).mean()
                entropy = gaussian_entropy(self.log_std)
                loss = loss_pi + cfg.vf_coef * loss_v - cfg.ent_coef * entropy
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = nn.utils.clip_grad_norm_(self.params, cfg.max_grad_norm)
                self.opt.step()
                self.n_updates += 1
                steps += 1
                with torch.no_grad():
                    sums["losses/policy"] += float(loss_pi)
                    sums["losses/value"] += float(loss_v)
                    sums["losses/entropy"] += float(entropy)
                    sums["ppo/approx_kl"] += float(((ratio - 1.0) - log_ratio).mean())
                    sums["ppo/clip_fraction"] += float(((ratio - 1.0).abs() > cfg.clip).float().mean())
                    sums["ppo/grad_norm"] += float(grad_norm)
        out = {k: v / max(steps, 1) for k, v in sums.items()}
        out["ppo/std"] = float(self.log_std.detach().exp().mean())
        return out

    def folded_actor(self) -> Actor:
        """The mean actor with the normaliser folded in: flies raw observations deterministically."""
        return fold_into_actor(self.actor, self.norm).requires_grad_(False)


# -- the run -------------------------------------------------------------------------------------------------------

class Run:
    """The batched worlds, the learner, the rollout buffer of one iteration and the training statistics."""

    def __init__(self, cfg: PPOConfig, scenario: ScenarioConfig | None = None):
        self.cfg = cfg
        base = scenario or ScenarioConfig()
        self.scenario = base.replace(speed_ratio=cfg.speed_ratio) if cfg.speed_ratio else base
        kids = np.random.SeedSequence(cfg.seed).spawn(2)
        self.generator = torch.Generator().manual_seed(int(kids[0].generate_state(1, np.uint64)[0] >> 1))
        self.learner = PPOLearner(cfg, self.generator)
        self.env = BatchedPursuitEnv(self.scenario, cfg.n_worlds, seed=np.random.SeedSequence([cfg.seed, 1]),
                                     pursuer_goals=goal_function(cfg.obs_goal),
                                     goal_reward_per_m=cfg.goal_reward_per_m)
        self.U = self.scenario.n_pursuer_slots
        self.scale = action_scale(self.scenario)
        self.obs = self.env.reset()
        self.env_steps = self.world_steps = self.samples = 0
        self._reset_stats()
        self._ep_return = np.zeros((cfg.n_worlds, self.U))
        self._ep_lost = np.zeros(cfg.n_worlds)
        self._ep_team = np.zeros((cfg.n_worlds, self.U), bool)
        self.timers = {"sim": 0.0, "enemy": 0.0, "act": 0.0, "learn": 0.0, "eval": 0.0}
        # each world's enemy, redrawn at its resets; a stream of its own, so attacker_share = 0 draws nothing and
        # flies exactly what it flew before the attackers existed
        self.rng_enemy = np.random.default_rng(np.random.SeedSequence([cfg.seed, 3]))
        self.enemies = TrainingEnemies() if cfg.attacker_share else None
        self.enemy_kind = self._draw_enemies(cfg.n_worlds)

    def _draw_enemies(self, k: int) -> np.ndarray | None:
        return draw_kinds(self.rng_enemy, k, 0.0, self.cfg.attacker_share) if self.enemies is not None else None

    def _enemy_actions(self) -> np.ndarray:
        """[B, ACTION_DIM] each world's enemy action (physical units)."""
        world, scen = self.env.world.read_only(), self.env.cfg
        if self.enemies is None:
            return scripted.evader(world, scen)[:, -1]
        return self.enemies(world, scen, self.enemy_kind)

    def _reset_stats(self) -> None:
        self.episodes = self.captures = self.breaches = 0
        self.returns: list[float] = []
        self.lost: list[float] = []

    def _values(self, x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.learner.v(torch.from_numpy(x)).numpy()

    def rollout(self) -> dict[str, torch.Tensor]:
        """`rollout_steps` env steps of every world with the sampling actor; the iteration's batch (valid pursuer
        steps only) with GAE advantages."""
        cfg, U, B, T = self.cfg, self.U, self.cfg.n_worlds, self.cfg.rollout_steps
        lrn = self.learner
        obs_n = np.zeros((T, B, U, OBS_DIM), np.float32)
        sample = np.zeros((T, B, U, ACTION_DIM), np.float32)
        logp = np.zeros((T, B, U), np.float32)
        values = np.zeros((T + 1, B, U))
        rewards = np.zeros((T, B, U))
        valid = np.zeros((T, B, U), bool)
        term = np.zeros((T, B, U), bool)
        trunc = np.zeros((T, B, U), bool)
        boot = np.zeros((T, B, U))                      # V(final observation) where the time limit cut
        std = lrn.log_std.detach().exp()
        for t in range(T):
            t0 = time.perf_counter()
            own = self.obs[:, :U]
            alive = self.env.world.alive[:, :U]
            flown = own[alive]
            lrn.norm.update(flown)
            x = lrn.norm(torch.from_numpy(flown))
            with torch.no_grad():
                mu = lrn.actor(x)
                eps = torch.randn(mu.shape, generator=self.generator)
                a = mu + std * eps
                logp[t][alive] = gaussian_log_prob(a, mu, lrn.log_std).numpy()
                values[t][alive] = lrn.v(x).numpy()
            obs_n[t][alive], sample[t][alive], valid[t] = x.numpy(), a.numpy(), alive
            mean = np.zeros((B, U, ACTION_DIM), np.float32)
            noise = np.zeros((B, U, ACTION_DIM), np.float32)
            mean[alive], noise[alive] = mu.numpy(), (std * eps).numpy()
            actions = np.zeros((B, U + 1, ACTION_DIM))
            actions[:, :U] = actor_action(mean, self.scale, noise=noise).action
            t1 = time.perf_counter()
            actions[:, U] = self._enemy_actions()
            t2 = time.perf_counter()
            nxt, rew, terminated, truncated, info = self.env.step(actions)
            if self.enemies is not None and info["done"].any():
                self.enemy_kind[info["done"]] = self._draw_enemies(int(info["done"].sum()))
            t3 = time.perf_counter()
            rewards[t] = rew[:, :U] * cfg.reward_scale
            term[t] = terminated[:, :U] & alive
            trunc[t] = truncated[:, None] & alive & ~term[t]
            if trunc[t].any():
                final = info["final_obs"][:, :U][trunc[t]]
                boot[t][trunc[t]] = self._values(lrn.norm(torch.from_numpy(final)).numpy())
            self._episode_stats(rew[:, :U], alive, info)
            self.obs = nxt
            self.env_steps += 1
            self.world_steps += B
            self.timers["act"] += t1 - t0 + time.perf_counter() - t3
            self.timers["enemy"] += t2 - t1
            self.timers["sim"] += t3 - t2
        alive = self.env.world.alive[:, :U]
        values[T][alive] = self._values(lrn.norm(torch.from_numpy(self.obs[:, :U][alive])).numpy())
        ended = term | trunc | ~valid
        next_values = np.where(trunc, boot, values[1:])
        adv, ret = gae(rewards, values[:T], next_values, term, ended, cfg.gamma, cfg.gae_lambda)
        self.samples += int(valid.sum())
        return {"obs": torch.from_numpy(obs_n[valid]), "sample": torch.from_numpy(sample[valid]),
                "logp": torch.from_numpy(logp[valid]), "adv": torch.from_numpy(adv[valid].astype(np.float32)),
                "ret": torch.from_numpy(ret[valid].astype(np.float32))}

    def _episode_stats(self, rew: np.ndarray, alive: np.ndarray, info: dict) -> None:
        self._ep_return += np.where(alive, rew, 0.0)
        self._ep_team |= alive
        self._ep_lost += (info["lost"][:, :self.U] & alive).sum(axis=1)
        done = info["done"]
        if not done.any():
            return
        outcome = info["final_outcome"][done]
        self.episodes += int(done.sum())
        self.captures += int((outcome == Outcome.CAPTURED).sum())
        self.breaches += int((outcome == Outcome.BREACHED).sum())
        team = self._ep_team[done]
        self.returns += list(self._ep_return[done].sum(axis=1) / np.maximum(team.sum(axis=1), 1))
        self.lost += list(self._ep_lost[done])
        self._ep_return[done], self._ep_team[done], self._ep_lost[done] = 0.0, False, 0.0

    def iteration(self) -> dict[str, float]:
        batch = self.rollout()
        t0 = time.perf_counter()
        metrics = self.learner.update(batch)
        self.timers["learn"] += time.perf_counter() - t0
        metrics["batch/samples"] = int(batch["obs"].shape[0])
        return metrics


def train(cfg: PPOConfig, out: Path, log: Callable[[str], None] = print, scenario: ScenarioConfig | None = None,
          config_path: str | None = None) -> dict:
    """Iterations until the env-step budget (or `max_minutes`); writes config.json, metrics.jsonl (one line per
    iteration), pursuer.pt (the mean actor, normaliser folded in: a plain `Actor` checkpoint) and learner.pt.
    Returns the last record."""
    torch.set_num_threads(cfg.torch_threads)
    out, metrics_path = open_run_folder(out, cfg.to_dict())
    run = Run(cfg, scenario)
    start = time.perf_counter()
    record: dict = {}
    stopped_by = "env_steps"
    it = 0
    while run.env_steps < cfg.env_steps:
        metrics = run.iteration()
        it += 1
        record = _record(run, it, metrics, time.perf_counter() - start)
        with open(metrics_path, "a") as f:
            f.write(json.dumps(record) + "\n")
        log(_progress_line(record))
        if cfg.max_minutes and record["time/wall_s"] >= cfg.max_minutes * 60.0 and run.env_steps < cfg.env_steps:
            stopped_by = "max_minutes"
            break
    wall_s = time.perf_counter() - start
    final = final_eval(run)
    if final:
        log(f"final held-out: {final['captured']}/{final['episodes']} captured at ratio {cfg.final_eval_ratio} "
            f"({final['capture_rate']:.0%} [{final['capture_ci95'][0]:.0%}, {final['capture_ci95'][1]:.0%}]), "
            f"{final['pursuers_lost']:.2f} pursuers lost per episode")
        record["final_eval"] = final
        with open(metrics_path, "a") as f:
            f.write(json.dumps({"final_eval": final}) + "\n")
    save(run, out, record, stopped_by, config_path, wall_s, it)
    return record


def final_eval(run: Run) -> dict:
    """The saved actor (mean, folded) on `final_eval_episodes` held-out episodes against the scripted enemy."""
    cfg = run.cfg
    if not cfg.final_eval_episodes:
        return {}
    t0 = time.perf_counter()
    scen = run.scenario.replace(speed_ratio=cfg.final_eval_ratio)
    report = evaluate(scen, ckpt.ActorPolicy(run.learner.folded_actor(), obs_goal=cfg.obs_goal), scripted.evader,
                      cfg.final_eval_episodes, cfg.final_eval_seed)
    run.timers["eval"] += time.perf_counter() - t0
    s = report.success
    return {"episodes": s.episodes, "captured": s.count, "speed_ratio": cfg.final_eval_ratio,
            "seed": cfg.final_eval_seed, "capture_rate": s.rate, "capture_ci95": list(s.ci95),
            "breach_rate": report.breach.rate, "pursuers_lost": report.mean_pursuers_lost}


def _record(run: Run, it: int, metrics: dict, wall_s: float) -> dict:
    rec = {"iteration": it, "time/wall_s": wall_s, "env_steps": run.env_steps, "world_steps": run.world_steps,
           "samples": run.samples, "updates": run.learner.n_updates,
           "train/episodes": run.episodes, "train/capture_rate": run.captures / max(run.episodes, 1),
           "train/breach_rate": run.breaches / max(run.episodes, 1),
           "train/return": float(np.mean(run.returns)) if run.returns else None,   # None: no episode ended
           "train/pursuers_lost": float(np.mean(run.lost)) if run.lost else None,
           "speed/world_steps_per_s": run.world_steps / max(wall_s, 1e-9)}
    rec.update(metrics)
    rec.update({f"time/{k}_s": v for k, v in run.timers.items()})
    run._reset_stats()      # the training figures are per iteration
    return rec


def _progress_line(r: dict) -> str:
    episodes = (f"return {r['train/return']:+.1f} capture {r['train/capture_rate']:.0%} of {r['train/episodes']}"
                f" lost {r['train/pursuers_lost']:.2f}/ep" if r["train/episodes"] else "no episode ended")
    return (f"[{r['time/wall_s']:6.0f} s] iter {r['iteration']} ({r['env_steps']} env steps) | {episodes}"
            f" | loss pi {r['losses/policy']:+.4f} v {r['losses/value']:.3f} ent {r['losses/entropy']:.2f}"
            f" kl {r['ppo/approx_kl']:.4f} clip {r['ppo/clip_fraction']:.2f} std {r['ppo/std']:.2f}"
            f" | {r['speed/world_steps_per_s']:.0f} world-steps/s")


def save(run: Run, out: Path, record: dict, stopped_by: str, config_path: str | None, wall_s: float,
         iterations: int) -> None:
    """pursuer.pt: the mean actor with the normaliser folded in (`swarm eval --pursuers` flies it), recording how
    it was made; learner.pt: actor, log-std, value net and normaliser."""
    cfg = run.cfg
    meta = {"algo": "ippo", "trainer": "policies.ppo", "seed": cfg.seed, "config": cfg.to_dict(),
            "config_path": config_path, "budget_env_steps": cfg.env_steps, "env_steps": run.env_steps,
            "world_steps": run.world_steps, "samples": run.samples, "updates": run.learner.n_updates,
            "iterations": iterations, "stopped_by": stopped_by, "wall_s": wall_s,
            "git_commit": git_commit(paths=SOURCES),
            "torch": str(torch.__version__), "torch_threads": cfg.torch_threads,
            "enemy": ("scripted" if not cfg.attacker_share else
                      f"scripted, planning and feinting attackers in {cfg.attacker_share:g} of the worlds"),
            "curriculum": "none", "flies": "the Gaussian's mean (deterministic)",
            "log_std": run.learner.log_std.detach().tolist(), "last_iteration": record,
            "init": "random (no scripted base, no clone, no residual)", "folded_normalizer": True}
    meta = json.loads(json.dumps(meta))     # plain Python values only (the checkpoint loads with weights_only)
    ckpt.save(out / "pursuer.pt", ckpt.actor_payload(run.learner.folded_actor(), "pursuer", run.scenario, meta,
                                                     obs_goal=cfg.obs_goal))
    ckpt.save(out / "learner.pt", {"kind": "ppo_learner", "config": cfg.to_dict(),
                                   "actor": run.learner.actor.state_dict(), "log_std": run.learner.log_std.detach(),
                                   "value": run.learner.value.state_dict(),
                                   "normalizer": run.learner.norm.state_dict()})
