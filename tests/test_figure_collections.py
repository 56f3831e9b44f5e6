"""viz.figures draws many boxes or boundaries as one collection: the same pixels as one artist each (the former
code, drawn beside it)."""

from __future__ import annotations

import numpy as np


def _pixels(fig):
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def test_top_down_footprints_as_one_collection_are_the_rectangles_pixels():
    """plot_top_down draws every box's footprint in one PolyCollection: the picture a Rectangle per box gave."""
    import matplotlib.pyplot as plt

    from quadplan.viz.figures import plot_top_down
    from quadplan.world import load_world
    from quadplan.world.shipped import shipped_or_path

    world = load_world(shipped_or_path("map2"))
    fig = plot_top_down(world)
    ax = fig.axes[0]
    new = _pixels(fig)
    ax.collections[0].remove()
    zmax = max(world.extent[2], 1e-9)
    for lo, hi, c in zip(world.lo, world.hi, world.colors, strict=True):  # the former drawing, box by box
        a = 0.25 + 0.6 * (min(hi[2], world.bounds_hi[2]) - world.bounds_lo[2]) / zmax
        ax.add_patch(plt.Rectangle(lo[:2], *(hi - lo)[:2], color=c, alpha=min(a, 0.9), lw=0))
    ax.set_xlim(world.bounds_lo[0], world.bounds_hi[0])
    ax.set_ylim(world.bounds_lo[1], world.bounds_hi[1])
    assert np.array_equal(new, _pixels(fig))
    plt.close(fig)


def _former_profiles(tr, vmax, amax):
    """plot_profiles as it was drawn before the collection: an axvline (a Line2D) per piece boundary."""
    import matplotlib.pyplot as plt

    from quadplan.viz.figures import AXES, PLOT_POINTS

    t = np.linspace(0, tr.duration, PLOT_POINTS)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, k, name, unit, lim in zip(axes, (1, 2, 3), ("speed", "acceleration", "jerk"),
                                      ("m/s", "m/s²", "m/s³"), (vmax, amax, None), strict=True):
        d = tr.evaluate(t, k)
        ax.plot(t, np.linalg.norm(d, axis=1), color="k", lw=1.5, label=f"|{name}|")
        for j, c in enumerate(("#1f77b4", "#ff7f0e", "#2ca02c")):
            ax.plot(t, d[:, j], lw=0.8, color=c, alpha=0.8, label=AXES[j])
        if lim is not None:
            ax.axhline(lim, color="r", ls="--", lw=1, label="limit")
            ax.axhline(-lim, color="r", ls="--", lw=1)
        for b in tr.breaks[1:-1]:
            ax.axvline(b, color="0.85", lw=0.5, zorder=0)
        ax.set_ylabel(f"{name} ({unit})")
        ax.legend(loc="upper right", fontsize=7, ncol=5)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title("trajectory derivatives (grey lines: piece boundaries)")
    fig.subplots_adjust(0.09, 0.07, 0.98, 0.95, hspace=0.12)
    return fig


def test_profile_piece_boundaries_as_one_collection_are_the_axvlines_pixels():
    """plot_profiles draws the piece boundaries as one LineCollection: the picture (and y limits) an axvline per
    boundary gave, also when the data reach the limit lines (a collection that autoscales moved them there)."""
    from types import SimpleNamespace

    import matplotlib.pyplot as plt

    from quadplan.trajectory.quintic import quintic_trajectory
    from quadplan.viz.figures import plot_profiles

    traj = quintic_trajectory(np.array([[0, 0, 1.0], [3, 2, 2.0], [0, 4, 1.0], [1, 5, 1.5]]), np.array([3.0, 2, 2.5]))
    t = np.linspace(0, traj.duration, 1500)
    vmax, amax = (float(np.abs(traj.evaluate(t, k)).max()) for k in (1, 2))  # a component at, near, far from a limit
    for lims in ((vmax, amax), (1.02 * vmax, 1.02 * amax), (2 * vmax, 2 * amax)):
        fig = plot_profiles(SimpleNamespace(trajectory=traj, settings=SimpleNamespace(vmax=lims[0], amax=lims[1])))
        ref = _former_profiles(traj, *lims)
        assert [ax.get_ylim() for ax in fig.axes] == [ax.get_ylim() for ax in ref.axes]
        assert np.array_equal(_pixels(fig), _pixels(ref))
        plt.close(fig)
        plt.close(ref)
