"""The one exception type for bad user input.

Anything raised as :class:`InvalidInput` is a mistake in what the user asked for (an
unknown environment, a malformed override, a partition that misses agents).  The
command line turns it into one line on stderr and exit code 2; everything else is a
bug and keeps its traceback.
"""


class InvalidInput(ValueError):
    """Bad input from a user: the message names the offending key or value."""


class TrainingDiverged(InvalidInput):
    """A loss became NaN or infinite; the update that produced it was not applied."""
