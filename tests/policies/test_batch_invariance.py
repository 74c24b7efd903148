"""A world's actions and trajectory do not depend on the batch it is flown in: which other rows share it, their
number, its position, the torch thread count, or (in a child process) numpy's and torch's AVX-512 code paths."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from policies import checkpoint as ckpt
from policies.networks import ROWS_PER_GEMM, Actor, ActorLayout, RowwiseForward, actor_to_flat, rowwise_actor, unflatten
from policies.rollout import fly
from policies.train import Trainer
from sim.evaluate import run_episodes
from sim.observe import ACTION_DIM, OBS_DIM
from tests.policies.test_train import tiny

SIZES_AND_OFFSETS = [(1, 0), (7, 3), (36, 11), (64, 29), (64, 0), (97, 50)]


def _actors(k: int) -> torch.Tensor:
    return torch.stack([actor_to_flat(Actor(OBS_DIM, ACTION_DIM, torch.Generator().manual_seed(s)))
                        for s in range(k)])


def test_a_rows_action_is_the_same_in_any_batch_and_next_to_any_rows():
    rng = np.random.default_rng(0)
    probe = rng.standard_normal((5, OBS_DIM)).astype(np.float32) * 3
    flat = _actors(3)
    layers = unflatten(flat, ActorLayout(OBS_DIM, ACTION_DIM))
    reference = RowwiseForward(layers, np.array([2, 2, 2, 2, 2]))(probe)
    seen = 0
    for size, offset in SIZES_AND_OFFSETS:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            batch = rng.standard_normal((size + offset + 5, OBS_DIM)).astype(np.float32) * 3
            batch[offset:offset + 5] = probe
            row_actor = rng.integers(-1, 3, len(batch))          # other actors and unflown rows around it
            row_actor[offset:offset + 5] = 2
            out = RowwiseForward(layers, row_actor)(batch)
            assert np.array_equal(out[offset:offset + 5], reference), (size, offset, threads)
            assert not out[row_actor == -1].any()                  # rows of no actor get zeros
            seen += 1
    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    # the actor is the one `nn.Linear` computes, up to rounding
    actor = Actor(OBS_DIM, ACTION_DIM)
    actor.load_state_dict(_state_of(flat[2]))
    with torch.no_grad():
        assert np.allclose(actor(torch.from_numpy(probe)).numpy(), reference, atol=1e-5)
    assert seen == 2 * len(SIZES_AND_OFFSETS)


def _state_of(flat: torch.Tensor) -> dict:
    actor = Actor(OBS_DIM, ACTION_DIM)
    torch.nn.utils.vector_to_parameters(flat.clone(), actor.parameters())
    return actor.state_dict()


def test_rowwise_actor_equals_the_row_alone():
    actor = Actor(OBS_DIM, ACTION_DIM, torch.Generator().manual_seed(7))
    rows = np.random.default_rng(1).standard_normal((3 * ROWS_PER_GEMM + 5, OBS_DIM)).astype(np.float32)
    whole = rowwise_actor(actor, rows)
    for i in (0, 5, ROWS_PER_GEMM, len(rows) - 1):
        assert np.array_equal(rowwise_actor(actor, rows[i:i + 1]), whole[i:i + 1])


def _checkpoint_policy(tmp_path):
    """A random actor checkpoint (its actions rarely saturate, so any rounding difference would show)."""
    actor = Actor(OBS_DIM, ACTION_DIM, torch.Generator().manual_seed(3))
    cfg = tiny(scenario={"time_limit_s": 60.0, "n_pursuers_min": 5, "n_pursuers_max": 6}).scenario_config()
    path = ckpt.save(tmp_path / "p.pt", ckpt.actor_payload(actor, "pursuer", cfg, {}))
    return ckpt.load_actor_policy(path, cfg), cfg


def test_evaluation_episodes_are_the_same_in_any_batch_size(tmp_path):
    """Episodes flown 1, 7, 24 or 36 at a time: every pursuer's position and velocity after 60 steps identical bit
    for bit, and `run_episodes` (where finished episodes leave the batch) gives every episode the same outcome."""
    from policies import scripted
    from sim.evaluate import episode_worlds
    from sim.policy import combine
    from sim.step import step
    policy, cfg = _checkpoint_policy(tmp_path)
    n = 36
    finals = {}
    for b in (1, 7, 24, 36):
        pos, vel = [], []
        for first in range(0, n, b):
            world = episode_worlds(cfg, 11, first, min(b, n - first))
            for _ in range(60):
                world, _ = step(world, combine(world.read_only(), cfg, policy, scripted.evader), cfg)
            pos.append(world.pos_m)
            vel.append(world.speed_m_s)
        finals[b] = np.concatenate(pos), np.concatenate(vel)
    for b in (1, 7, 24):
        assert np.array_equal(finals[b][0], finals[36][0]) and np.array_equal(finals[b][1], finals[36][1]), b
    assert len(np.unique(finals[36][0][:, 0, 0])) == n          # the episodes differ from each other
    results = {b: run_episodes(cfg, policy, scripted.evader, 12, seed=11, batch_size=b) for b in (5, 12)}
    for key in ("outcome", "steps", "lost"):
        assert np.array_equal(results[5][key], results[12][key]), key


@pytest.mark.parametrize("evader", ["scripted", "td3"])
def test_any_subset_of_a_generations_worlds_flies_as_in_the_whole(evader):
    t = Trainer(tiny(evader=evader, worlds_per_individual=3, td3_worlds=2, demo_worlds=1,
                     evo={"population_size": 3, "memory_capacity": 64}))
    plan = t.rollout_plan()
    whole = fly(plan, np.arange(plan.n_worlds))
    for ids in ([4], [1, 2, 3, 5, 6, 7, 8], [0, plan.n_worlds - 1], list(range(3, plan.n_worlds, 2))):
        part = fly(plan, np.array(ids))
        assert np.array_equal(part["ret"], whole["ret"][ids])
        assert np.array_equal(part["outcome"], whole["outcome"][ids])
        for w in ids:                              # and every transition of those worlds, bit for bit
            a, b = part["world"] == w, whole["world"] == w
            for key in ("obs", "act", "rew", "nxt"):
                assert np.array_equal(part[key][a], whole[key][b]), (w, key)


_CHILD = """
import json, sys
import numpy as np, torch
from policies.rollout import fly, merge
from policies.train import Trainer
from tests.policies.test_train import tiny
torch.set_num_threads(int(sys.argv[1]))
t = Trainer(tiny(evader="td3", worlds_per_individual=2, td3_worlds=2, demo_worlds=1,
                 evo={"population_size": 3, "memory_capacity": 64}))
