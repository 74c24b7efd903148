"""TD3 target and losses on a tiny batch checked by hand."""

import numpy as np
import pytest
import torch
from torch import nn

from policies.td3 import TD3Agent, TD3Config, actor_loss, critic_loss, saturated_share, td3_target, td3_update


class ConstActor(nn.Module):
    """mu = tanh(z) with one learnable pre-tanh value z, the same for every observation."""

    def __init__(self, value):
        super().__init__()
        self.z = nn.Parameter(torch.atanh(torch.tensor(float(value))))

    def net(self, obs):
        return self.z.expand(obs.shape[0], 1)

    def forward(self, obs):
        return torch.tanh(self.net(obs))


class LinearTwin(nn.Module):
    """q1 = sum(obs) + a, q2 = 2 sum(obs) - a."""

    def forward(self, obs, action):
        s, a = obs.sum(-1), action.sum(-1)
        return s + a, 2 * s - a

    def q1_value(self, obs, action):
        return self.forward(obs, action)[0]


def test_target_is_clipped_double_q_with_clipped_smoothing_noise():
    cfg = TD3Config(gamma=0.5, policy_noise=0.2, noise_clip=0.5)
    reward = torch.tensor([1.0, 2.0, -1.0])
    next_obs = torch.tensor([[1.0], [-2.0], [3.0]])
    done = torch.tensor([0.0, 0.0, 1.0])
    noise = torch.tensor([[1.0], [-10.0], [0.0]])   # eps = 0.2, clipped to -0.5, 0
    y = td3_target(reward, next_obs, done, ConstActor(0.9), LinearTwin(), cfg, noise)
    # row 0: a' = clip(0.9 + 0.2) = 1.0; q1 = 1 + 1 = 2, q2 = 2 - 1 = 1 -> y = 1 + 0.5 * 1 = 1.5
    # row 1: a' = 0.9 - 0.5 = 0.4; q1 = -2 + 0.4 = -1.6, q2 = -4 - 0.4 = -4.4 -> y = 2 + 0.5 * -4.4 = -0.2
    # row 2: done -> y = r = -1
    assert torch.allclose(y, torch.tensor([1.5, -0.2, -1.0]))


def test_critic_and_actor_losses():
    obs = torch.tensor([[1.0], [2.0]])
    action = torch.tensor([[0.5], [-0.5]])
    target = torch.tensor([1.0, 1.0])
    # q1 = [1.5, 1.5], q2 = [1.5, 4.5]: mse1 = 0.25, mse2 = (0.25 + 12.25) / 2 = 6.25
    assert torch.isclose(critic_loss(LinearTwin(), obs, action, target), torch.tensor(6.5))
    # actor 0.25: q1 = [1.25, 2.25] -> loss = -1.75
    assert torch.isclose(actor_loss(ConstActor(0.25), LinearTwin(), obs), torch.tensor(-1.75))


def test_update_delays_the_actor_and_soft_updates_targets():
    cfg = TD3Config(policy_delay=2, tau=0.5)
    agent = TD3Agent(3, 2, cfg, torch.Generator().manual_seed(0))
    rng = np.random.default_rng(0)
    batch = {"obs": torch.randn(8, 3), "action": torch.rand(8, 2) * 2 - 1, "reward": torch.randn(8),
             "next_obs": torch.randn(8, 3), "done": torch.zeros(8)}
    actor0 = [p.clone() for p in agent.actor.parameters()]
    target0 = [p.clone() for p in agent.critic_target.parameters()]
    m1 = td3_update(agent, batch)
    assert "losses/actor" not in m1
    assert all(torch.equal(a, b) for a, b in zip(actor0, agent.actor.parameters()))
    assert all(torch.equal(a, b) for a, b in zip(target0, agent.critic_target.parameters()))
    m2 = td3_update(agent, batch)
    assert "losses/actor" in m2
    assert not all(torch.equal(a, b) for a, b in zip(actor0, agent.actor.parameters()))
    for t, t0, c in zip(agent.critic_target.parameters(), target0, agent.critic.parameters()):
        assert torch.allclose(t, 0.5 * t0 + 0.5 * c)
    del rng


