"""Figures of a tuned speed schedule and transition shape (``auvjax tune`` outputs):
``figures/schedule.png``, the gains k_i(u) [their units] against the surge speed u
[m/s], tuned and Table 3, and ``figures/transition.png``, the transition factor f(u)
tuned against the paper's sine (29). matplotlib is imported here only, on demand."""

from __future__ import annotations

import os

import jax.numpy as jnp
import numpy as np
from auvjax.controllers.paper import (blend_factor, paper_params_in, scheduled_gains,
                                      shape_knots, transition_factor)
from auvjax.outputs import save_figure

__all__ = ["schedule_figure", "transition_figure", "schedule_figures"]

_UNITS = {"k0": "m", "k1": "1/s", "k2": "1/s", "k3": "1/s", "k4": "1/s", "k5": "1/s"}


def schedule_figure(p0, p1, space):
    """k_i(u) of the tuned parameters ``p1`` for the scheduled gains of ``space``, with
    the constants of ``p0`` (a matplotlib Figure, no pyplot state)."""
    from matplotlib.figure import Figure

    sc0, sc1 = paper_params_in(p0), paper_params_in(p1)
    names = space.scheduled
    sp = np.asarray(space.speeds)
    u = jnp.linspace(0.0, float(sp[-1]) + 0.5, 400)
    g = scheduled_gains(sc1.gains, sc1.schedule, u)
    ncol = min(3, len(names))
    nrow = -(-len(names) // ncol)
    fig = Figure(figsize=(3.2 * ncol, 2.6 * nrow), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, n in zip(axes, names):
        k = np.asarray(getattr(g, n)) * np.ones(u.shape)
        ax.plot(np.asarray(u), k, label="tuned k(u)")
        at_knots = scheduled_gains(sc1.gains, sc1.schedule, jnp.asarray(sp))
        ax.plot(sp, np.asarray(getattr(at_knots, n)), "o", ms=3, label="knots")
        ax.axhline(float(getattr(sc0.gains, n)), color="k", ls="--", lw=1, label="Table 3")
        ax.set_xlabel("u [m/s]")
        ax.set_ylabel(f"{n} [{_UNITS[n]}]")
        ax.grid(alpha=0.3)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7)
    fig.suptitle("speed-scheduled gains")
    return fig


def transition_figure(p0, p1):
    """f(u) of the tuned parameters ``p1`` against the paper's sine (29) with the
    thresholds and k_u of ``p0`` (a matplotlib Figure)."""
    from matplotlib.figure import Figure

    sc0, sc1 = paper_params_in(p0), paper_params_in(p1)
    tr0, tr1 = sc0.transition, sc1.transition
    hi = 1.3 * max(float(tr0.u2), float(tr1.u2))
    u = jnp.linspace(0.02, hi, 500)
    fig = Figure(figsize=(6.0, 3.6), layout="constrained")
    ax = fig.subplots()
    ax.plot(np.asarray(u), np.asarray(transition_factor(u, tr0, sc0.gains.k_u)), "k--",
            lw=1, label=f"paper (29), u1={float(tr0.u1):.3g}, u2={float(tr0.u2):.3g}")
    ax.plot(np.asarray(u), np.asarray(blend_factor(u, tr1, sc1.gains.k_u, "transition")),
            label=f"tuned, u1={float(tr1.u1):.3g}, u2={float(tr1.u2):.3g}")
    if tr1.shape is not None:
        kn = shape_knots(tr1.u1, tr1.u2, len(np.asarray(tr1.shape)))
        ax.plot(np.asarray(kn), np.asarray(tr1.shape), "o", ms=3, label="spline knots")
    ax.set_xlabel("u [m/s]")
    ax.set_ylabel("f(u)  (0 fully, 1 under-actuated)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("transition factor")
    return fig


def schedule_figures(p0, p1, space, figdir) -> list:
    """Write ``schedule.png`` (if gains were scheduled) and ``transition.png`` (if the
    shape or the paper's u1, u2 were tuned) to ``figdir``; returns the paths written."""
    out = []
    if space.scheduled:
        out.append(os.path.join(figdir, "schedule.png"))
        save_figure(schedule_figure(p0, p1, space), out[-1], dpi=120)
    pre = space.prefix
    if pre is not None and any(e.path in (f"{pre}transition.u1", f"{pre}transition.u2",
                                          f"{pre}transition.shape") for e in space.entries):
        out.append(os.path.join(figdir, "transition.png"))
        save_figure(transition_figure(p0, p1), out[-1], dpi=120)
    return out
