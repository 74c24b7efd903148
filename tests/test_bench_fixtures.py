"""The benchmarks' public fixtures (swarm/bench/fixtures.py) and the grid SITL they start as a child process
(`python -m swarm.bench.grid_sitl`)."""

from __future__ import annotations

import socket

import numpy as np

from sim.step import step
from swarm.bench import grid_sitl
from swarm.bench.fixtures import bench_scenario, circling, circling_evader, grid_world


def test_the_grid_circles_without_an_episode_ending():
    cfg = bench_scenario()
    world = grid_world(cfg, 5)
    assert world.n_agents == 6 and world.present.all() and world.alive.all() and cfg.n_nfz == 0
    gaps = np.linalg.norm(world.pos_m[0, :5, None] - world.pos_m[0, None, :5], axis=-1)
    assert gaps[~np.eye(5, dtype=bool)].min() >= 40.0
    for policy in (circling, circling_evader):
        w = world
        for _ in range(50):
            w, _ = step(w, policy(w, cfg), cfg)
        assert w.alive.all() and int(w.outcome[0]) == 0


def test_grid_sitl_serves_its_vehicles_from_a_child_process():
    proc, urls = grid_sitl.start(2)
    try:
        assert len(urls) == 2 and all(u.startswith("tcp:") for u in urls)
        _, host, port = urls[0].split(":")
        with socket.create_connection((host, int(port)), timeout=5) as sock:
            sock.settimeout(5)
            assert sock.recv(4096)            # telemetry flows (a HEARTBEAT at least)
        assert proc.poll() is None
    finally:
        proc.kill()
        proc.wait()
