"""One module per `swarm` subcommand. Each exposes `register(subparsers)`, which adds its parser and sets
`func` to a function `run(args) -> int` (the exit code)."""

# Order is the order in `swarm --help`.
COMMAND_MODULES = ["demo", "sitl", "fly", "train", "eval", "experiment", "replay", "view", "bench", "key", "fuzz", "faults", "scenario"]
