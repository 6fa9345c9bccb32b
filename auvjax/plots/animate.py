"""Animated GIFs of runs: oriented hull, virtual target P, LOS point, transition factor.

One frame shows, for every run:

* the vehicle as a hull polygon (``hull_outline`` of :mod:`auvjax._vehicle`) at ``(x, y)`` rotated by
  ``psi`` (1), drawn larger than the true length ``L`` so that it is visible at the
  path's scale (the factor is stated in the legend);
* the virtual target ``P = p(eta)`` (Sec. 2, notes B8) and the LOS point
  ``P + Delta (cos psi_F, sin psi_F)``, the point at the look-ahead distance ``Delta``
  of (6) along the path tangent, which the LOS angle (6) aims the course at;
* below, the transition factor ``f(t)`` of (29) (0 = fully actuated, 1 =
  under-actuated) traced up to the current time, with a gauge bar, and the time.

Runs of a controller without the paper's transition (their record has no ``f``) show
the cross-track error ``y_e(t)`` below instead, and no LOS point of (6) (which is the
paper's guidance, not theirs).

Pure matplotlib (no ``pyplot``): a :class:`~matplotlib.figure.Figure` on an Agg canvas,
animated by :class:`matplotlib.animation.FuncAnimation` and written by
:class:`matplotlib.animation.PillowWriter`. Frames are decimated to at most
``max_frames`` (default 200) at ``fps`` frames per second (default 15) to keep GIFs small.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from .._guidance import look_ahead
from .._path import path_point
from .._userpaths import prepare_out_file, read_npz
from .._vehicle import hull_outline
from ..outputs import atomic_path
from ..controllers.paper import PaperParams, PaperTrajectory, paper_params_in

__all__ = ["animate_runs", "frame_indices", "guidance_points", "load_trajectory",
           "DEFAULT_FPS", "DEFAULT_MAX_FRAMES"]

DEFAULT_FPS = 15
DEFAULT_MAX_FRAMES = 200
#: GIF resolution [dots per inch]; with the 6.4 x 4.8 in figure: 512 x 384 px.
DPI = 80
_FIGSIZE = (6.4, 4.8)


def _a(traj, name):
    return np.asarray(getattr(traj, name), dtype=float)


def load_trajectory(path):
    """Read a ``trajectory.npz`` written by ``auvjax simulate --out DIR``.

    Returns an :class:`auvjax.PaperTrajectory` of NumPy arrays for a run of the paper's
    controller, else a NamedTuple of every array in the file (another controller's
    record). ``ValueError`` if a field that every record has is missing.
    """
    data = read_npz(path)
    if all(k in data for k in PaperTrajectory._fields):
        return PaperTrajectory(**{k: np.asarray(data[k]) for k in PaperTrajectory._fields})
    missing = [k for k in _NEEDED if k not in data]
    if missing:
        raise ValueError(f"{path}: not an auvjax trajectory (missing {', '.join(missing)})")
    return namedtuple("Samples", list(data))(**{k: np.asarray(v) for k, v in data.items()})


#: The fields of a record that :func:`animate_runs` needs (``f`` optional).
_NEEDED = ("t", "x", "y", "psi", "eta", "y_e")


def guidance_points(scenario, eta, params=None):
    """The virtual target P and the LOS point along a run [m].

    Args:
        scenario: the :class:`auvjax.Scenario` (its path).
        eta: path parameters of the target, any shape.
        params: the controller's parameters: the look-ahead (6) is that of their
            :class:`auvjax.PaperParams` (k0, L, abs_eps), by default the paper's with the
            scenario's vehicle.

    Returns:
        ``(P, los)``, two arrays of shape ``eta.shape + (2,)``: ``P = p(eta)`` and
        ``P + Delta (cos psi_F, sin psi_F)`` with ``Delta = 2L - L sat(k0 |c_c|)`` (6).
    """

    eta = np.asarray(eta, dtype=float)
    flat = jnp.asarray(eta.reshape(-1))
    pp = jax.vmap(lambda e: path_point(scenario.path, e))(flat)
    cp = paper_params_in(params) or PaperParams(vehicle=scenario.vehicle)
    Delta = look_ahead(pp.c_c, cp.gains.k0, cp.vehicle.L, cp.abs_eps)
    P = np.stack([np.asarray(pp.x), np.asarray(pp.y)], -1)
    d = np.asarray(Delta)[:, None] * np.stack([np.cos(np.asarray(pp.psi_F)),
                                               np.sin(np.asarray(pp.psi_F))], -1)
    return P.reshape(eta.shape + (2,)), (P + d).reshape(eta.shape + (2,))


def frame_indices(n: int, every: Optional[int] = None,
                  max_frames: int = DEFAULT_MAX_FRAMES) -> np.ndarray:
    """Sample indices of the frames: every ``every``-th of ``n`` samples (default: the
    smallest stride giving at most ``max_frames`` frames), always ending on the last."""
    if n < 1:
        raise ValueError("animate: the trajectory has no samples")
    if every is not None and int(every) < 1:
        raise ValueError(f"animate: --every must be >= 1, got {every}")
    if int(max_frames) < 1:
        raise ValueError(f"animate: max_frames must be >= 1, got {max_frames}")
    if every is None:
        # k frames from a stride: ceil((n - 1) / stride) + 1 (the last sample appended)
        every = max(1, math.ceil((n - 1) / max(int(max_frames) - 1, 1))) if n > 1 else 1
    idx = np.arange(0, n, int(every))
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _path_xy(scenario, etas, n=600):
    lo = min(float(np.min(e)) for e in etas)
    hi = max(float(np.max(e)) for e in etas)
    pad = 0.05 * max(hi - lo, 1.0)
    xs, ys = jax.vmap(scenario.path.point)(jnp.linspace(lo - pad, hi + pad, n))
    return np.asarray(xs), np.asarray(ys)


def _split(trajectories):
    """A list of single-run trajectories; a batched one (leaves ``(k, T)``) is split."""
    runs = []
    for tr in trajectories:
        t = np.asarray(tr.t)
        if t.ndim == 1:
            runs.append(tr)
        elif t.ndim == 2:
            runs += [type(tr)(*[np.asarray(a)[i] for a in tr]) for i in range(t.shape[0])]
        else:
            raise ValueError(f"animate: trajectory leaves must be 1-D or 2-D, got t.shape={t.shape}")
    return runs


def animate_runs(trajectories: Sequence, scenario, out, fps: int = DEFAULT_FPS,
                 every: Optional[int] = None, max_frames: int = DEFAULT_MAX_FRAMES,
                 hull_length: Optional[float] = None, labels: Optional[Sequence[str]] = None,
                 title: Optional[str] = None, params=None, progress: bool = False) -> dict:
    """Write an animated GIF of one or several runs of ``scenario`` (atomically:
    :func:`auvjax.outputs.atomic_path`).

    Args:
        trajectories: a list of :class:`auvjax.PaperTrajectory` (NumPy or JAX arrays, needs
            ``t, x, y, psi, eta, y_e`` and ``f``, or any flat record with those fields:
            without ``f``, y_e is drawn instead); a batched trajectory (leaves ``(k, T)``, e.g. from
            :func:`auvjax.batch_trajectories`) counts as ``k`` runs. All runs share the
            first run's time samples (frame ``j`` shows every run at the same index).
        scenario: the :class:`auvjax.Scenario` they ran (path, L, k0).
        out: the ``.gif`` file to write (parent directories are created).
        fps: frames per second of the GIF.
        every: use every ``every``-th saved sample as a frame (default: the stride that
            gives at most ``max_frames`` frames).
        max_frames: bound on the number of frames when ``every`` is None.
        hull_length: drawn hull length [m]; default ``max(L, 6 % of the scene)``.
        labels: one legend label per run (default "run i"); shown for up to 8 runs.
        title: figure title.
        params: the controller's parameters, for the LOS point (:func:`guidance_points`).
        progress: a progress bar over the frames drawn.

    Returns:
        ``{"path", "frames", "fps", "every", "hull_scale", "runs", "size"}``
        (``size`` = (width, height) in pixels).
    """
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon, Rectangle

    out = prepare_out_file(out, suffix=".gif")
    if int(fps) < 1:
        raise ValueError(f"animate: --fps must be >= 1, got {fps}")
    runs = _split(list(trajectories))
    if not runs:
        raise ValueError("animate: no trajectories given")
    n = min(int(np.shape(r.t)[0]) for r in runs)
    idx = frame_indices(n, every, max_frames)
    t = _a(runs[0], "t")[:n]
    X = np.stack([_a(r, "x")[:n] for r in runs])
    Y = np.stack([_a(r, "y")[:n] for r in runs])
    PSI = np.stack([_a(r, "psi")[:n] for r in runs])
    paper = all("f" in getattr(r, "_fields", ("f",)) for r in runs)
    F = np.stack([_a(r, "f" if paper else "y_e")[:n] for r in runs])
    ETA = np.stack([_a(r, "eta")[:n] for r in runs])
    P, LOS = guidance_points(scenario, ETA, params)
    px, py = _path_xy(scenario, list(ETA))

    L = float(np.asarray(scenario.vehicle.L))
    if not paper:  # no LOS point of (6) for another controller's guidance
        LOS = np.full_like(LOS, np.nan)
    allx = np.concatenate([px, X.ravel(), LOS[..., 0].ravel()])
    ally = np.concatenate([py, Y.ravel(), LOS[..., 1].ravel()])
    allx, ally = allx[np.isfinite(allx)], ally[np.isfinite(ally)]
    extent = max(np.ptp(allx), np.ptp(ally), 1e-6)
    Ld = float(hull_length) if hull_length is not None else max(L, 0.06 * extent)
    scale = Ld / L
    hull_xy = hull_outline(Ld)
    k = len(runs)
    many = k > 8
    colors = [f"C{i % 10}" for i in range(k)]

    fig = Figure(figsize=_FIGSIZE, dpi=DPI)
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, 1, height_ratios=(4.0, 1.0), hspace=0.35,
                          left=0.11, right=0.97, top=0.92, bottom=0.09)
    ax = fig.add_subplot(gs[0])
    axf = fig.add_subplot(gs[1])
    ax.plot(px, py, "k--", lw=0.9, label="reference path")
    margin = 0.05 * extent
    ax.set_xlim(allx.min() - margin, allx.max() + margin)
    ax.set_ylim(ally.min() - margin, ally.max() + margin)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.set_title(title or ("path following" if k == 1 else f"{k} runs"), fontsize=9, loc="right")

    trails, hulls, targets, loss, links = [], [], [], [], []
    for i in range(k):
        lab = None if many else (labels[i] if labels else (f"run {i}" if k > 1 else "vehicle path"))
        trails.append(ax.plot([], [], color=colors[i], lw=1.0 if many else 1.4,
                              alpha=0.6 if many else 1.0, label=lab)[0])
        hp = Polygon(hull_xy, closed=True, fc=colors[i] if k > 1 else "C1", ec="k", lw=0.5,
                     zorder=5, label=(f"hull, drawn {scale:.3g}x true L = {L:g} m"
                                      if i == 0 else None))
        ax.add_patch(hp)
        hulls.append(hp)
        targets.append(ax.plot([], [], "o", color="C2", ms=4, zorder=6,
                               label="virtual target P" if i == 0 else None)[0])
        loss.append(ax.plot([], [], "^", color="C3", ms=4, zorder=6,
                            label=r"LOS point P + $\Delta$ t$_F$" if i == 0 and paper
                            else None)[0])
        links.append(ax.plot([], [], color="C3", lw=0.6, alpha=0.7)[0])
    ax.legend(loc="best", fontsize=6, framealpha=0.8)

    axf.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    if paper:
        axf.set_ylim(-0.05, 1.05)
    else:
        lo_, hi_ = float(np.min(F)), float(np.max(F))
        pad_ = 0.05 * max(hi_ - lo_, 1e-6)
        axf.set_ylim(lo_ - pad_, hi_ + pad_)
    axf.set_xlabel("t [s]", fontsize=8)
    axf.set_ylabel("f(t) (29)" if paper else "$y_e$ [m]", fontsize=8)
    axf.tick_params(labelsize=7)
    axf.grid(alpha=0.3)
    if paper:
        axf.text(1.0, 1.02, "0 fully actuated   1 under-actuated", fontsize=6, ha="right",
                 va="bottom", transform=axf.transAxes, color="gray")
    ftraces = [axf.plot([], [], color=colors[i], lw=1.0)[0] for i in range(k)]
    cursor = axf.axvline(t[0], color="k", lw=0.7)
    # gauge: a bar in the top-right corner of the map, filled to f of the first run

    gx, gy, gw, gh = 0.50, 0.957, 0.22, 0.022  # figure coordinates
    gauge = Rectangle((gx, gy), 0.0, gh, transform=fig.transFigure, fc="C1", ec="none",
                      zorder=8, visible=paper)
    if paper:
        fig.add_artist(Rectangle((gx, gy), gw, gh, transform=fig.transFigure, fc="white",
                                 ec="k", lw=0.6, zorder=7))
        fig.add_artist(gauge)
        fig.text(gx - 0.01, gy + gh / 2, "f", ha="right", va="center", fontsize=8)
    clock = fig.text(0.11, 0.985, "", fontsize=8, va="top", ha="left", family="monospace")

    def draw(j):
        i = int(idx[j])
        artists = []
        for r in range(k):
            trails[r].set_data(X[r, :i + 1], Y[r, :i + 1])
            c, s = math.cos(PSI[r, i]), math.sin(PSI[r, i])
            hulls[r].set_xy(hull_xy @ np.array([[c, s], [-s, c]]) + [X[r, i], Y[r, i]])
            targets[r].set_data([P[r, i, 0]], [P[r, i, 1]])
            loss[r].set_data([LOS[r, i, 0]], [LOS[r, i, 1]])
            links[r].set_data([X[r, i], LOS[r, i, 0]], [Y[r, i], LOS[r, i, 1]])
            ftraces[r].set_data(t[:i + 1], F[r, :i + 1])
            artists += [trails[r], hulls[r], targets[r], loss[r], links[r], ftraces[r]]
        cursor.set_xdata([t[i], t[i]])
        fs = F[:, i]
        sym = "f" if paper else "y_e"
        ftxt = (f"{sym} = {fs[0]:.2f}" if k == 1 else
                f"{sym} in [{fs.min():.2f}, {fs.max():.2f}]")
        clock.set_text(f"t = {t[i]:6.1f} s   {ftxt}")
        gauge.set_width(gw * float(np.clip(fs[0], 0.0, 1.0)))
        return artists + [cursor, clock, gauge]

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=False, repeat=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tqdm(total=len(idx), desc="animate", unit="frame", disable=not progress,
              leave=False) as bar, atomic_path(out) as tmp:
        anim.save(str(tmp), writer=PillowWriter(fps=int(fps)), dpi=DPI,
                  progress_callback=lambda i, n: bar.update())
    w, h = fig.canvas.get_width_height()
    stride = int(idx[1] - idx[0]) if len(idx) > 1 else 1
    return {"path": str(out), "frames": int(len(idx)), "fps": int(fps), "every": stride,
            "hull_scale": float(scale), "runs": k, "size": (int(w), int(h))}
