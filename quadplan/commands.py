"""Stage commands of the CLI (plan, traj, fly, run, ...), registered on the main parser."""

from __future__ import annotations


def register(sub) -> None:
    """Add the stage subcommands to the `quadplan` parser."""
