"""The error a malformed partition or graph raises: a kind of :class:`groundwork.errors.InvalidInput`."""

from groundwork.errors import InvalidInput


class PartitionError(InvalidInput):
    """A partition or graph that does not fit the agents: the message names the agents."""
