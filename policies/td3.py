"""TD3 (Fujimoto et al. 2018) as the paper uses it: one readable unit.

`td3_update` is the function GA-TD3 and GM-TD3 reuse. Steps follow the paper's Algorithm 1:
target y = r + gamma (1 - done) min_i Q'_i(s', clip(mu'(s') + clip(eps, -c, c), -1, 1)), eps ~ N(0, sigma);
critic loss sum_i mean (Q_i(s, a) - y)^2; every `policy_delay` updates the actor maximises Q_1(s, mu(s))
and the target networks move by tau (soft update).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from policies.networks import Actor, TwinCritic


@dataclass(frozen=True)
class TD3Config:
    lr_actor: float = 5e-4        # paper
    lr_critic: float = 1e-3       # paper
    gamma: float = 0.98           # paper
    batch_size: int = 64          # paper
    tau: float = 0.005            # not in the paper: reference TD3 default
    policy_noise: float = 0.2     # not in the paper: reference TD3 default (target smoothing, tanh units)
    noise_clip: float = 0.5       # not in the paper: reference TD3 default
    policy_delay: int = 2         # not in the paper: reference TD3 default
    exploration_noise: float = 0.1  # not in the paper: reference TD3 default (tanh units)
    actor_warmup_updates: int = 0   # not in the paper: critic-only updates before the actor moves (protects a
                                    # warm-started actor, `init_actor`, from a critic that knows nothing yet)
    bc_weight: float = 0.0          # not in the paper: TD3+BC (Fujimoto & Gu, 2021) alpha; > 0 makes the actor loss
                                    # -alpha Q / mean|Q| + mean (mu(s) - a)^2 over the batch's stored actions
    reward_scale: float = 1.0       # not in the paper: the critics learn Q of reward * reward_scale (terminal rewards
                                    # of +-200 made Q targets of hundreds that the critic fitted poorly)
    preact_penalty: float = 0.0     # not in the paper: adds preact_penalty x mean |z|^2 to the actor loss, z the
                                    # actor's pre-tanh output. Without it the residual actors ran to the tanh bounds
                                    # on every state (a constant correction), where tanh's gradient vanishes and
                                    # nothing brings them back (docs/notebook/, 2026-12-25-the-critic-sees-no-correction)


class TD3Agent:
    """Actor, twin critics, their targets and optimisers, and the generator for target-smoothing noise."""

    def __init__(self, obs_dim: int, action_dim: int, cfg: TD3Config, generator: torch.Generator):
        self.cfg = cfg
        self.actor = Actor(obs_dim, action_dim, generator)
        self.critic = TwinCritic(obs_dim, action_dim, generator)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr_critic, fused=True)
        self.generator = generator
        self.n_updates = 0

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(), "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "generator": self.generator.get_state(), "n_updates": self.n_updates,
        }

    def load_state_dict(self, state: dict) -> None:
        for name in ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt"):
            getattr(self, name).load_state_dict(state[name])
        self.generator.set_state(state["generator"])
        self.n_updates = int(state["n_updates"])


def td3_target(reward: torch.Tensor, next_obs: torch.Tensor, done: torch.Tensor, actor_target: Actor,
               critic_target: TwinCritic, cfg: TD3Config, noise: torch.Tensor) -> torch.Tensor:
    """Clipped double-Q target with target policy smoothing. `noise` ~ N(0, 1), shaped like the action."""
    with torch.no_grad():
        eps = (noise * cfg.policy_noise).clamp(-cfg.noise_clip, cfg.noise_clip)
        next_action = (actor_target(next_obs) + eps).clamp(-1.0, 1.0)
        q1, q2 = critic_target(next_obs, next_action)
        return reward + cfg.gamma * (1.0 - done) * torch.minimum(q1, q2)


def critic_loss(critic: TwinCritic, obs: torch.Tensor, action: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    q1, q2 = critic(obs, action)
    return F.mse_loss(q1, target) + F.mse_loss(q2, target)


def actor_loss(actor: Actor, critic: TwinCritic, obs: torch.Tensor, action: torch.Tensor | None = None,
               bc_weight: float = 0.0, preact_penalty: float = 0.0) -> torch.Tensor:
    """-mean Q_1(s, mu(s)) (the paper's Loss = -mean(v(s, a))); with `bc_weight` alpha > 0 the TD3+BC form
    -alpha mean Q_1 / mean|Q_1| + mean (mu(s) - a)^2, which keeps the actor near the stored actions. With
    `preact_penalty` w > 0, plus w mean |z|^2 of the pre-tanh outputs z (mu = tanh z): its gradient 2 w z does not
    vanish where tanh saturates, so an actor at the bounds is pulled back unless the critic pays for it."""
    z = actor.net(obs)
    mu = torch.tanh(z)
    q = critic.q1_value(obs, mu)
    if bc_weight <= 0 or action is None:
        loss = -q.mean()
    else:
        lam = bc_weight / q.detach().abs().mean().clamp_min(1e-6)
        loss = -lam * q.mean() + ((mu - action) ** 2).sum(-1).mean()
    if preact_penalty > 0:
        loss = loss + preact_penalty * (z ** 2).sum(-1).mean()
    return loss


def saturated_share(actor: Actor, obs: torch.Tensor, bound: float = 0.99) -> float:
    """Share of the actor's action components on `obs` with |mu| > `bound`: 1 means a bang-bang (or constant)
    actor whose tanh gradient has vanished."""
    with torch.no_grad():
        return float((actor(obs).abs() > bound).float().mean())


def soft_update_(target: torch.nn.Module, source: torch.nn.Module, tau: float) -> None:
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.lerp_(s, tau)


def td3_update(agent: TD3Agent, batch: dict[str, torch.Tensor]) -> dict[str, float]:
    """One TD3 gradient step on a sampled batch; the actor and targets move every `policy_delay` steps."""
    cfg = agent.cfg
    noise = torch.randn(batch["action"].shape, generator=agent.generator)
    target = td3_target(batch["reward"] * cfg.reward_scale, batch["next_obs"], batch["done"], agent.actor_target,
                        agent.critic_target, cfg, noise)
    loss_q = critic_loss(agent.critic, batch["obs"], batch["action"], target)
    agent.critic_opt.zero_grad(set_to_none=True)
    loss_q.backward()
    agent.critic_opt.step()
    agent.n_updates += 1
    metrics = {"losses/critic": float(loss_q.detach())}
    if agent.n_updates % cfg.policy_delay == 0:
        if agent.n_updates > cfg.actor_warmup_updates:
            agent.critic.requires_grad_(False)
            loss_pi = actor_loss(agent.actor, agent.critic, batch["obs"], batch["action"], cfg.bc_weight,
                                 cfg.preact_penalty)
            agent.actor_opt.zero_grad(set_to_none=True)
            loss_pi.backward()
            agent.actor_opt.step()
            agent.critic.requires_grad_(True)
            soft_update_(agent.actor_target, agent.actor, cfg.tau)
            metrics["losses/actor"] = float(loss_pi.detach())
            metrics["actor/saturated"] = saturated_share(agent.actor, batch["obs"])
        soft_update_(agent.critic_target, agent.critic, cfg.tau)
    return metrics
