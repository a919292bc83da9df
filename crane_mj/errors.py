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

    Parameters
    ----------
    message : str
        When and why (a NaN, a sway past ``sim.max_sway_deg``, ...).
    time : float
        The simulation time of the first bad sample, s.

    Attributes
    ----------
    time : float
        As given, s.
    """

    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time

    def __reduce__(self):
        # Rebuilt with both arguments in another process (a worker's error
        # reaches the parent through pickle).
        return (type(self), (str(self), self.time))


class CraneMJWarning(UserWarning):
    """A setting that is valid but cannot act as written, or a run that went
    on past a problem (a slow MPC solve, a file left behind).

    Issued through :mod:`warnings`, so that a Python caller can filter them::

        import warnings
        from crane_mj.errors import CraneMJWarning
        warnings.simplefilter("ignore", CraneMJWarning)   # or "error" to stop at the first

    The command line prints each as one ``crane-mj: warning: ...`` line on stderr.
    """


def warn(message: str, stacklevel: int = 2) -> None:
    """Issue a :class:`CraneMJWarning` attributed to the caller's caller.

    Parameters
    ----------
    message : str
        One line.
    stacklevel : int
        As :func:`warnings.warn`'s, counted from the function that calls this
        one.
    """
    import warnings

    warnings.warn(message, CraneMJWarning, stacklevel=stacklevel + 1)


class warnings_as_lines:
    """A context in which every :class:`CraneMJWarning` is printed as one line.

    Inside, each is printed to ``stream`` as ``crane-mj: warning: MESSAGE``
    each time it is issued; other warnings are shown as Python shows them.
    Filters and the display are put back after (``warnings.catch_warnings``).

    Parameters
    ----------
    stream : file-like or None
        Where to print (None: stderr at the time of the warning).
    """

    def __init__(self, stream=None):
        self.stream = stream

    def __enter__(self):
        import sys
        import warnings

        self._saved = warnings.catch_warnings()
        self._saved.__enter__()
        warnings.simplefilter("always", CraneMJWarning)
        shown = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, CraneMJWarning):
                print(f"crane-mj: warning: {message}", file=self.stream or sys.stderr, flush=True)
            else:
                shown(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        return self

    def __exit__(self, *exc):
        return self._saved.__exit__(*exc)
