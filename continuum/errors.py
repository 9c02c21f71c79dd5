"""Errors of the continuum package: bad input is a ValueError, a failed computation a RuntimeError."""


class ContinuumError(Exception):
    """Base of every error the continuum package raises on purpose."""


class ContinuumInputError(ContinuumError, ValueError):
    """A parameter or file is invalid; the message names the key, the value and what is allowed."""


class ContinuumRunError(ContinuumError, RuntimeError):
    """A computation failed (blow-up, no convergence); the message says where and when."""
