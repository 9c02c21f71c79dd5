"""Errors of the coarse-graining package: bad input is a ValueError, a failed computation a RuntimeError."""


class CoarseError(Exception):
    """Base of every error the coarse package raises on purpose."""


class CoarseInputError(CoarseError, ValueError):
    """Invalid input (empty region, bad width, missing columns); the message names what to change."""


class CoarseRunError(CoarseError, RuntimeError):
    """A coarse-graining computation failed."""
