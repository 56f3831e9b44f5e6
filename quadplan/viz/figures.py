"""The report's figures, from result objects: world + tree + path, trajectory + corridor, v/a/j profiles with
limits, and tracking (reference vs flown, error, rotor commands with saturation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._lazy import lazy

STYLE = {"path": "#d62728", "raw": "#ff9896", "tree": "#7f7f7f", "traj": "#1f77b4", "ref": "#2ca02c",
         "flown": "#1f77b4", "corridor": "#17becf", "start": "#2ca02c", "goal": "#9467bd"}
AXES = ("x", "y", "z")
PLOT_POINTS = 1500  # samples per time-series line: more than the ~1000 pixels a line spans at 120 dpi


def _stride(n: int) -> int:
    return max(1, -(-n // PLOT_POINTS))


def _box_faces(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    idx = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    return [v[i] for i in idx]


def box_faces(lo: np.ndarray, hi: np.ndarray, colors: np.ndarray, alpha: float) -> tuple[list, list]:
    """The six faces (4 vertices each) of every box lo, hi (n, 3) and their RGBA colours (colors (n, 3))."""
    faces, rgba = [], []
    for a, b, c in zip(lo, hi, colors, strict=True):
        f = _box_faces(a, b)
        faces += f
        rgba += [(*c, alpha)] * len(f)
    return faces, rgba


def draw_world(ax, world, alpha: float = 0.35, boxes: bool = True):
    """Obstacle boxes in the map's colours (boxes=False: the axes only) and the bounds, equal axis scaling."""
    Poly3DCollection = lazy.mplot3d_art3d.Poly3DCollection

    if boxes and len(world.lo):
        faces, colors = box_faces(np.maximum(world.lo, world.bounds_lo), np.minimum(world.hi, world.bounds_hi),
                                  world.colors, alpha)
        ax.add_collection3d(Poly3DCollection(faces, facecolors=colors, edgecolors=(0, 0, 0, 0.15), linewidths=0.3))
    lo, hi = world.bounds_lo, world.bounds_hi
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-6)))
    ax.set_xlabel("x (m)", labelpad=8)
    ax.set_ylabel("y (m)", labelpad=8)
    ax.set_zlabel("z (m)", labelpad=4)


def _mark_ends(ax, path, three_d=True):
    kw = dict(s=40, depthshade=False) if three_d else dict(s=40)
    pts = (path[0], path[-1]) if three_d else (path[0, :2], path[-1, :2])
    ax.scatter(*pts[0], color=STYLE["start"], label="start", zorder=5, **kw)
    ax.scatter(*pts[1], color=STYLE["goal"], label="goal", zorder=5, **kw)


def plot_world_tree_path(world, plan_result, title: str | None = None):
    """The report's 'RRT* Tree and Path' figure: boxes, the planner's tree, raw and simplified path."""
    plt = lazy.pyplot  # matplotlib chooses its backend (Agg without a display); no use() here

    fig = plt.figure(figsize=(9, 7))
    ax = fig.add_subplot(projection="3d")
    draw_world(ax, world)
    pr = plan_result
    if pr.tree_vertices is not None and len(pr.tree_edges):
        v, e = pr.tree_vertices, pr.tree_edges
        seg = np.full((len(e), 3, 3), np.nan)  # every edge as (a, b, NaN): one polyline, one path to project
        seg[:, 0], seg[:, 1] = v[e[:, 0]], v[e[:, 1]]
        ax.plot(*seg.reshape(-1, 3).T, color=STYLE["tree"], lw=0.2, alpha=0.25, label=f"tree ({len(v)} vertices)",
                rasterized=True)
    if len(pr.raw_path):
        ax.plot(*pr.raw_path.T, color=STYLE["raw"], lw=1.2, label=f"raw path {pr.raw_length:.1f} m")
        ax.plot(*pr.path.T, color=STYLE["path"], lw=2.5, marker="o", ms=3,
                label=f"simplified path {pr.length:.1f} m")
        _mark_ends(ax, pr.path)
    ax.set_title(title or f"{pr.planner} tree and path ({pr.status}, {pr.time:.2f} s)")
    ax.legend(loc="upper left", fontsize=8)
    fig.subplots_adjust(0.0, 0.02, 1.0, 0.95)
    return fig


