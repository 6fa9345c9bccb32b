"""The paper's figures (Figs. 3-10 of Xiang, Lapierre & Jouvencel 2015) from a run.

Every ``fig_*`` function is pure matplotlib: it takes NumPy data (a
:class:`auvjax.PaperTrajectory`
or any object with the same attribute names holding arrays), builds a
:class:`matplotlib.figure.Figure` without touching ``pyplot``'s global state (so it is
safe under the Agg backend, in threads and in notebooks) and returns it.
:func:`write_paper_figures` evaluates the path with JAX and writes them all as PNG.

================  ===============================================================
file              counterpart in the paper
================  ===============================================================
fig03_transition  Fig. 3: transition factor f(u) of (29), k_u = 1 and 0.5
fig04_path        Fig. 4: reference and vehicle paths, hull snapshots, virtual target
fig05_errors      Fig. 5: Frenet-Serret errors x_e, y_e, psi_e (4)
fig06_velocities  Fig. 6: body velocities u, v, r
fig07_target      Fig. 7: virtual-target speed s_dot (9)
fig08_sideslip    Fig. 8: side-slip beta and its rate
fig09_controls    Fig. 9 (k_u = 1) / Fig. 10 (k_u != 1): tau_u, tau_v, tau_r, with the
                  transition window 0 < f < 1 shaded
lyapunov          V2 of (13) (no figure in the paper; it must never increase)
================  ===============================================================
"""

from __future__ import annotations

from pathlib import Path as _FsPath
from typing import TYPE_CHECKING, Iterable, Optional

import jax
import numpy as np

from .._vehicle import hull_outline
from ..outputs import save_figure
from ..controllers.paper import (Gains, Reference, Transition, paper_params_in,
                                 transition_factor)

if TYPE_CHECKING:  # matplotlib is imported where a figure is drawn (it is slow to load)
    from matplotlib.figure import Figure

__all__ = [
    "figure_numbers",
    "fig_transition",
    "fig_path",
    "fig_errors",
    "fig_velocities",
    "fig_target_speed",
    "fig_sideslip",
    "fig_controls",
    "fig_lyapunov",
    "write_paper_figures",
    "path_samples",
    "DPI",
]

#: Resolution of the written PNGs (small files, readable on screen).
DPI = 110

#: The JAX evaluations behind the figures, compiled once each (eager op by op was slow).
_transition_curve = jax.jit(transition_factor)
_path_points = jax.jit(lambda path, eta: jax.vmap(path.point)(eta))

_FULL = "#9ecae1"  # fully actuated, f = 0
_TRANS = "#fdd0a2"  # transition, 0 < f < 1


def _a(traj, name):
    return np.asarray(getattr(traj, name))


def _figure(**kw) -> "Figure":
    """A :class:`matplotlib.figure.Figure` outside pyplot (matplotlib loaded here)."""
    from matplotlib.figure import Figure

    return Figure(dpi=DPI, layout="constrained", **kw)


def _new(nrows=1, figsize=(6.4, 3.6), sharex=True):
    fig = _figure(figsize=figsize)
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, axes


class _Cut:
    """A trajectory's arrays up to ``t_end`` (the samples after a divergence repeat the
    frozen last valid state); ``horizon`` is the last saved time, ``stopped`` whether
    the run ended before it."""

    def __init__(self, traj, t_end=None):
        self._traj = traj
        t = _a(traj, "t")
        self.horizon = float(t[-1]) if t.size else 0.0
        self.stopped = t_end is not None and t.size > 0 and t_end < self.horizon - 1e-9
        self.t_end = t_end
        self._keep = t <= t_end + 1e-9 if self.stopped else slice(None)

    def __getattr__(self, name):
        return _a(self._traj, name)[self._keep]


