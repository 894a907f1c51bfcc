"""Exception types.  Every error a user can cause is an ``InputError`` with one clear line."""


class InputError(ValueError):
    """Bad input: the message names the frame, joint, file or option and what is wrong."""


class NoCandidateError(InputError):
    """A frame where no candidate posture survives; names the frame and the last filter."""


class NoPathError(InputError):
    """The transition rule leaves some stage of the biframe graph with no edge."""
