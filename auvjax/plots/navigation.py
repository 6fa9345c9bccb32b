"""The figure of a run's navigation: the estimation error of each vehicle state at the
control instants with the filter's ±2σ band (matplotlib, Agg)."""

from __future__ import annotations

import numpy as np

from ..navigators.base import VEHICLE_STATES
from ..outputs import save_figure

__all__ = ["plot_navigation_error"]

_UNITS = {"x": "m", "y": "m", "psi": "rad", "u": "m/s", "v": "m/s", "r": "rad/s"}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_navigation_error(arrays: dict, path) -> None:
    """Six panels, estimate minus truth of :data:`auvjax.navigators.VEHICLE_STATES`
    against the time of the control instant [s], with ``±2 sqrt(P_ii)``; the arrays of
    :func:`auvjax.navigators.record_arrays` (``trajectory.npz``'s ``nav_*``, ``est_*``).
    The heading's error is wrapped to (-pi, pi]."""
    plt = _plt()
    t = np.asarray(arrays["nav_t"])
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    for i, (f, ax) in enumerate(zip(VEHICLE_STATES, axes.T.ravel())):
        err = np.asarray(arrays[f"est_{f}"]) - np.asarray(arrays[f"nav_true_{f}"])
        if f == "psi":
            err = np.angle(np.exp(1j * err))
        band = 2.0 * np.sqrt(np.maximum(np.asarray(arrays["nav_var"])[:, i], 0.0))
        ax.fill_between(t, -band, band, color="tab:blue", alpha=0.2, label="±2σ")
        ax.plot(t, err, color="tab:red", lw=0.8, label="error")
        ax.set_ylabel(f"{f} error [{_UNITS[f]}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    mean_nees = np.mean(np.asarray(arrays["nav_nees"]))
    fig.suptitle(f"estimation error at the control instants (mean NEES {mean_nees:.3g}, "
                 "6 states)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
