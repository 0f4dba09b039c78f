"""Errors a puppet output reports to the user (a missing bus, no permission...)."""


class OutputError(Exception):
    """An output that cannot be opened or driven; the message says why and what to do."""


class OutputLost(OutputError):
    """The device vanished, froze or reset mid-run: the output loop reconnects when it can."""
