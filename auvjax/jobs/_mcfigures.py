"""The figures of ``auvjax montecarlo``: the spaghetti plot of the first runs, the start
positions by status and the metric CDFs.

The spaghetti plot needs the first runs again with saved trajectories, a program of its
own (a few seconds of tracing and compiling, longer than all the drawing).
:func:`start_figures` therefore starts that re-run in a background thread once the
batch is compiled (``run_batch(on_compiled=...)``; earlier, its tracing would contend
with the batch's own for the interpreter): its tracing and compilation overlap the
batch's chunks, whose execution in XLA releases the interpreter, and only the drawing
is left after the batch (:func:`write_figures`). The thread is a daemon: a command stopped by Ctrl-C does not
wait for it.
"""

from __future__ import annotations

import concurrent.futures
import threading

import numpy as np
from tqdm.auto import tqdm

from .._status import NOT_CONVERGED
from ..batch import batch_trajectories
from ..plots.montecarlo import plot_metric_cdfs, plot_spaghetti, plot_starts
from ._common import save_every_for

__all__ = ["start_figures", "write_figures"]

#: Saved samples of each spaghetti trajectory, at most.
SPAGHETTI_SAMPLES = 500


def _in_background(fn) -> concurrent.futures.Future:
    """``fn()`` in a daemon thread; its result (or exception) in the returned future."""
    fut: concurrent.futures.Future = concurrent.futures.Future()

    def work():
        try:
            fut.set_result(fn())
        except BaseException as exc:  # noqa: BLE001 - handed to whoever waits
            fut.set_exception(exc)

    threading.Thread(target=work, name="auvjax-spaghetti", daemon=True).start()
    return fut


def start_figures(sc, opts, initial, plant_vehicle, kw: dict, n: int, n_trajectories: int):
    """Start the re-run of the first ``min(n_trajectories, n)`` runs of the batch
    (``initial``, ``plant_vehicle`` and the :func:`auvjax.run_batch` arguments ``kw``)
    with saved trajectories; ``None`` if there are none to draw."""
    k = min(n_trajectories, n)
    if not k:
        return None
    se = save_every_for(opts.n_steps, SPAGHETTI_SAMPLES)
    return _in_background(lambda: batch_trajectories(
        sc, opts, initial, plant_vehicle, indices=np.arange(k), save_every=se, **kw))


def write_figures(figs, sc, initial, batch, spaghetti, progress: bool = True) -> None:
    """Write ``figs/``: the start positions (``initial``) by status, the metric CDFs and
    the spaghetti plot (from :func:`start_figures`'s ``spaghetti``, waited for last)."""
    figs.mkdir(exist_ok=True)
    with tqdm(total=3 if spaghetti is not None else 2, desc="figures", unit="fig",
              disable=not progress, leave=False) as bar:
        plot_starts(sc.path, np.asarray(initial.x), np.asarray(initial.y),
                    batch.status_names, figs / "starts.png")
        bar.update()
        finished = (batch.status == 0) | (batch.status == NOT_CONVERGED)
        plot_metric_cdfs(batch.metrics, finished, figs / "metrics_cdf.png")
        bar.update()
        if spaghetti is not None:
            traj, _ = spaghetti.result()
            k = traj.x.shape[0]
            plot_spaghetti(sc.path, traj, batch.status_names[:k], figs / "spaghetti.png",
                           title=f"first {k} of {batch.n} runs")
            bar.update()
