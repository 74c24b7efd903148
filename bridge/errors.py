"""What can stop a bridge run, each with a message a person can act on."""


class BridgeError(RuntimeError):
    """The bridge cannot fly (or go on flying) the swarm; the message says why and which vehicle."""


class LinkError(BridgeError):
    """A connection string that cannot be opened."""


class VehicleNotAnswering(BridgeError):
    """No autopilot HEARTBEAT (component 1) on a link within the timeout."""


class UnknownAutopilot(BridgeError):
    """The autopilot is neither ArduPilot nor PX4: the bridge does not know its modes."""


class FenceError(BridgeError):
    """The fence (NFZs) or rally point (PA) could not be downloaded."""


class SpecMismatch(BridgeError):
    """The vehicles fly other limits than the scenario the policy was trained on."""


class PolicyError(BridgeError):
    """The policy returned actions of the wrong shape or non-finite values."""


class ArmingError(BridgeError):
    """A vehicle refused to arm or to switch mode, or arming was not allowed (no --arm)."""
