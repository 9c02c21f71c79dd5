"""Errors of the dem_cases package (scenes, runner, stores, campaigns, CLI)."""


class DemError(Exception):
    """Base of every error dem_cases raises on purpose."""


class DemInputError(DemError, ValueError):
    """Bad input: a scene parameter, a campaign key, an unreadable file. CLI exit code 2."""


class DemRunError(DemError, RuntimeError):
    """A run failed: LIGGGHTS error, killed process, lost atoms, NaN. CLI exit code 1."""
