"""Behaviour cloning of the scripted pursuit (`policies.imitation`) and the warm start of a training run."""

import dataclasses

import numpy as np
import torch

from policies import checkpoint as ckpt
from policies.config import TrainConfig
from policies.imitation import ImitationConfig, _rollout, imitate
from policies.networks import Actor, actor_to_flat
from policies.train import Trainer, train
from policies import scripted
from sim.config import ScenarioConfig
from sim.observe import ACTION_DIM, OBS_DIM

SCENARIO = ScenarioConfig(time_limit_s=30.0, n_pursuers_min=3, n_pursuers_max=3, n_nfz=2)
TINY = ImitationConfig(rounds=2, worlds_per_ratio=8, speed_ratios=(1.4, 4.0), epochs=4, batch_size=256)


def _mse(actor: Actor, x: np.ndarray, y: np.ndarray) -> float:
    with torch.no_grad():
        return float(torch.nn.functional.mse_loss(actor(torch.from_numpy(x)), torch.from_numpy(y)))


def test_labels_are_the_scripted_actions_in_tanh_units():
    x, y, _ = _rollout(Actor(OBS_DIM, ACTION_DIM), SCENARIO, 2, 0.0, [0, 0, 0], scripted.evader)
    assert x.shape[1] == OBS_DIM and y.shape == (len(x), ACTION_DIM) and len(x) > 100
    assert np.abs(y).max() <= 1.0 and np.abs(y).max() > 0.5   # full-rate turns are +-1


def test_cloning_fits_the_expert_better_than_the_initial_actor():
    held_x, held_y, _ = _rollout(Actor(OBS_DIM, ACTION_DIM), SCENARIO, 2, 0.0, [99, 0, 0], scripted.evader)
    start = Actor(OBS_DIM, ACTION_DIM, torch.Generator().manual_seed(TINY.seed))
    before = _mse(start, held_x, held_y)
    actor, report = imitate(SCENARIO, TINY)
    assert [r["round"] for r in report.rounds] == [0, 1]
    assert report.rounds[1]["samples"] > report.rounds[0]["samples"]   # DAgger aggregates
    assert _mse(actor, held_x, held_y) < 0.7 * before
    again, _ = imitate(SCENARIO, TINY)                                   # seeded: same actor
    assert torch.equal(actor_to_flat(actor), actor_to_flat(again))


def test_init_actor_path_warm_starts_every_individual_and_the_td3_actor(tmp_path):
    actor = Actor(OBS_DIM, ACTION_DIM, torch.Generator().manual_seed(5))
    path = ckpt.save(tmp_path / "init.pt", ckpt.actor_payload(actor, "pursuer", SCENARIO))
    cfg = TrainConfig(init_actor=str(path), scenario=dataclasses.asdict(SCENARIO))
    trainer = Trainer(cfg)
    flat = actor_to_flat(actor)
    assert all(torch.equal(row, flat) for row in trainer.pop)
    assert torch.equal(actor_to_flat(trainer.pursuer.actor), flat)
    assert torch.equal(actor_to_flat(trainer.pursuer.actor_target), flat)


def test_train_with_imitation_writes_and_reuses_the_cloned_actor(tmp_path):
    cfg = TrainConfig(episodes=3, worlds_per_individual=1, td3_worlds=1, grad_steps_per_generation=2,
                      warmup_transitions=16, validation_episodes=2, init_actor="imitation",
                      imitation=dataclasses.replace(TINY, rounds=1, worlds_per_ratio=1),
                      evader="scripted", scenario=dataclasses.asdict(SCENARIO),
                      evo=dataclasses.replace(TrainConfig().evo, population_size=2, memory_capacity=32,
                                              sensitivity_samples=8, mmd_steps=1, mmd_batch_size=8),
                      td3=dataclasses.replace(TrainConfig().td3, batch_size=8))
    lines = []
    train(cfg, tmp_path, log=lines.append)
    assert (tmp_path / "imitation.pt").exists()
    assert any(line.startswith("imitation:") for line in lines)
    lines.clear()
    train(cfg, tmp_path, log=lines.append)
    assert any("warm start from" in line for line in lines)
