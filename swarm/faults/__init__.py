"""The fault proxy (`swarm.faults.proxy`: a lossy, delaying, reordering MAVLink relay) and the runs behind
`swarm faults`: `loss`, `soak`, `sensors`, `parity` (one module each). Imports nothing: building the CLI's parser
stays light."""
