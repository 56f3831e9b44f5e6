"""Flight animation rendered after simulation: the world, the drone box at its attitude, trail and reference.
MP4 through the ffmpeg of the imageio-ffmpeg wheel, or GIF (Pillow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import STYLE, draw_world


def _box_edges(p, q, h):
    w, x, y, z = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    s = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    c = p + s @ R.T
    pairs = [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)]
    return np.array([[c[a], c[b]] for a, b in pairs])


def animate_flight(world, flight, path: Path, *, speedup: float = 10.0, fps: int = 20, robot_scale: float = 1.0,
                   half_extents=(0.05, 0.05, 0.025), dpi: int = 90) -> tuple[Path, int]:
    """Write an animation of the flight at `speedup` x real time; returns (file, frame count).

    The drone is drawn `robot_scale` times its size (it is tiny at map scale). .mp4 or .gif by extension."""
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    path = Path(path)
    t = flight.t
    frame_dt = speedup / fps
    times = np.arange(0.0, t[-1] + 1e-9, frame_dt)
    idx = np.minimum(np.searchsorted(t, times), len(t) - 1)
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    draw_world(ax, world, alpha=0.25)
    ax.plot(*flight.reference[:, :3].T, color=STYLE["ref"], lw=1, ls="--", label="reference")
    (trail,) = ax.plot([], [], [], color=STYLE["flown"], lw=1.5, label="flown")
    h = np.asarray(half_extents) * robot_scale
    body = Line3DCollection(_box_edges(flight.states[0, :3], flight.states[0, 6:10], h), colors="k", linewidths=1.5)
    ax.add_collection3d(body)
    label = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)
    ax.legend(loc="upper right", fontsize=8)

    def update(i):
        k = idx[i]
        s = flight.states[: k + 1]
        trail.set_data(s[:, 0], s[:, 1])
        trail.set_3d_properties(s[:, 2])
        body.set_segments(_box_edges(flight.states[k, :3], flight.states[k, 6:10], h))
        label.set_text(f"t = {t[k]:5.1f} s ({speedup:g} x)")
        return trail, body, label

    anim = animation.FuncAnimation(fig, update, frames=len(idx), interval=1000 / fps, blit=False)
    if path.suffix.lower() == ".mp4":
        import imageio_ffmpeg
        import matplotlib

        matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        writer = animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = animation.PillowWriter(fps=fps)
    anim.save(path, writer=writer, dpi=dpi)
    plt.close(fig)
    return path, len(idx)
