"""Errors of the reports package."""


class ReportError(Exception):
    """Base of every error the reports package raises on purpose."""


class ReportInputError(ReportError, ValueError):
    """A run directory or stored result is missing or malformed. CLI exit code 2."""


class ReportRunError(ReportError, RuntimeError):
    """Building a report failed. CLI exit code 1."""