def _mark_end(axes, cut: _Cut):
    """Mark a run that stopped (diverged) before the horizon; keep the full time axis."""
    if cut.stopped:
        for ax in axes:
            ax.axvline(cut.t_end, color="red", lw=0.8, ls=":")
            ax.set_xlim(right=cut.horizon)
        axes[0].text(cut.t_end, 1.0, f" diverged at {cut.t_end:.4g} s", color="red",
                     fontsize=8, va="top", transform=axes[0].get_xaxis_transform())


def fig_transition(u1: float, u2: float, k_us: Iterable[float] = (1.0, 0.5),
                   u_max: Optional[float] = None) -> Figure:
    """Fig. 3: the transition factor ``f(u)`` of (29) against the surge speed u [m/s].

    ``f = 0``: fully actuated, ``f = 1``: under-actuated. One curve per slack factor
    ``k_u``; the thresholds u1, u2 are dashed.
    """
    u_max = float(u_max) if u_max is not None else max(2.5, 1.6 * u2)
    u = np.linspace(1e-3, u_max, 600)
    tr = Transition(float(u1), float(u2))
    fig, (ax,) = _new()
    for k_u in k_us:
        f = np.asarray(_transition_curve(u, tr, float(k_u)))
        ax.plot(u, f, label=f"$k_u$ = {k_u:g}")
    for val, name in ((u1, "$u_1$"), (u2, "$u_2$")):
        ax.axvline(val, color="gray", ls="--", lw=0.8)
        ax.text(val, 0.55, f" {name}", ha="left", va="center", fontsize=9, color="gray",
                transform=ax.get_xaxis_transform())
    ax.set_xlabel("surge speed u [m/s]")
    ax.set_ylabel("transition factor f(u) [-]")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlim(0, u_max)
    ax.legend(loc="lower right")
    ax.set_title(f"Fig. 3 - transition factor (29), $u_1$ = {u1:g} m/s, $u_2$ = {u2:g} m/s",
                 fontsize=10)
    return fig


