"""Errors the command line prints without a traceback."""


class UserError(Exception):
    """A mistake the user can fix (bad path, bad config, bad flag): printed without a traceback."""
