"""Exceptions raised by robust_hsv; each subclasses a builtin so callers can catch either.

Every error the workbench raises on purpose also subclasses :class:`WorkbenchError`:
that is what the CLI turns into exit code 2 and one line. Anything else that
escapes is a bug and keeps its traceback.
"""

__all__ = [
    "WorkbenchError",
    "PlantDataError",
    "ScheduleError",
    "InputError",
    "MissingDependencyError",
    "require_slycot",
]


class WorkbenchError(Exception):
    """Marker base of the workbench's own errors (bad input, bad data, bad files): never a bug."""


class PlantDataError(WorkbenchError, ValueError):
    """A plant data folder is missing a file or block, or holds a malformed value.

    The message names the file, the block and what was expected.
    """

    def __init__(self, path, block, problem):
        self.path = str(path)
        self.block = block
        self.problem = problem
        where = f"{self.path}" + (f" [{block}]" if block else "")
        super().__init__(f"{where}: {problem}")


class ScheduleError(WorkbenchError, ValueError):
    """A flight condition or alpha0 outside what the plant data holds (no extrapolation)."""


class InputError(WorkbenchError, ValueError):
    """A bad argument: the message quotes the value and what was expected."""


class MissingDependencyError(WorkbenchError, ImportError):
    """An optional or native package the asked-for computation needs is not installed (the message names it)."""


def require_slycot(what: str):
    """Import slycot for ``what``, or raise MissingDependencyError saying what needs it and how to get it."""
    try:
        import slycot  # the check itself: slycot is imported where it is needed
    except ImportError as exc:
        raise MissingDependencyError(
            f"{what} needs slycot, which is not importable here ({exc}); install it with "
            f"'pip install slycot' (LQR, LMI, tuned designs and the other checks work without it)"
        ) from None
    return slycot
