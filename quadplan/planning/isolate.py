"""Run a native planner where its crash is survivable: in a forked child whose death is a status, not ours.

OMPL's planners are C++; a planner that dereferences a null pointer (AORRTC 2.0.1 on large worlds: see
`crash_note`) kills the process it runs in. `call_isolated(fn, ...)` runs fn in a fork (it inherits the loaded
modules and compiled kernels, so it costs a few ms), sends its result back pickled through a pipe, and turns
a child killed by a signal into `NativeCrash`. A fork also gives every seeded solve a fresh OMPL RNG (the
parent never samples), so a seed takes effect on every call, not only the first in a process.
"""

from __future__ import annotations

import os
import pickle
import signal

from ..errors import PlanningError, QuadplanError


class NativeCrash(PlanningError):
    """The native solve died (a signal, or an exit without a result)."""

    def __init__(self, message: str, signal_name: str | None):
        super().__init__(message)
        self.signal_name = signal_name


def _read_all(fd: int) -> bytes:
    chunks = []
    while True:
        b = os.read(fd, 1 << 20)
        if not b:
            return b"".join(chunks)
        chunks.append(b)


def _child(wfd: int, fn, args, kwargs) -> None:
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends the child at once; the parent reports it
        try:
            payload = ("ok", fn(*args, **kwargs))
        except QuadplanError as e:
            payload = ("error", type(e), str(e))
        view = memoryview(pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL))
        while view:
            view = view[os.write(wfd, view):]
    except BaseException:  # noqa: BLE001  (no result: the parent reports an exit without one)
        code = 3
    os._exit(code)


def call_isolated(fn, *args, **kwargs):
    """fn(*args, **kwargs) in a forked child: its return value, its QuadplanError re-raised, or NativeCrash
    when it dies. Where fork is not available (Windows) fn runs here."""
    if not hasattr(os, "fork"):
        return fn(*args, **kwargs)
    rfd, wfd = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover (the child's coverage is not collected)
        os.close(rfd)
        _child(wfd, fn, args, kwargs)
    os.close(wfd)
    try:
        data = _read_all(rfd)
        _, status = os.waitpid(pid, 0)
    except BaseException:
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except OSError:
            pass
        raise
    finally:
        os.close(rfd)
    if os.WIFSIGNALED(status):
        sig = signal.Signals(os.WTERMSIG(status)).name
        raise NativeCrash(f"the native solve was killed by {sig}", sig)
    if not data:
        raise NativeCrash(f"the native solve exited (status {os.WEXITSTATUS(status)}) without a result", None)
    payload = pickle.loads(data)
    if payload[0] == "error":
        raise payload[1](payload[2])
    return payload[1]


def crash_note(planner: str, signal_name: str | None) -> str:
    """What a user should know of a planner's crash (the known upstream causes named)."""
    how = f"was killed by {signal_name}" if signal_name else "exited without a result"
    note = f"{planner} crashed inside OMPL (its solve {how}; this process went on)"
    if planner == "AORRTC":
        note += (": seen with OMPL 2.0.1's AORRTC on worlds hundreds of metres wide, after its radius search "
                 "finds no vertex ('AOXRRTConnect: Failed to find any neighbours for a state'; findNeighbour "
                 "takes that radius as a single-precision float; AORRTC segfaults are reported upstream in "
                 "ompl/ompl#1282 and fixed in its VAMP original, KavrakiLab/vamp#79); use another planner, "
                 "e.g. RRTConnect or RRTstar")
    return note


__all__ = ["NativeCrash", "call_isolated", "crash_note"]
