"""Interactive 3-D (plotly, the `[viz]` extra): the world's boxes, the planner's tree, the path, the corridor, the
trajectory and the flown path of one run, from the same result objects as the matplotlib figures.

Large worlds stay responsive: all boxes are one Mesh3d (8 vertices and 12 triangles per box), the tree and
the corridor one line trace each (segments separated by gaps), so a 1,156-building city is a handful of
traces. `save_html` writes one self-contained file (plotly.js inlined)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._lazy import lazy
from .figures import STYLE

# the 12 triangles of a box over its 8 corners (x fastest): two per face
_TRIANGLES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                       [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
_EDGES = [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)]


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, 8, 3) corners of n boxes, corner k = (x of bit 0, y of bit 1, z of bit 2)."""
    bits = np.array([[(k >> 0) & 1, (k >> 1) & 1, (k >> 2) & 1] for k in range(8)], bool)
    return np.where(bits[None], hi[:, None, :], lo[:, None, :])


def boxes_mesh(lo: np.ndarray, hi: np.ndarray, colors: np.ndarray | None = None, name: str = "obstacles",
               opacity: float = 0.5):
    """All boxes (n, 3) lo/hi as one plotly Mesh3d (colours (n, 3) in 0..1 per box, else grey)."""
    go = lazy.plotly_go

    n = len(lo)
    V = _corners(np.asarray(lo, float), np.asarray(hi, float)).reshape(-1, 3).astype(np.float32)
    T = (_TRIANGLES[None] + 8 * np.arange(n)[:, None, None]).reshape(-1, 3).astype(np.int32)
    c = np.full((n, 3), 0.6) if colors is None else np.asarray(colors, float)
    # one colour per vertex (a box's 8 vertices share it). Not an intensity on a colour scale of the distinct
    # colours: plotly.js builds a scale of at most 256 shades and draws nothing when there are more stops
    # (maps/city.json has 322 colours: "map requires nshades to be at least size 323")
    rgb = np.round(255 * np.clip(c, 0, 1)).astype(int)
    names = [f"rgb({r},{g},{b})" for r, g, b in rgb]
    return go.Mesh3d(x=V[:, 0], y=V[:, 1], z=V[:, 2], i=T[:, 0], j=T[:, 1], k=T[:, 2], name=name,
                     vertexcolor=[v for v in names for _ in range(8)], opacity=opacity, flatshading=True,
                     showlegend=True, hoverinfo="skip")


def _segments_trace(A: np.ndarray, B: np.ndarray, name: str, color: str, width: float = 1.0, opacity=1.0):
    go = lazy.plotly_go

    P = np.full((len(A) * 3, 3), np.nan, dtype=np.float32)  # float32: 0.1 mm at 1 km, half the bytes
    P[0::3], P[1::3] = A, B
    return go.Scatter3d(x=P[:, 0], y=P[:, 1], z=P[:, 2], mode="lines", name=name, opacity=opacity,
                        line=dict(color=color, width=width), hoverinfo="skip", connectgaps=False)


def _line(P: np.ndarray, name: str, color: str, width: float = 4.0, dash: str | None = None, markers=False):
    go = lazy.plotly_go

    P = np.asarray(P, dtype=np.float32)
    return go.Scatter3d(x=P[:, 0], y=P[:, 1], z=P[:, 2], mode="lines+markers" if markers else "lines", name=name,
                        line=dict(color=color, width=width, dash=dash), marker=dict(size=2))


