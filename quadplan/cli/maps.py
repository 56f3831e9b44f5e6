"""`quadplan maps list|check|convert`: the shipped maps, a world file's report (bounds, occupancy, start/goal
validity, whether the free space connects them) and text <-> JSON conversion."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..outputs import check_output_file, json_text
from ..world import check_query, load_world, save_world
from ..world.freespace import reachability
from ..world.model import occupancy
from .args import MAPS_DIR, query_from_args, robot_from_args, shipped_or_path


def _cmd_maps_list(args) -> int:
    for path in sorted(MAPS_DIR.glob("*.txt")) + sorted(MAPS_DIR.glob("*.json")):
        w = load_world(path)
        print(f"{path.name:14s} {w.n_boxes:5d} boxes  bounds {_fmt(w.bounds_lo)} - {_fmt(w.bounds_hi)}"
              f"  {'start/goal' if w.query is not None else 'no start/goal'}")
    return 0


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


def _cmd_maps_check(args) -> int:
    robot = robot_from_args(args)
    reports = []
    infeasible = 0
    for f in map(shipped_or_path, args.files):
        w = load_world(f, clip=args.clip)
        query = query_from_args(args, w)
        cq = None if query is None else check_query(w, robot, query)  # the query first (the quick verdict)
        vol, how = occupancy(w)
        rep = {"file": str(f), "boxes": w.n_boxes, "bounds": [list(w.bounds_lo), list(w.bounds_hi)],
               "occupied_fraction": round(vol / float(np.prod(w.extent)), 6), "occupancy_method": how,
               "warnings": list(w.warnings)}
        lines = [f"{f}: {w.n_boxes} boxes, bounds {_fmt(w.bounds_lo)} - {_fmt(w.bounds_hi)}, "
                 f"occupied {100 * rep['occupied_fraction']:.2f} %" + ("" if how == "exact" else f" ({how})")]
        lines += [f"  warning: {m}" for m in w.warnings]
        if query is None:
            lines.append("  no start/goal in the file (give --start/--goal to check one)")
        else:
            for e in (cq.start, cq.goal):
                lines.append("  " + e.describe())
                rep[e.name] = {"original": list(e.original), "position": list(e.position),
                               "repaired": e.repaired, "moved_m": e.moved}
            t0 = time.perf_counter()
            r = reachability(w, robot, cq.start.position, cq.goal.position)
            rep.update(free_boxes=r.boxes, connected=r.connected, connecting_margin=r.connecting_margin,
                       pinch=r.pinch, decomposition_time=time.perf_counter() - t0)
            if r.connected:
                lines.append(f"  {r.describe()}")
            else:
                infeasible += 1
                lines.append(f"  INFEASIBLE: {r.describe()}")
        reports.append(rep)
        if not args.json:
            print("\n".join(lines))
    if args.json:
        print(json_text(reports), end="")
    return 1 if infeasible else 0


def _cmd_maps_convert(args) -> int:
    src, dst = Path(args.input), Path(args.output)
    if src.resolve() == dst.resolve():
        raise ConfigError(f"{dst}: the output would overwrite the input; choose another name")
    check_output_file(dst, "the output world")
    if dst.suffix.lower() not in (".txt", ".json"):
        raise ConfigError(f"{dst}: the output's extension picks the format: .txt (the course text format) or .json "
                          f"(flightsim), not {dst.suffix or 'none'!r}")
    w = load_world(src, clip=args.clip)
    save_world(w, dst)
    print(f"wrote {dst} ({w.n_boxes} boxes)")
    return 0
