"""Exceptions the command line turns into exit statuses."""


class UsageError(ValueError):
    """Bad user input (scenario, option, value): exit status 2, one line."""


class DesignError(UsageError):
    """A controller could not be designed for the scenario (its planner found
    no move, a design's equations have no solution): exit status 2 from
    ``run``; ``compare`` and ``sweep`` record it for that controller and run
    the others. The message starts "controller design failed: "."""


class DivergenceError(RuntimeError):
    """The simulation stopped producing a meaningful state: exit status 3.

    ``time`` is the simulation time in s of the first bad sample.
    """

    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time

    def __reduce__(self):
        # Rebuilt with both arguments in another process (a worker's error
        # reaches the parent through pickle).
        return (type(self), (str(self), self.time))
