"""Exceptions raised for bad input: the CLI turns each into one line on stderr and exit code 2."""


class MjbridgeError(ValueError):
    """Base class for every user-facing error of mjbridge (bad input, impossible request)."""


class ScenarioError(MjbridgeError):
    """A scenario, parameter or scenario file is malformed or out of range."""


class GaitError(MjbridgeError):
    """No nominal periodic gait exists for the requested speed and step frequency."""


class ResultError(MjbridgeError):
    """A result file is missing, malformed or lacks what was asked of it."""


class NoOrbit(MjbridgeError):
    """A section map has no periodic orbit where one was searched for (the message says where
    the search stopped): an outcome of a stability search, not a malformed request."""