def test_actor_warmup_trains_only_the_critic_first():
    cfg = TD3Config(policy_delay=2, actor_warmup_updates=4)
    agent = TD3Agent(3, 2, cfg, torch.Generator().manual_seed(0))
    batch = {"obs": torch.randn(8, 3), "action": torch.rand(8, 2) * 2 - 1, "reward": torch.randn(8),
             "next_obs": torch.randn(8, 3), "done": torch.zeros(8)}
    actor0 = [p.clone() for p in agent.actor.parameters()]
    critic_target0 = [p.clone() for p in agent.critic_target.parameters()]
    for _ in range(4):
        assert "losses/actor" not in td3_update(agent, batch)
    assert all(torch.equal(a, b) for a, b in zip(actor0, agent.actor.parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(critic_target0, agent.critic_target.parameters()))
    td3_update(agent, batch)
    assert "losses/actor" in td3_update(agent, batch)      # update 6: past the warm-up, on the delay
    assert not all(torch.equal(a, b) for a, b in zip(actor0, agent.actor.parameters()))


def test_bc_weight_pulls_the_actor_toward_the_stored_actions():
    actor = ConstActor(0.5)
    obs = torch.zeros(4, 3)
    stored = torch.full((4, 1), -0.5)
    plain = actor_loss(actor, LinearTwin(), obs)
    assert plain.item() == pytest.approx(-0.5)                        # -mean(sum(obs) + a)
    # alpha 2.5: lambda = 2.5 / mean|Q| = 2.5 / 0.5; loss = -5 * 0.5 + (0.5 - -0.5)^2
    assert actor_loss(actor, LinearTwin(), obs, stored, 2.5).item() == pytest.approx(-2.5 + 1.0)
    assert actor_loss(actor, LinearTwin(), obs, stored, 0.0).item() == pytest.approx(-0.5)


def test_reward_scale_scales_the_critic_target():
    batch = {"obs": torch.randn(8, 3), "action": torch.rand(8, 2) * 2 - 1, "reward": torch.randn(8) * 100,
             "next_obs": torch.randn(8, 3), "done": torch.zeros(8)}
    scaled = TD3Agent(3, 2, TD3Config(reward_scale=0.01), torch.Generator().manual_seed(0))
    plain = TD3Agent(3, 2, TD3Config(), torch.Generator().manual_seed(0))
    td3_update(scaled, batch)
    td3_update(plain, {**batch, "reward": batch["reward"] * 0.01})
    for a, b in zip(scaled.critic.parameters(), plain.critic.parameters()):
        assert torch.equal(a, b)
    unscaled = TD3Agent(3, 2, TD3Config(), torch.Generator().manual_seed(0))
    td3_update(unscaled, batch)
    assert not all(torch.equal(a, b) for a, b in zip(unscaled.critic.parameters(), plain.critic.parameters()))


def test_preact_penalty_adds_w_z_squared_and_pulls_a_saturated_actor_back():
    obs = torch.zeros(4, 3)
    z = 3.0
    # LinearTwin: q1 = a, so the loss is -tanh(z) + w z^2
    loss = actor_loss(ConstActor(np.tanh(z)), LinearTwin(), obs, preact_penalty=0.1)
    assert loss.item() == pytest.approx(-np.tanh(z) + 0.1 * z * z, abs=1e-4)   # (float32 atanh)

    def descend(w: float) -> float:
        actor = ConstActor(np.tanh(5.0))                  # deep in the bound: tanh'(5) = 1.8e-4
        opt = torch.optim.SGD(actor.parameters(), lr=0.1)
        for _ in range(200):
            opt.zero_grad()
            actor_loss(actor, LinearTwin(), obs, preact_penalty=w).backward()
            opt.step()
        return actor.z.item()

    assert descend(0.0) > 4.99                             # nothing brings it back
    # with w = 0.1 it settles where tanh'(z) = 1 - tanh(z)^2 = 2 w z, near z = 1.03 (mu = 0.77)
    z_w = descend(0.1)
    assert 1 - np.tanh(z_w) ** 2 == pytest.approx(2 * 0.1 * z_w, abs=1e-3)
    assert saturated_share(ConstActor(np.tanh(z_w)), obs) == 0.0
    assert saturated_share(ConstActor(np.tanh(5.0)), obs) == 1.0


def test_update_reports_the_saturated_share():
    agent = TD3Agent(3, 2, TD3Config(policy_delay=1), torch.Generator().manual_seed(0))
    batch = {"obs": torch.randn(8, 3), "action": torch.rand(8, 2) * 2 - 1, "reward": torch.randn(8),
             "next_obs": torch.randn(8, 3), "done": torch.zeros(8)}
    with torch.no_grad():
        agent.actor.net[-1].bias.fill_(10.0)
    m = td3_update(agent, batch)
    assert m["actor/saturated"] == 1.0
