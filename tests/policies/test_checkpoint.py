"""Checkpoint files: round trip, hash check, spec check, and the policy wrapper."""

import numpy as np
import pytest
import torch

from sim.observe import OBS_DIM
from sim.config import ScenarioConfig
from sim.scenario import sample_worlds
from policies import checkpoint as ckpt
from policies.networks import Actor


def actor():
    return Actor(OBS_DIM, 2, torch.Generator().manual_seed(0))


def test_round_trip_and_policy_wrapper(tmp_path):
    cfg = ScenarioConfig()
    a = actor()
    path = ckpt.save(tmp_path / "a.ckpt", ckpt.actor_payload(a, "pursuer", cfg, {"note": "x"}))
    policy = ckpt.load_actor_policy(path, cfg)
    world = sample_worlds(cfg, np.random.default_rng(0), 3).read_only()
    out = policy(world, cfg)
    assert out.shape == (3, cfg.n_pursuers_max + 1, 2)
    assert (np.abs(out[..., 0]) <= cfg.accel_max_m_s2).all()
    assert (np.abs(out[..., 1]) <= cfg.heading_rate_max_rad_s + 1e-12).all()
    from sim.observe import observe
    expect = a(torch.from_numpy(observe(world, cfg))).detach().numpy() * [cfg.accel_max_m_s2, cfg.heading_rate_max_rad_s]
    assert np.allclose(out, expect, atol=1e-6)
    loaded, payload = ckpt.load_actor(path, cfg)
    assert payload["meta"] == {"note": "x"} and payload["role"] == "pursuer"
    for p, q in zip(loaded.parameters(), a.parameters()):
        assert torch.equal(p, q)


def test_truncated_tampered_and_foreign_files_fail_clearly(tmp_path):
    cfg = ScenarioConfig()
    path = ckpt.save(tmp_path / "a.ckpt", ckpt.actor_payload(actor(), "pursuer", cfg))
    data = path.read_bytes()
    (tmp_path / "cut.ckpt").write_bytes(data[: len(data) // 2])
    with pytest.raises(ckpt.CheckpointError, match="corrupt or truncated"):
        ckpt.load(tmp_path / "cut.ckpt")
    flipped = bytearray(data)
    flipped[-100] ^= 0xFF
    (tmp_path / "bad.ckpt").write_bytes(bytes(flipped))
    with pytest.raises(ckpt.CheckpointError, match="corrupt or truncated"):
        ckpt.load(tmp_path / "bad.ckpt")
    (tmp_path / "other.pt").write_bytes(b"PK\x03\x04 something else")
    with pytest.raises(ckpt.CheckpointError, match="not a swarm checkpoint"):
        ckpt.load(tmp_path / "other.pt")
    with pytest.raises(ckpt.CheckpointError, match="cannot read"):
        ckpt.load(tmp_path / "missing.ckpt")
    with pytest.raises(ckpt.CheckpointError, match="expected 'train_state'"):
        ckpt.load(path, kind="train_state")


def test_incompatible_observation_spec_is_refused(tmp_path):
    cfg = ScenarioConfig()
    payload = ckpt.actor_payload(actor(), "pursuer", cfg)
    payload["obs_spec"] = {**payload["obs_spec"], "version": 99}
    path = ckpt.save(tmp_path / "old.ckpt", payload)
    with pytest.raises(ckpt.CheckpointError, match="incompatible observation spec.*version"):
        ckpt.load_actor_policy(path, cfg)
    ok = ckpt.save(tmp_path / "ok.ckpt", ckpt.actor_payload(actor(), "pursuer", cfg))
    with pytest.raises(ckpt.CheckpointError, match="radar_range_m"):
        ckpt.load_actor_policy(ok, cfg.replace(radar_range_m=50.0))
    ckpt.load_actor_policy(ok, cfg.replace(speed_ratio=4.0, n_nfz=10))  # not part of the spec
