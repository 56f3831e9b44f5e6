"""Fault injection for the harness's tests, loaded in each run through QUADPLAN_RUN_HOOK=run_hooks:crash."""

import os
import signal


def crash(spec: dict) -> None:
    """Kill the run's process (SIGSEGV) when its planner is $CRASH_PLANNER."""
    if spec["planner"].split(":")[0] == os.environ.get("CRASH_PLANNER"):
        os.kill(os.getpid(), signal.SIGSEGV)
