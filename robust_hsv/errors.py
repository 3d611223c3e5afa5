"""Exceptions raised by robust_hsv; each subclasses a builtin so callers can catch either."""

__all__ = ["PlantDataError", "ScheduleError", "InputError"]


class PlantDataError(ValueError):
    """A plant data folder is missing a file or block, or holds a malformed value.

    The message names the file, the block and what was expected.
    """

    def __init__(self, path, block, problem):
        self.path = str(path)
        self.block = block
        self.problem = problem
        where = f"{self.path}" + (f" [{block}]" if block else "")
        super().__init__(f"{where}: {problem}")


class ScheduleError(ValueError):
    """A flight condition or alpha0 outside what the plant data holds (no extrapolation)."""


class InputError(ValueError):
    """A bad argument: the message quotes the value and what was expected."""
