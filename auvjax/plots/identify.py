"""Figures of a fit (``auvjax identify``): the fitted segments over each log's columns,
the residuals, and the correlation matrix of the estimates. Pure matplotlib on NumPy,
outside pyplot (:func:`auvjax.plots.paper._figure`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..ident.logs import STATE_COLUMNS
from ..outputs import save_figure
from .paper import _figure

__all__ = ["write_identify_figures"]

_UNITS = {"x": "m", "y": "m", "psi": "rad", "u": "m/s", "v": "m/s", "r": "rad/s"}


def _stem(name: str, i: int) -> str:
    base = Path(name).stem or f"log{i}"
    return f"{i:02d}_" + "".join(c if c.isalnum() or c in "-_" else "_" for c in base)


def write_identify_figures(logs, result, outdir) -> list:
    """``fit_<log>.png`` (measured samples and the fitted segments, per measured column),
    ``residuals_<log>.png`` and ``correlation.png`` in ``outdir``; returns the paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for i, (lg, pred) in enumerate(zip(logs, result.predictions)):
        cols = [c for c in STATE_COLUMNS if c in lg.measured]
        for kind in ("fit", "residuals"):
            fig = _figure(figsize=(7, 1.6 * len(cols) + 1))
            axes = fig.subplots(len(cols), 1, sharex=True, squeeze=False)
            for ax, c in zip(axes[:, 0], cols):
                j = STATE_COLUMNS.index(c)
                meas = lg.state[:, j]
                if kind == "fit":
                    ax.plot(lg.t, meas, ".", ms=2, color="0.5", label="log")
                    ax.plot(lg.t, pred[:, j], "-", lw=1, color="C0", label="fitted")
                else:
                    d = pred[:, j] - meas
                    if c == "psi":
                        d = np.arctan2(np.sin(d), np.cos(d))
                    ax.plot(lg.t, d, ".", ms=2, color="C3")
                    ax.axhline(0.0, color="0.7", lw=0.8)
                ax.set_ylabel(f"{c} [{_UNITS[c]}]")
            axes[0, 0].set_title(f"{lg.name}: {'fitted run' if kind == 'fit' else 'residuals'}")
            if kind == "fit":
                axes[0, 0].legend(loc="best", fontsize=7)
            axes[-1, 0].set_xlabel("t [s]")
            path = outdir / f"{kind}_{_stem(lg.name, i)}.png"
            save_figure(fig, path, dpi=90)
            written.append(path)
    fig = _figure(figsize=(5, 4.4))
    ax = fig.subplots()
    im = ax.imshow(result.correlation, vmin=-1, vmax=1, cmap="RdBu_r")
    n = len(result.names)
    ax.set_xticks(range(n), result.names, rotation=60, fontsize=7)
    ax.set_yticks(range(n), result.names, fontsize=7)
    fig.colorbar(im, ax=ax, label="correlation")
    ax.set_title("correlation of the estimates")
    path = outdir / "correlation.png"
    save_figure(fig, path, dpi=90)
    return written + [path]
