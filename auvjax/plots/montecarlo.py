"""Figures of a Monte Carlo batch (matplotlib, Agg): spaghetti plot over the reference
path, start positions by status, and CDFs of the per-run metrics."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._path import path_point
from ..outputs import save_figure

__all__ = ["plot_spaghetti", "plot_starts", "plot_metric_cdfs"]

_COLORS = {
    "converged": "tab:green",
    "not_converged": "tab:orange",
    "non_finite": "tab:purple",
    "error_bound": "tab:red",
    "u_nonpositive": "tab:brown",
    "stiff_step": "tab:pink",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


#: The path's points at many parameters, one compiled program per path type.
_points = jax.jit(jax.vmap(path_point, in_axes=(None, 0)))


def _path_xy(path, eta_max: float, num: int = 600):
    p = _points(path, jnp.linspace(0.0, eta_max, num))
    return np.asarray(p.x), np.asarray(p.y)


#: Points of each drawn CDF, at most: the figure's panels are ~350 pixels wide.
_CDF_POINTS = 1000


def plot_spaghetti(path, traj, names, filename, title="Monte Carlo runs"):
    """Trajectories ``traj.x, traj.y`` (shape ``(k, T)``) over the path, coloured by status
    name ``names[k]``; the path is drawn up to the largest target parameter reached."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 6))
    eta_max = max(float(np.max(traj.eta)), 1.0) * 1.05
    px, py = _path_xy(path, eta_max)
    ax.plot(px, py, "k--", lw=1.5, label="reference path", zorder=3)
    seen = set()
    for i in range(traj.x.shape[0]):
        name = str(names[i])
        ax.plot(traj.x[i], traj.y[i], color=_COLORS.get(name, "gray"), lw=0.8, alpha=0.8,
                label=name if name not in seen else None)
        ax.plot(traj.x[i, 0], traj.y[i, 0], "o", ms=3, color=_COLORS.get(name, "gray"))
        seen.add(name)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, filename, dpi=120)
    plt.close(fig)


def plot_starts(path, x0, y0, names, filename, title="start positions by status"):
    """Scatter of the sampled start positions coloured by status."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 6))
    px, py = _path_xy(path, 100.0)
    ax.plot(px, py, "k--", lw=1.0, label="path (eta in [0, 100])")
    names = np.asarray(names).astype(str)
    for name in _COLORS:
        sel = names == name
        if np.any(sel):
            ax.scatter(x0[sel], y0[sel], s=4, color=_COLORS[name], label=f"{name} ({sel.sum()})")
    ax.set_xlabel("x(0) [m]")
    ax.set_ylabel("y(0) [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8, markerscale=3)
    fig.tight_layout()
    save_figure(fig, filename, dpi=120)
    plt.close(fig)


_UNITS = {
    "ise_x_e": "m^2 s", "ise_y_e": "m^2 s", "ise_psi_e": "rad^2 s",
    "iae_x_e": "m s", "iae_y_e": "m s", "iae_psi_e": "rad s",
    "effort_u": "N^2 s", "effort_v": "N^2 s", "effort_r": "N^2 m^2 s", "effort": "mixed",
    "max_abs_beta": "rad", "max_abs_tau_u": "N", "max_abs_tau_v": "N", "max_abs_tau_r": "N m",
    "max_dV2": "-", "V2_0": "-", "max_dtau_v": "N/s", "t_settle": "s",
    "final_x_e": "m", "final_y_e": "m", "final_psi_e": "rad", "t_end": "s",
}


def plot_metric_cdfs(metrics: dict, mask, filename, title="metrics over finished runs"):
    """Empirical CDF of every metric over the runs selected by ``mask`` (finished runs:
    diverged ones are excluded, as in :func:`auvjax.summarize_batch`)."""
    plt = _plt()
    keys = list(metrics)
    ncol = 4
    nrow = -(-len(keys) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.4 * nrow))
    axes = np.atleast_1d(axes).ravel()
    for ax, k in zip(axes, keys):
        x = np.asarray(metrics[k], float)[mask]
        x = np.sort(x[np.isfinite(x)])
        if x.size:
            p = np.arange(1, x.size + 1) / x.size
            if x.size > _CDF_POINTS:  # every quantile a panel can show, and both ends
                i = np.unique(np.linspace(0, x.size - 1, _CDF_POINTS).round().astype(int))
                x, p = x[i], p[i]
            ax.step(x, p, where="post")
            if x[0] > 0 and x[-1] / max(x[0], 1e-300) > 1e3:
                ax.set_xscale("log")
        ax.set_title(f"{k} [{_UNITS.get(k, '')}]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_ylim(0, 1)
    for ax in axes[len(keys):]:
        ax.axis("off")
    fig.suptitle(f"{title} (n = {int(np.sum(mask))})", fontsize=10)
    fig.tight_layout()
    save_figure(fig, filename, dpi=110)
    plt.close(fig)