def fig_path(traj, path_xy, target_xy=None, L: float = 2.0, snapshot_every: float = 10.0,
             hull_length: Optional[float] = None, t_end: Optional[float] = None) -> Figure:
    """Fig. 4: reference path and vehicle path (x, y) [m] with oriented hull snapshots.

    Args:
        traj: trajectory with ``t, x, y, psi``.
        path_xy: ``(2, n)`` points of the reference path.
        target_xy: ``(2, len(t))`` positions of the virtual target P, or None.
        L: vehicle length [m].
        snapshot_every: time between hull snapshots [s].
        hull_length: drawn hull length [m]; default about 4% of the plot's extent (the
            true L is invisible at the paper's scale), stated in the legend.
        t_end: time the run stopped (later samples repeat the frozen state).
    """
    cut = _Cut(traj, t_end)
    t, x, y, psi = cut.t, cut.x, cut.y, cut.psi
    if target_xy is not None:
        target_xy = np.asarray(target_xy)[:, :t.size]
    px, py = np.asarray(path_xy)
    allx, ally = np.concatenate([px, x]), np.concatenate([py, y])
    extent = max(np.ptp(allx), np.ptp(ally), 1e-6)
    aspect = max(np.ptp(ally), 1e-6) / max(np.ptp(allx), 1e-6)
    from matplotlib.patches import Polygon

    fig = _figure(figsize=(6.4, float(np.clip(5.6 * aspect + 1.3, 3.4, 7.5))))
    ax = fig.subplots()
    ax.plot(x, y, "C0", lw=1.6, label="vehicle path", zorder=2)
    ax.plot(px, py, "k--", lw=1.0, label="reference path", zorder=3)
    Ld = float(hull_length) if hull_length is not None else max(float(L), 0.04 * extent)
    hull = hull_outline(Ld)
    if t.size:
        snaps = np.unique(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, snapshot_every)))
        snaps = snaps[snaps < t.size]
        scale = "" if np.isclose(Ld, L) else f" (drawn {Ld / L:.3g}x)"
        for j, i in enumerate(snaps):
            c, s = np.cos(psi[i]), np.sin(psi[i])
            pts = hull @ np.array([[c, s], [-s, c]]) + [x[i], y[i]]
            ax.add_patch(Polygon(pts, closed=True, fc="C1", ec="k", lw=0.5, alpha=0.9, zorder=4,
                                 label=f"vehicle every {snapshot_every:g} s" + scale
                                 if j == 0 else None))
            if target_xy is not None:
                tx, ty = target_xy[0, i], target_xy[1, i]
                ax.plot([x[i], tx], [y[i], ty], color="C2", lw=0.6, alpha=0.7)
                ax.plot(tx, ty, "o", color="C2", ms=3.5, zorder=5,
                        label="virtual target P" if j == 0 else None)
        ax.plot(x[0], y[0], "ks", ms=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Fig. 4 - spatial convergence of path following", fontsize=10)
    return fig


def _time_panels(traj, specs, title, t_end=None, figsize=None):
    cut = traj if isinstance(traj, _Cut) else _Cut(traj, t_end)
    traj, t = cut, cut.t
    fig, axes = _new(len(specs), figsize or (6.4, 1.7 + 1.45 * len(specs)))
    for ax, (names, ylabel) in zip(axes, specs):
        for name, label in names:
            ax.plot(t, _a(traj, name), lw=1.1, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if len(names) > 1:
            ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    if t.size > 1:
        axes[-1].set_xlim(t[0], t[-1])
    axes[0].set_title(title, fontsize=10)
    _mark_end(axes, cut)
    return fig, axes


def fig_errors(traj, t_end=None) -> Figure:
    """Fig. 5: the Frenet-Serret errors (4), x_e [m], y_e [m], psi_e [rad], against t."""
    fig, _ = _time_panels(traj, [
        ([("x_e", "$x_e$")], "$x_e$ [m]"),
        ([("y_e", "$y_e$")], "$y_e$ [m]"),
        ([("psi_e", r"$\psi_e$")], r"$\psi_e$ [rad]"),
    ], "Fig. 5 - relative posture errors to the virtual target", t_end)
    return fig


def fig_velocities(traj, u_d: Optional[float] = None, t_end=None) -> Figure:
    """Fig. 6: surge u [m/s], sway v [m/s] and yaw rate r [rad/s] against t."""
    fig, axes = _time_panels(traj, [
        ([("u", "u")], "u [m/s]"),
        ([("v", "v")], "v [m/s]"),
        ([("r", "r")], "r [rad/s]"),
    ], "Fig. 6 - velocity profiles", t_end)
    if u_d is not None:
        axes[0].axhline(u_d, color="gray", ls="--", lw=0.8)
        axes[0].text(0.99, u_d, f"$u_d$ = {u_d:g} ", ha="right", va="top", fontsize=8,
                     transform=axes[0].get_yaxis_transform())
    return fig


def fig_target_speed(traj, t_end=None) -> Figure:
    """Fig. 7: speed of the virtual target along the path, s_dot of (9) [m/s]."""
    fig, _ = _time_panels(traj, [([("s_dot", r"$\dot s$")], r"$\dot s$ [m/s]")],
                          "Fig. 7 - virtual-target speed", t_end, figsize=(6.4, 3.2))
    return fig


def fig_sideslip(traj, t_end=None) -> Figure:
    """Fig. 8: side-slip beta = atan2(v, u) [rad] and its rate beta_dot [rad/s]."""
    fig, _ = _time_panels(traj, [
        ([("beta", r"$\beta$")], r"$\beta$ [rad]"),
        ([("beta_dot", r"$\dot\beta$")], r"$\dot\beta$ [rad/s]"),
    ], "Fig. 8 - side-slip angle", t_end)
    return fig


def _windows(t, f):
    """Intervals of samples where ``0 < f < 1`` and where ``f == 0``, as [(a, b), ...]."""
    def runs(mask):
        out, i, n = [], 0, len(mask)
        while i < n:
            if mask[i]:
                j = i
                while j + 1 < n and mask[j + 1]:
                    j += 1
                a = t[i - 1] if i > 0 else t[0]  # extend to the neighbouring samples:
                b = t[j + 1] if j + 1 < n else t[j]  # the crossing lies between them
                out.append((float(a), float(b)))
                i = j + 1
            else:
                i += 1
        return out

    return runs((f > 0) & (f < 1)), runs(f <= 0)


def fig_controls(traj, k_u: Optional[float] = None, window=None, full_end=None,
                 t_end=None) -> Figure:
    """Figs. 9/10: tau_u [N], tau_v [N], tau_r [N m] against t.

    The transition window (0 < f < 1 in (29)-(31)) is shaded orange and the purely
    fully-actuated stage (f = 0) blue. ``window = (start, end)`` and ``full_end`` (from
    the run's summary) give their exact limits; otherwise they are read off the saved
    samples of ``f``. ``end = None`` means f never reached 1.
    """
    cut = _Cut(traj, t_end)
    t = cut.t
    f = cut.f if "f" in getattr(traj, "_fields", ("f",)) else None
    fig_no = "Fig. 9" if k_u is None or np.isclose(k_u, 1.0) else "Fig. 10"
    ku = "" if k_u is None else f" ($k_u$ = {k_u:g})"
    fig, axes = _time_panels(traj, [
        ([("tau_u", r"$\tau_u$")], r"$\tau_u$ [N]"),
        ([("tau_v", r"$\tau_v$")], r"$\tau_v$ [N]"),
        ([("tau_r", r"$\tau_r$")], r"$\tau_r$ [N m]"),
    ], f"{fig_no} - control inputs{ku}", t_end)
    if window is not None and window[0] is not None:
        trans = [(window[0], window[1] if window[1] is not None else float(t[-1]))]
        fulls = [(float(t[0]), full_end)] if full_end is not None and full_end > t[0] else []
    elif f is not None:
        trans, fulls = _windows(t, f)
    else:  # a controller without the paper's transition factor
        trans, fulls = [], []
    for ax in axes:
        for i, (a, b) in enumerate(fulls):
            ax.axvspan(a, b, color=_FULL, alpha=0.6, lw=0,
                       label="fully actuated (f = 0)" if i == 0 else None)
        for i, (a, b) in enumerate(trans):
            ax.axvspan(a, b, color=_TRANS, alpha=0.6, lw=0,
                       label="transition (0 < f < 1)" if i == 0 else None)
    if trans or fulls:
        axes[0].legend(loc="upper right", fontsize=8)
    return fig


def fig_lyapunov(traj, t_end=None) -> Figure:
    """V2 of (13) [m^2 + rad^2 + (rad/s)^2-weighted, see (13)] against t, log scale.

    The paper proves dV2/dt <= 0 (15); with the exact model in the loop the curve
    must never rise.
    """
    cut = _Cut(traj, t_end)
    paper = "V2" in getattr(traj, "_fields", ("V2",))
    t, V2 = cut.t, (cut.V2 if paper else cut.V)
    fig, (ax,) = _new(figsize=(6.4, 3.4))
    pos = V2 > 0
    ax.semilogy(t[pos], V2[pos], lw=1.2)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("$V_2$ (13) [-]" if paper else "V [-]")
    ax.grid(alpha=0.3, which="both")
    ax.set_title("Lyapunov function $V_2$ (13): non-increasing by (15)" if paper else
                 "the controller's Lyapunov function V", fontsize=10)
    _mark_end([ax], cut)
    return fig


def path_samples(path, eta, n=800):
    """Reference path points over the traversed range of eta, with a margin, and the
    virtual target's points at ``eta``: two ``(2, k)`` arrays [m]."""
    lo, hi = float(np.min(eta)), float(np.max(eta))
    pad = 0.02 * max(hi - lo, 1.0)
    grid = np.linspace(lo - pad, hi + pad, n)
    eta = np.asarray(eta)
    xs, ys = _path_points(path, np.concatenate([grid, eta.astype(grid.dtype)]))
    xs, ys = np.asarray(xs), np.asarray(ys)
    return np.stack([xs[:n], ys[:n]]), np.stack([xs[n:], ys[n:]])


def figure_numbers(params) -> tuple:
    """``(Transition, k_u, u_d)`` for the figures of a run with parameters ``params``:
    those of its :class:`auvjax.PaperParams`, else the paper's defaults with the
    controller's own ``u_d`` if it has one."""
    pp = paper_params_in(params)
    if pp is not None:
        return pp.transition, pp.gains.k_u, pp.reference.u_d
    return Transition(), Gains().k_u, getattr(params, "u_d", Reference().u_d)


def write_paper_figures(traj, scenario, params, outdir, summary: Optional[dict] = None) -> list:
    """Write the paper's figures of one run as PNG files in ``outdir``.

    Args:
        traj: a :class:`auvjax.PaperTrajectory` (NumPy or JAX arrays), or another
            controller's record (a NamedTuple with at least ``t, x, y, psi, u, v, r, eta``,
            the errors and the forces): then only the figures of the signals it has
            (no Fig. 3 without ``f``, no V plot when ``V`` is 0 throughout).
        scenario: the :class:`auvjax.Scenario` that produced it (path, L).
        params: the controller's parameters (u1, u2, k_u, u_d: :func:`figure_numbers`).
        outdir: directory (created).
        summary: the run's summary (:func:`auvjax.summarize_run`), for the
            exact transition window and the divergence time; optional.

    Returns:
        The list of written paths.
    """
    outdir = _FsPath(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    summary = summary or {}
    t_end = summary.get("t_end")
    tr = summary.get("transition") or {}
    tr_, k_u, u_d = figure_numbers(params)
    k_u, u_d = float(np.asarray(k_u)), float(np.asarray(u_d))
    u1, u2 = float(np.asarray(tr_.u1)), float(np.asarray(tr_.u2))
    path_xy, target_xy = path_samples(scenario.path, _a(traj, "eta"))
    have = set(traj._fields) if hasattr(traj, "_fields") else None  # None: all of them
    L = float(np.asarray(scenario.vehicle.L))
    window = (tr.get("start"), tr.get("end")) if "start" in tr else None
    makers = {
        "fig03_transition": lambda: fig_transition(
            u1, u2, k_us=sorted({1.0, 0.5, k_u}, reverse=True),
            u_max=max(2.5, float(np.max(_a(traj, "u"))) * 1.1)),
        "fig04_path": lambda: fig_path(traj, path_xy, target_xy, L=L, t_end=t_end),
        "fig05_errors": lambda: fig_errors(traj, t_end),
        "fig06_velocities": lambda: fig_velocities(traj, u_d, t_end),
        "fig07_target_speed": lambda: fig_target_speed(traj, t_end),
        "fig08_sideslip": lambda: fig_sideslip(traj, t_end),
        "fig09_controls": lambda: fig_controls(traj, k_u, window=window,
                                               full_end=tr.get("fully_actuated_end"),
                                               t_end=t_end),
        "lyapunov": lambda: fig_lyapunov(traj, t_end),
    }
    # another controller's record: the figures whose signals it has (V only if nonzero)
    needs = {"fig03_transition": {"f"}, "fig07_target_speed": {"s_dot"},
             "fig08_sideslip": {"beta_dot"}}
    if have is not None:
        v_ok = "V2" in have or ("V" in have and bool(np.any(_a(traj, "V") != 0)))
        makers = {name: make for name, make in makers.items()
                  if needs.get(name, set()) <= have and (name != "lyapunov" or v_ok)}
    figs = {name: make() for name, make in makers.items()}
    written = []
    for name, fig in figs.items():
        p = outdir / f"{name}.png"
        save_figure(fig, p, dpi=DPI, pil_kwargs={"compress_level": 1})  # zlib 1: -17% CPU, +10% size
        written.append(p)
    return written
