"""The error a malformed partition or graph raises."""


class PartitionError(ValueError):
    """A partition or graph that does not fit the agents: the message names the agents."""
