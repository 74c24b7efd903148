"""Benchmarks behind `swarm bench TARGET` (one module a target) and their shared fixtures (`swarm.bench.fixtures`:
the benchmark scenario, circling policies, a grid of pursuers; `swarm.bench.grid_sitl`: that grid served by a SITL
in a child process). Imports nothing: building the CLI's parser stays light."""
