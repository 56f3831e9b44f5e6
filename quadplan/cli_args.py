"""Command-line option helpers shared by cli.py and commands.py (the world, robot and query options), so
neither imports the other."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .errors import ConfigError

MAPS_DIR = Path(__file__).resolve().parent.parent / "maps"


def _vec3(text: str, what: str) -> np.ndarray:
    parts = [p for p in text.replace(" ", ",").split(",") if p]
    try:
        v = np.array([float(p) for p in parts])
    except ValueError:
        raise ConfigError(f"{what} {text!r}: expected three numbers like 1.0,2.0,3.0") from None
    if v.shape != (3,):
        raise ConfigError(f"{what} {text!r}: expected three numbers like 1.0,2.0,3.0, got {len(v)}")
    if not np.all(np.isfinite(v)):
        raise ConfigError(f"{what} {text!r}: expected three finite numbers")
    return v


def robot_from_args(args):
    """Robot from --robot SX,SY,SZ (full size, m) and --margin M (m)."""
    from .world import Robot

    size = _vec3(args.robot, "--robot") if args.robot else np.array(Robot().size)
    if np.any(size <= 0):
        raise ConfigError(f"--robot {args.robot!r}: sizes must be > 0 m")
    if not np.isfinite(args.margin) or args.margin < 0:
        raise ConfigError(f"--margin {args.margin}: must be a number >= 0 m")
    return Robot(tuple(size / 2), args.margin)


def query_from_args(args, world):
    """Query from --start/--goal (override the file's), else the world's own."""
    from .world import Query

    if getattr(args, "query", None):
        if args.start is not None or args.goal is not None:
            raise ConfigError("give --query FILE or --start/--goal, not both")
        from .world import load_query

        return load_query(args.query)
    if (args.start is None) != (args.goal is None):
        raise ConfigError("give both --start and --goal, or neither (then the map's own are used)")
    if args.start is not None:
        return Query(_vec3(args.start, "--start"), _vec3(args.goal, "--goal"))
    return world.query


def add_world_options(p: argparse.ArgumentParser) -> None:
    """Robot, margin and query options shared by every command that takes a map."""
    p.add_argument("--robot", metavar="SX,SY,SZ", help="robot box size in m (default 0.10,0.10,0.05)")
    p.add_argument("--margin", type=float, default=0.25, help="safety margin in m (default 0.25)")
    p.add_argument("--start", metavar="X,Y,Z", help="start position in m (overrides the map's)")
    p.add_argument("--goal", metavar="X,Y,Z", help="goal position in m (overrides the map's)")
    p.add_argument("--query", metavar="FILE", help="a start/goal file ('start x y z' / 'goal x y z' lines)")
    p.add_argument("--clip", action="store_true", help="clip boxes that stick out of the boundary")