def plot_top_down(world, plan_result=None, trajectory_result=None, flight=None, title: str | None = None):
    """Top-down view: box footprints (darker = taller), path, trajectory and flown track."""
    plt = lazy.pyplot

    fig, ax = plt.subplots(figsize=(8, 8 * world.extent[1] / max(world.extent[0], 1e-9) * 0.9 + 1))
    if len(world.lo):  # every footprint in one collection (a Rectangle each cost ~0.6 ms: 0.7 s for a city)
        zmax = max(world.extent[2], 1e-9)
        alpha = np.minimum(0.25 + 0.6 * (np.minimum(world.hi[:, 2], world.bounds_hi[2]) - world.bounds_lo[2]) / zmax,
                           0.9)
        (x0, y0), (x1, y1) = world.lo[:, :2].T, world.hi[:, :2].T
        corners = np.stack([np.stack(c, axis=1) for c in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))], axis=1)
        ax.add_collection(lazy.mpl_collections.PolyCollection(
            corners, facecolors=np.column_stack([world.colors, alpha]), linewidths=0), autolim=False)
    if plan_result is not None and len(plan_result.path):
        ax.plot(*plan_result.path[:, :2].T, color=STYLE["path"], lw=2, marker="o", ms=3, label="path")
        _mark_ends(ax, plan_result.path, three_d=False)
    if trajectory_result is not None and trajectory_result.ok:
        tr = trajectory_result.trajectory
        P = tr.evaluate(np.linspace(0, tr.duration, PLOT_POINTS))
        ax.plot(*P[:, :2].T, color=STYLE["traj"], lw=1.5, label="trajectory")
    if flight is not None:
        ax.plot(*flight.states[::_stride(len(flight.states)), :2].T, color=STYLE["ref"], lw=1, ls="--", label="flown")
    ax.set_xlim(world.bounds_lo[0], world.bounds_hi[0])
    ax.set_ylim(world.bounds_lo[1], world.bounds_hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "top-down view")
    ax.legend(loc="upper right", fontsize=8)
    fig.subplots_adjust(0.1, 0.07, 0.97, 0.95)
    return fig


def plot_trajectory(world, trajectory_result, title: str | None = None, show_corridor: bool = True):
    """The trajectory in 3-D with its corridor boxes and waypoints."""
    plt = lazy.pyplot
    Poly3DCollection = lazy.mplot3d_art3d.Poly3DCollection

    tr = trajectory_result
    fig = plt.figure(figsize=(9, 7))
    ax = fig.add_subplot(projection="3d")
    draw_world(ax, world, alpha=0.25)
    if show_corridor and tr.settings.qp.corridor != "none":
        faces = [f for lo, hi in zip(tr.corridor.lo, tr.corridor.hi, strict=True) for f in _box_faces(lo, hi)]
        ax.add_collection3d(Poly3DCollection(faces, facecolors=(0.09, 0.75, 0.81, 0.04),
                                             edgecolors=(0.09, 0.75, 0.81, 0.35), linewidths=0.4))
    wp = tr.corridor.waypoints
    ax.scatter(*wp.T, color="k", s=8, depthshade=False, label=f"{len(wp)} waypoints")
    if tr.ok:
        P = tr.trajectory.evaluate(np.linspace(0, tr.trajectory.duration, PLOT_POINTS))
        ax.plot(*P.T, color=STYLE["traj"], lw=2, label=f"trajectory {tr.trajectory.duration:.1f} s")
        _mark_ends(ax, P)
    qp = tr.settings.qp
    ax.set_title(title or f"degree {qp.degree}, C{qp.continuity}, {qp.corridor} corridor, {tr.solver}: "
                 f"violation {tr.max_violation_mm:.2g} mm")
    ax.plot([], [], color=STYLE["corridor"], label=f"corridor ({tr.corridor.n_boxes} boxes)")
    ax.legend(loc="upper left", fontsize=8)
    fig.subplots_adjust(0.0, 0.02, 1.0, 0.95)
    return fig


def plot_profiles(trajectory_result, vmax: float | None = None, amax: float | None = None, title=None):
    """Speed, acceleration and jerk magnitude against time, with the limits drawn."""
    plt = lazy.pyplot

    tr = trajectory_result.trajectory
    t = np.linspace(0, tr.duration, PLOT_POINTS)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    vmax = trajectory_result.settings.vmax if vmax is None else vmax
    amax = trajectory_result.settings.amax if amax is None else amax
    for ax, k, name, unit, lim in zip(axes, (1, 2, 3), ("speed", "acceleration", "jerk"),
                                      ("m/s", "m/s²", "m/s³"), (vmax, amax, None), strict=True):
        d = tr.evaluate(t, k)
        ax.plot(t, np.linalg.norm(d, axis=1), color="k", lw=1.5, label=f"|{name}|")
        for j, c in enumerate(("#1f77b4", "#ff7f0e", "#2ca02c")):
            ax.plot(t, d[:, j], lw=0.8, color=c, alpha=0.8, label=AXES[j])
        if lim is not None:
            ax.axhline(lim, color="r", ls="--", lw=1, label="limit")
            ax.axhline(-lim, color="r", ls="--", lw=1)
        # the piece boundaries, full height: one collection, not an axvline (a Line2D) each; like axvline it leaves
        # the y limits alone (vlines would stretch them to 0..1)
        b = tr.breaks[1:-1]
        ax.add_collection(lazy.mpl_collections.LineCollection(
            np.stack([np.column_stack([b, np.zeros_like(b)]), np.column_stack([b, np.ones_like(b)])], axis=1),
            colors="0.85", linewidths=0.5, zorder=0, transform=ax.get_xaxis_transform()), autolim=False)
        ax.set_ylabel(f"{name} ({unit})")
        ax.legend(loc="upper right", fontsize=7, ncol=5)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title or "trajectory derivatives (grey lines: piece boundaries)")
    fig.subplots_adjust(0.09, 0.07, 0.98, 0.95, hspace=0.12)
    return fig


