"""The base of every error a user's input can cause (a bad value, an unwritable path, a
backend that is not there, a bad spec or gear file): the command line prints its message
as one ``error:`` line and exits with 2, without a traceback. Anything else is a bug."""


class UserError(Exception):
    """An error in what the user asked for; the message names the bad value."""


class OutputError(OSError, UserError):
    """An output path that cannot be written; the message names the path."""
