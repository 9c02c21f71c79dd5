"""Errors of the dem_cases package (scenes, runner, stores, campaigns, CLI)."""


class DemError(Exception):
    """Base of every error dem_cases raises on purpose."""


class DemInputError(DemError, ValueError):
    """Bad input: a scene parameter, a campaign key, an unreadable file. CLI exit code 2."""


class DemRunError(DemError, RuntimeError):
    """A run failed: LIGGGHTS error, killed process, lost atoms, NaN. CLI exit code 1."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where Ctrl-C raises KeyboardInterrupt, so that a terminated command
    cleans up and records its failure as an interrupted one does. ``signum``: the signal's number."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum
