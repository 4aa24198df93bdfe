"""The one exception type for a user's mistake: the command line prints it as one line."""


class InputError(ValueError):
    """Bad input: the message names the field, the value and what is allowed."""