def run_figure(run_result, max_points: int = 3000, max_edges: int = 5000):
    """The run's world, tree, path, corridor, trajectory and flown path as one interactive figure (lines at
    most max_points samples, the tree at most max_edges edges: a random subset, said in its legend)."""
    go = lazy.plotly_go

    w, p, t, f = run_result.world, run_result.plan, run_result.trajectory, run_result.flight
    traces = []
    if w.n_boxes:
        traces.append(boxes_mesh(np.maximum(w.lo, w.bounds_lo), np.minimum(w.hi, w.bounds_hi), w.colors))
    if p is not None:
        if p.tree_vertices is not None and len(p.tree_edges):
            v, e = p.tree_vertices, p.tree_edges
            shown = e if len(e) <= max_edges else e[np.random.default_rng(0).choice(len(e), max_edges, False)]
            what = f"tree ({len(v)} vertices" + (f", {max_edges} of {len(e)} edges shown)" if len(e) > max_edges
                                                  else ")")
            traces.append(_segments_trace(v[shown[:, 0]], v[shown[:, 1]], what, STYLE["tree"], 1, 0.4))
        if len(p.path):
            traces.append(_line(p.path, f"path {p.length:.1f} m", STYLE["path"], 5, markers=True))
    if t is not None and t.ok:
        c = t.corridor
        if t.settings.qp.corridor != "none" and c.n_boxes:
            K = _corners(c.lo, c.hi)
            A = np.concatenate([K[:, a] for a, _ in _EDGES])
            B = np.concatenate([K[:, b] for _, b in _EDGES])
            traces.append(_segments_trace(A, B, f"corridor ({c.n_boxes} boxes)", STYLE["corridor"], 1, 0.6))
        tr = t.trajectory
        traces.append(_line(tr.evaluate(np.linspace(0, tr.duration, max_points)),
                            f"trajectory {tr.duration:.1f} s", STYLE["traj"], 4))
    if f is not None:
        step = max(1, len(f.states) // max_points)
        traces.append(_line(f.states[::step, :3], "flown", STYLE["ref"], 2, dash="dash"))
    ends = _query_ends(run_result)
    for name, point, colour, symbol in (("start", ends[0], "green", "circle"), ("goal", ends[1], "red", "diamond")):
        if point is not None:
            traces.append(go.Scatter3d(x=[point[0]], y=[point[1]], z=[point[2]], mode="markers+text", name=name,
                                       text=[name], textposition="top center",
                                       marker=dict(size=8, color=colour, symbol=symbol)))
    lo, hi = w.bounds_lo, w.bounds_hi
    ext = np.maximum(hi - lo, 1e-9)
    fig = go.Figure(traces)
    fig.update_layout(scene=dict(xaxis=dict(range=[lo[0], hi[0]], title="x (m)"),
                                 yaxis=dict(range=[lo[1], hi[1]], title="y (m)"),
                                 zaxis=dict(range=[lo[2], hi[2]], title="z (m)"),
                                 aspectmode="manual",  # true proportions, the longest side 1: the scene fits
                                 aspectratio=dict(x=ext[0] / ext.max(), y=ext[1] / ext.max(), z=ext[2] / ext.max())),
                      title=run_title(run_result),
                      margin=dict(l=0, r=0, t=40, b=0), legend=dict(x=0, y=1))
    return fig


def _query_ends(run_result):
    """The start and goal (m) to mark: the checked query's own (as given), else the trajectory's or the path's
    ends, else the world's query; None where there is none."""
    q = run_result.query
    if q is not None:
        return np.asarray(q.start.original), np.asarray(q.goal.original)
    t = run_result.trajectory.trajectory if run_result.trajectory is not None and run_result.trajectory.ok else None
    if t is not None:
        return t.evaluate(np.array([0.0]))[0], t.evaluate(np.array([t.duration]))[0]
    if run_result.plan is not None and len(run_result.plan.path):
        return run_result.plan.path[0], run_result.plan.path[-1]
    wq = run_result.world.query
    return (None, None) if wq is None else (np.asarray(wq.start), np.asarray(wq.goal))


def run_title(run_result) -> str:
    """'map1.txt: ok' or 'map1.txt: FAILED at trajectory: <why>' (a failed run must not look like a success)."""
    name = Path(run_result.world.source).name
    if run_result.ok:
        return f"{name}: ok ({', '.join(s for s in ('plan', 'trajectory', 'flight') if getattr(run_result, s))})"
    why = str(run_result.error or "").removeprefix("failed: ")
    return f"{name}: FAILED at {run_result.failed_stage}: {why[:160]}"


_LOADER = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{title}</title></head>
<body style="margin:0"><div id="plot" style="width:100vw;height:100vh"></div>
<script>
// plotly.js, gzip-compressed and base64-encoded (1/3 of its size): unpacked by the browser's own
// DecompressionStream, so the file stays self-contained and works offline
(async () => {{
  const packed = "{packed}";
  const bytes = Uint8Array.from(atob(packed), c => c.charCodeAt(0));
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
  const code = await new Response(stream).text();
  const s = document.createElement("script"); s.text = code; document.head.appendChild(s);
  const fig = {figure};
  Plotly.newPlot("plot", fig.data, fig.layout, {{responsive: true}});
}})();
</script></body></html>
"""


def save_html(fig, path: Path) -> Path:
    """One self-contained HTML file that works offline: the figure's JSON and plotly.js (gzip + base64,
    unpacked in the browser by DecompressionStream; every current browser has it)."""
    import base64
    import gzip
    import html

    get_plotlyjs = lazy.plotly_offline.get_plotlyjs

    path = Path(path)
    packed = base64.b64encode(gzip.compress(get_plotlyjs().encode(), 9, mtime=0)).decode()
    title = html.escape(str(fig.layout.title.text or "quadplan run"))
    path.write_text(_LOADER.format(title=title, packed=packed, figure=fig.to_json()), encoding="utf-8")
    return path
