"""Errors a puppet output reports to the user (a missing bus, no permission...)."""


class OutputError(Exception):
    """An output that cannot be opened or driven; the message says why and what to do."""


class OutputLost(OutputError):
    """The device vanished, froze or reset mid-run: the output loop reconnects when it can."""


class DeviceError(OutputError):
    """The output's device cannot be opened (missing, no permission, busy, not one): the
    message names the device and says what to do; the puppet has no part in it."""