def plot_tracking(flight, title: str | None = None):
    """Reference vs flown position and velocity per axis, error norm, rotor commands with saturation."""
    plt = lazy.pyplot

    f = flight
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    k = _stride(len(f.t))  # the lines at most ~PLOT_POINTS samples (1 kHz flights are far denser than pixels)
    t, ref, x = f.t[::k], f.reference[::k], f.states[::k]
    for j, c in enumerate(("#1f77b4", "#ff7f0e", "#2ca02c")):
        axes[0].plot(t, ref[:, j], color=c, ls="--", lw=1, label=f"{AXES[j]} ref")
        axes[0].plot(t, x[:, j], color=c, lw=1.2, label=f"{AXES[j]} flown")
        axes[1].plot(t, ref[:, 3 + j], color=c, ls="--", lw=1)
        axes[1].plot(t, x[:, 3 + j], color=c, lw=1.2, label=f"v{AXES[j]}")
    axes[0].set_ylabel("position (m)")
    axes[1].set_ylabel("velocity (m/s)")
    err = np.linalg.norm(f.states[:, :3] - f.reference[:, :3], axis=1)
    axes[2].plot(t, 100 * np.maximum.reduceat(err, np.arange(0, len(err), k)), color="k", lw=1)  # keeps peaks
    axes[2].set_ylabel("error (cm)")
    axes[2].set_title(f"RMSE {100 * f.metrics['rmse']:.2f} cm, max {100 * f.metrics['max_error']:.2f} cm",
                      fontsize=9)
    for i in range(4):
        axes[3].plot(t, f.commands[::k, i], lw=0.8, label=f"rotor {i + 1}")
    if f.saturated.any():
        axes[3].fill_between(f.t, 0, 1, where=f.saturated, transform=axes[3].get_xaxis_transform(),
                             color="r", alpha=0.15, label="saturated")
    # the quadratic model commands rotor speeds (hundreds of rad/s), the linear one the thrust fraction U
    axes[3].set_ylabel("rotor speed (rad/s)" if np.nanmax(f.commands, initial=0.0) > 1.0 + 1e-9 else
                       "rotor command U (0..1)")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7, ncol=6)
    axes[0].set_title(title or f"{f.controller} on {f.vehicle} ({f.gains}): {f.status}")
    fig.subplots_adjust(0.08, 0.05, 0.98, 0.96, hspace=0.18)
    return fig


def save_run_figures(run_result, out: Path, fmt: str = "png", dpi: int = 120,
                     only: tuple[str, ...] | None = None) -> list[Path]:
    """Every figure a run supports (or those named in `only`), written under out; returns the files."""
    plt = lazy.pyplot

    out.mkdir(parents=True, exist_ok=True)
    written = []
    w, p, t, f = run_result.world, run_result.plan, run_result.trajectory, run_result.flight
    makers = []
    if p is not None and len(p.path):
        makers += [("plan_tree_path", lambda: plot_world_tree_path(w, p)),
                   ("top_down", lambda: plot_top_down(w, p, t, f))]
    if t is not None and t.ok:
        makers += [("trajectory", lambda: plot_trajectory(w, t)), ("profiles", lambda: plot_profiles(t))]
    if f is not None:
        makers.append(("tracking", lambda: plot_tracking(f)))
    for name, make in makers:
        if only is not None and name not in only:
            continue
        fig = make()
        path = out / f"{name}.{fmt}"
        # zlib level 1 for PNG: ~40 % less encoding CPU than Pillow's default 6, files ~1 % larger
        fig.savefig(path, dpi=dpi, **({"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}))
        plt.close(fig)
        written.append(path)
    return written
