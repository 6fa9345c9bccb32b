"""Overlaid figures of a comparison (``auvjax compare``): the paper controller's modes
(:data:`auvjax.reports.COMPARE_MODES`) or several controllers on one scenario and plant.

Pure matplotlib on NumPy trajectories, as :mod:`auvjax.plots` (whose helpers it uses).
"""

from __future__ import annotations

from pathlib import Path as _FsPath

import jax
import jax.numpy as jnp
import numpy as np

from ..outputs import save_figure
from .paper import _figure

__all__ = ["write_compare_figures"]


def _zoom_end(trajs: dict, horizon: float) -> float:
    """End of the time window that shows the transition: 1.5x the time f first reaches 1
    in the ``transition`` run (at least 10 s), else 30 s."""
    tr = trajs.get("transition")
    if tr is not None and "f" in tr._fields:
        t, f = np.asarray(tr.t), np.asarray(tr.f)
        hit = np.flatnonzero(f >= 1.0)
        if hit.size:
            return float(min(horizon, max(10.0, 1.5 * t[hit[0]])))
    return float(min(horizon, 30.0))


_COLORS = {"transition": "C0", "switch": "C3", "under": "C2", "full": "C1"}
_CONTROLLER_COLORS = {"paper": "C0", "paper-current": "C3", "ilos-pid": "C2", "alos-pid": "C1"}


def write_compare_figures(trajs: dict, scenario, outdir, horizon: float, title: str = "") -> list:
    """``compare_path.png`` and ``compare_signals.png`` of the runs ``{name: trajectory}``:
    the paper's modes (names in :data:`auvjax.reports.COMPARE_MODES`: y_e, psi_e, tau_v over the
    transition, unproduced tau_v, f) or any controllers (|y_e| on a log scale, psi_e,
    u, tau_u and tau_r commanded and produced)."""
    outdir = _FsPath(outdir)
    what = "controller modes" if set(trajs) <= set(_COLORS) else "controllers"
    table = _COLORS if what == "controller modes" else _CONTROLLER_COLORS
    colors = {name: table.get(name, f"C{4 + i}") for i, name in enumerate(trajs)}
    written = []
    etas = np.concatenate([np.asarray(tr.eta) for tr in trajs.values()])
    lo, hi = float(etas.min()), float(etas.max())
    grid = jnp.linspace(lo, hi + 0.02 * max(hi - lo, 1.0), 800)
    px, py = (np.asarray(a) for a in jax.vmap(scenario.path.point)(grid))

    fig = _figure(figsize=(6.4, 5.2))
    ax = fig.subplots()
    ax.plot(px, py, color="k", lw=1.0, ls="--", label="path")
    for mode, tr in trajs.items():
        ax.plot(np.asarray(tr.x), np.asarray(tr.y), color=colors[mode], lw=1.2, label=mode)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"paths, {len(trajs)} {what}{title}", fontsize=10)
    save_figure(fig, outdir / "compare_path.png")
    written.append(outdir / "compare_path.png")

    if what == "controllers":
        written.append(_controller_signals(trajs, colors, outdir, title))
        return written
    t_zoom = _zoom_end(trajs, horizon)
    fig = _figure(figsize=(7.0, 8.4))
    axes = fig.subplots(5, 1, squeeze=True)
    for mode, tr in trajs.items():
        t = np.asarray(tr.t)
        c = colors[mode]
        axes[0].plot(t, np.asarray(tr.y_e), color=c, lw=1.1, label=mode)
        axes[1].plot(t, np.asarray(tr.psi_e), color=c, lw=1.1, label=mode)
        z = t <= t_zoom
        axes[2].plot(t[z], np.asarray(tr.tau_v)[z], color=c, lw=1.3, label=f"{mode} commanded")
        axes[2].plot(t[z], np.asarray(tr.tau_v_act)[z], color=c, lw=1.0, ls="--")
        axes[3].plot(t, np.asarray(tr.tau_v) - np.asarray(tr.tau_v_act), color=c, lw=1.1,
                     label=mode)
        if "f" in tr._fields:
            axes[4].plot(t[z], np.asarray(tr.f)[z], color=c, lw=1.3, label=mode)
    labels = [r"$y_e$ [m]", r"$\psi_e$ [rad]", r"$\tau_v$ [N]",
              r"$\tau_v - \tau_{v,act}$ [N]", "f (29) [-]"]
    for a, lab in zip(axes, labels):
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
        a.set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=4)
    axes[2].set_title(r"$\tau_v$ over the transition: commanded (solid), produced (dashed)",
                      fontsize=9)
    axes[3].set_title("sway force commanded but not produced", fontsize=9)
    axes[2].legend(fontsize=7, ncol=2)
    fig.suptitle(f"{len(trajs)} {what}{title}", fontsize=10)
    save_figure(fig, outdir / "compare_signals.png")
    written.append(outdir / "compare_signals.png")
    return written


def _controller_signals(trajs: dict, colors: dict, outdir, title: str):
    """``compare_signals.png`` of a comparison of controllers."""
    fig = _figure(figsize=(7.0, 8.4))
    axes = fig.subplots(5, 1, sharex=True, squeeze=True)
    for name, tr in trajs.items():
        t, c = np.asarray(tr.t), colors[name]
        ye = np.abs(np.asarray(tr.y_e))
        axes[0].semilogy(t, np.where(ye > 0, ye, np.nan), color=c, lw=1.1, label=name)
        axes[1].plot(t, np.asarray(tr.psi_e), color=c, lw=1.1)
        axes[2].plot(t, np.asarray(tr.u), color=c, lw=1.1)
        for ax, k in ((axes[3], "tau_u"), (axes[4], "tau_r")):
            ax.plot(t, np.asarray(getattr(tr, k)), color=c, lw=1.2)
            ax.plot(t, np.asarray(getattr(tr, f"{k}_act")), color=c, lw=0.9, ls="--")
    labels = [r"$|y_e|$ [m]", r"$\psi_e$ [rad]", "u [m/s]", r"$\tau_u$ [N]",
              r"$\tau_r$ [N m]"]
    for a, lab in zip(axes, labels):
        a.set_ylabel(lab)
        a.grid(alpha=0.3, which="both")
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=len(trajs))
    axes[3].set_title("commanded (solid), produced by the plant (dashed)", fontsize=9)
    fig.suptitle(f"{len(trajs)} controllers{title}", fontsize=10)
    p = _FsPath(outdir) / "compare_signals.png"
    save_figure(fig, p)
    return p
