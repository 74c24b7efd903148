"""Fuzzers behind `swarm fuzz sitl` (`swarm.fuzz.sitl`, kinds of hostile input in `swarm.fuzz.frames`) and
`swarm fuzz bridge` (`swarm.fuzz.bridge`). Imports nothing: building the CLI's parser stays light."""
