"""Flight animation rendered after simulation: the world, the quadrotor's body (X-configuration arms and rotor
discs at the vehicle's real arm length, optionally scaled up for visibility) at its attitude from the flight,
the reference as a faint ghost at the same instant, the flown trail, and a fixed or a follow camera.
MP4 through the ffmpeg of the imageio-ffmpeg wheel, or GIF (Pillow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._lazy import lazy
from ..flight import load_vehicle
from ..world.fcl_scene import quat_to_matrix
from .figures import STYLE, box_faces, draw_world


def quad_segments(p, q, arm: float, scale: float = 1.0, rotor_points: int = 16) -> np.ndarray:
    """Line segments (k, 2, 3) m of a quadrotor at position p with attitude q (w, x, y, z): two arms of length
    `arm` from the centre to each rotor (X configuration), a rotor disc of radius 0.45 arm at each tip, and a
    short nose along body x; all `scale` times the real size."""
    R = quat_to_matrix(q)
    a = arm * scale
    tips = np.array([[1, 1, 0], [-1, -1, 0], [1, -1, 0], [-1, 1, 0]]) * (a / np.sqrt(2))
    segs = [[tips[0], tips[1]], [tips[2], tips[3]], [[0, 0, 0], [0.6 * a, 0, 0]]]
    ang = np.linspace(0, 2 * np.pi, rotor_points + 1)
    ring = 0.45 * a * np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
    for tip in tips:
        c = tip + ring
        segs += [[c[i], c[i + 1]] for i in range(rotor_points)]
    S = np.asarray(segs, float)
    return p + S @ R.T


VISIBLE_FRACTION = 0.05  # the drawn quadrotor spans this fraction of the map's largest extent by default


def default_body_scale(world, arm: float) -> float:
    """How many times its real size the quadrotor is drawn at map scale: its span (2 arm) is VISIBLE_FRACTION of
    the map's largest extent, never below 1 (at scale 1 a Tello is 3 pixels across in a 20 m map: the demo's
    videos showed a dot)."""
    return max(1.0, VISIBLE_FRACTION * float(np.max(world.extent)) / (2.0 * float(arm)))


class FlightAnimator:
    """The animation's figure and its per-frame update (shared by animate_flight and tests): frame(k) draws
    the flight's step k; image() returns the rendered RGBA pixels."""

    def __init__(self, world, flight, *, arm: float | None = None, robot_scale: float = 1.0,
                 follow: float | None = None, speedup: float = 10.0, dpi: int = 90):
        plt = lazy.pyplot
        Line3DCollection = lazy.mplot3d_art3d.Line3DCollection

        if arm is None:
            arm = load_vehicle(flight.vehicle or "tello").arm
        self.flight, self.arm, self.scale, self.follow, self.speedup = flight, arm, robot_scale, follow, speedup
        self.fig = plt.figure(figsize=(8, 6), dpi=dpi)
        ax = self.ax = self.fig.add_subplot(projection="3d")
        draw_world(ax, world, alpha=0.25, boxes=not follow)
        self.world, self.walls = world, None
        if follow:  # matplotlib's 3-D axes draw past their limits: the boxes are cut to the window every frame
            Poly3DCollection = lazy.mplot3d_art3d.Poly3DCollection

            self.walls = Poly3DCollection([], edgecolors=(0, 0, 0, 0.15), linewidths=0.3)
            ax.add_collection3d(self.walls)
        clip = {"axlim_clip": True} if follow else {}  # lines: points outside the window are not drawn
        ax.plot(*flight.reference[:, :3].T, color=STYLE["ref"], lw=1, ls="--", label="reference", **clip)
        (self.trail,) = ax.plot([], [], [], color=STYLE["flown"], lw=1.5, label="flown", **clip)
        level = np.array([1.0, 0.0, 0.0, 0.0])
        self.ghost = Line3DCollection(quad_segments(flight.reference[0, :3], level, arm, robot_scale),
                                      colors=STYLE["ref"], linewidths=1.0, alpha=0.35, label="reference (ghost)")
        self.body = Line3DCollection(quad_segments(flight.states[0, :3], flight.states[0, 6:10], arm, robot_scale),
                                     colors="k", linewidths=1.6, label="quadrotor")
        ax.add_collection3d(self.ghost)
        ax.add_collection3d(self.body)
        self.label = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)
        ax.legend(loc="upper right", fontsize=8)
        self.fig.subplots_adjust(0.0, 0.02, 1.0, 0.98)

    def frame(self, k: int):
        f = self.flight
        s = f.states[: k + 1]
        p = f.states[k, :3]
        self.trail.set_data(s[:, 0], s[:, 1])
        self.trail.set_3d_properties(s[:, 2])
        self.body.set_segments(quad_segments(p, f.states[k, 6:10], self.arm, self.scale))
        self.ghost.set_segments(quad_segments(f.reference[k, :3], (1.0, 0.0, 0.0, 0.0), self.arm, self.scale))
        if self.follow:  # a cube of side `follow` m around the drone, equal axes
            r = self.follow / 2
            self.ax.set_xlim(p[0] - r, p[0] + r)
            self.ax.set_ylim(p[1] - r, p[1] + r)
            self.ax.set_zlim(p[2] - r, p[2] + r)
            self.ax.set_box_aspect((1, 1, 1))
            self._cut_walls(p - r, p + r)
        self.label.set_text(f"t = {f.t[k]:5.1f} s ({self.speedup:g} x)")
        return self.trail, self.body, self.ghost, self.label

    def _cut_walls(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Draw each box's part inside the window lo..hi (a box cut by a box is a box; empty parts dropped)."""
        w = self.world
        a = np.maximum(np.maximum(w.lo, w.bounds_lo), lo)
        b = np.minimum(np.minimum(w.hi, w.bounds_hi), hi)
        keep = np.all(b > a, axis=1)
        faces, colors = box_faces(a[keep], b[keep], w.colors[keep], 0.25)
        self.walls.set_verts(faces)
        self.walls.set_facecolor(colors if colors else (0, 0, 0, 0))

    def image(self) -> np.ndarray:
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba()).copy()

    def close(self) -> None:
        plt = lazy.pyplot

        plt.close(self.fig)


