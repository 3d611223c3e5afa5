"""Run a native routine in a forked child process under a time limit, telling its own failures from bugs.

Fortran code cannot be interrupted from a thread; a child process can be
killed. Used by the slycot backend (synthesis) and by the H-infinity norm
(analysis), so it lives below both.
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import traceback

__all__ = ["SlycotTimeout", "SlycotFailure", "SlycotCrash", "run_with_timeout"]


class SlycotTimeout(RuntimeError):
    """A slycot routine ran past its time limit and was stopped."""


class SlycotFailure(RuntimeError):
    """A slycot routine returned an error; ``info`` holds its code and the message what it means."""

    def __init__(self, routine, info, detail):
        self.routine, self.info = routine, info
        super().__init__(f"{routine} info={info}: {detail}")


class SlycotCrash(RuntimeError):
    """The child process running a slycot routine died without an answer (a crash inside the Fortran code)."""


def _is_solver_failure(exc) -> bool:
    """The solver's own failure (not admissible, not converged: slycot's info > 0), as opposed to a bug."""
    if isinstance(exc, SlycotFailure):
        return True
    try:
        import slycot.exceptions as se  # optional at import time: slycot is needed by the H-infinity methods only
    except ImportError:  # pragma: no cover
        return False
    return isinstance(exc, se.SlycotArithmeticError)


def _child(conn, fn, args, kwargs):
    try:
        conn.send(("ok", fn(*args, **kwargs)))
    except BaseException as exc:  # sent back whole; the parent decides
        info = getattr(exc, "info", None)
        try:
            pickle.loads(pickle.dumps(exc))  # some (slycot's own) pickle but do not unpickle
            obj = exc
        except Exception:  # an exception that does not pickle travels as its name and message
            obj = None
        conn.send(("err", (type(exc).__name__, str(exc), info, _is_solver_failure(exc), obj, traceback.format_exc())))
    finally:
        conn.close()


def run_with_timeout(fn, *args, timeout: float = 30.0, **kwargs):
    """Run ``fn(*args, **kwargs)`` in a forked child; raise :class:`SlycotTimeout` past ``timeout`` seconds.

    Fortran code cannot be interrupted from a thread; a child process can be killed. Only the solver's own
    failures come back as :class:`SlycotFailure` (slycot's arithmetic errors, info > 0) or :class:`SlycotCrash`
    (the child died); anything else raised in the child -- a shape error, a wrong argument, slycot's
    parameter errors -- is a bug and is raised again in the parent as itself, with the child's traceback.
    """
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_child, args=(child, fn, args, kwargs), daemon=True)
    p.start()
    child.close()
    try:
        if not parent.poll(timeout):
            raise SlycotTimeout(f"{getattr(fn, '__name__', fn)} did not finish in {timeout:g} s and was stopped")
        kind, payload = parent.recv()
    except EOFError:
        raise SlycotCrash(f"{getattr(fn, '__name__', fn)} died without an answer (exit code {p.exitcode})") from None
    finally:
        if p.is_alive():
            p.kill()
        p.join(1.0)
        parent.close()
    if kind == "err":
        name, msg, info, solver_failure, obj, tb = payload
        if solver_failure:
            if isinstance(obj, SlycotFailure):
                raise obj
            raise SlycotFailure(getattr(fn, "__name__", "slycot"), info, msg)
        if isinstance(obj, BaseException):
            raise obj from _ChildTraceback(tb)
        raise RuntimeError(f"{name} in {getattr(fn, '__name__', fn)}: {msg}") from _ChildTraceback(tb)
    return payload


class _ChildTraceback(Exception):
    """The traceback of the child process, shown under an exception raised again in the parent."""

    def __str__(self):
        return "\n" + self.args[0]