plan = t.rollout_plan()
whole = fly(plan, np.arange(plan.n_worlds))
parts = merge([fly(plan, ids) for ids in np.array_split(np.arange(plan.n_worlds), 3)])
same = all(np.array_equal(whole[k], parts[k]) for k in whole)
print(json.dumps({"same": same, "cpu": torch.backends.cpu.get_cpu_capability()}))
"""


def _avx512_disabled_env() -> dict:
    """Environment for a child that runs numpy's and torch's AVX2 code paths on an AVX-512 machine (the
    kernels an AVX2-only CPU runs): numpy's dispatch is told to skip every AVX-512 feature this CPU has."""
    from numpy._core._multiarray_umath import __cpu_features__
    avx512 = [f for f, on in __cpu_features__.items() if on and (f.startswith("AVX512") or f == "X86_V4")]
    env = {**os.environ, "ATEN_CPU_CAPABILITY": "avx2", "MKL_ENABLE_INSTRUCTIONS": "AVX2"}
    if avx512:
        env["NPY_DISABLE_CPU_FEATURES"] = ",".join(avx512)
    return env


@pytest.mark.parametrize("threads", [1, 2])
def test_split_invariance_holds_on_the_avx2_code_paths_too(threads):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = subprocess.run([sys.executable, "-c", _CHILD, str(threads)], cwd=root, env=_avx512_disabled_env(),
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["cpu"] in ("AVX2", "DEFAULT"), result        # the child really ran torch's AVX2 kernels
    assert result["same"]