def animate_flight(world, flight, path: Path, *, speedup: float = 10.0, fps: int = 20, robot_scale: float = 1.0,
                   half_extents=(0.05, 0.05, 0.025), dpi: int = 90, follow: float | None = None,
                   arm: float | None = None) -> tuple[Path, int]:
    """Write an animation of the flight at `speedup` x real time (1: real time); returns (file, frame count).

    The quadrotor is drawn at the vehicle's arm length (`arm`, default from the flight's vehicle preset) times
    `robot_scale` (it is tiny at map scale). follow (m): a follow camera of that size instead of the whole map.
    half_extents (m) is accepted and not used. .mp4 or .gif by extension."""
    animation = lazy.mpl_animation

    path = Path(path)
    t = flight.t
    if not speedup > 0:
        raise ValueError(f"speed-up {speedup}: must be > 0")
    times = np.arange(0.0, t[-1] + 1e-9, speedup / fps)
    idx = np.minimum(np.searchsorted(t, times), len(t) - 1)
    anim_state = FlightAnimator(world, flight, arm=arm, robot_scale=robot_scale, follow=follow, speedup=speedup,
                                dpi=dpi)
    anim = animation.FuncAnimation(anim_state.fig, lambda i: anim_state.frame(int(idx[i])), frames=len(idx),
                                   interval=1000 / fps, blit=False)
    if path.suffix.lower() == ".mp4":
        import imageio_ffmpeg
        matplotlib = lazy.matplotlib

        matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        writer = animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = animation.PillowWriter(fps=fps)
    anim.save(path, writer=writer, dpi=dpi)
    anim_state.close()
    return path, len(idx)
