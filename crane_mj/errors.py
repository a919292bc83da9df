"""Exceptions the command line turns into exit statuses."""


class UsageError(ValueError):
    """Bad user input (scenario, option, value): exit status 2, one line."""


class DivergenceError(RuntimeError):
    """The simulation stopped producing a meaningful state: exit status 3.

    ``time`` is the simulation time in s at which it was detected.
    """

    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time
