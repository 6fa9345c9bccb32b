"""A NaN-free summary of a Monte Carlo batch: counts by status, percentiles of every
metric over the runs that finished, throughput."""

from __future__ import annotations

import numpy as np

from .._status import DIVERGED, MC_STATUS, NOT_CONVERGED
from .run import BatchResult

__all__ = ["summarize_batch"]

_PCTS = (0, 5, 25, 50, 75, 95, 100)


def summarize_batch(batch: BatchResult) -> dict:
    """A JSON-ready summary of a :class:`BatchResult` that never averages a diverged run.

    Counts by status (diverged ones by reason) and, for every metric, percentiles
    (0, 5, 25, 50, 75, 95, 100), mean and count over the runs that reached the horizon
    (``converged`` and ``not_converged``), and over the converged runs alone. Diverged
    runs are counted, never included; an empty set gives ``null`` statistics, never NaN.
    Throughput is ``n * n_steps / run_s`` trajectory-steps per second (compile excluded;
    padded runs of the last chunk not counted).
    """
    st = batch.status
    n = batch.n
    counts = {name: int(np.sum(st == c)) for c, name in enumerate(MC_STATUS)}
    diverged = {MC_STATUS[c]: counts[MC_STATUS[c]] for c in DIVERGED}
    finished = (st == 0) | (st == NOT_CONVERGED)
    conv = st == 0

    def stats(mask):
        res = {}
        for k, v in batch.metrics.items():
            x = np.asarray(v, np.float64)[mask]
            bad = int(np.sum(~np.isfinite(x)))
            x = x[np.isfinite(x)]
            if x.size == 0:
                res[k] = None
                continue
            p = np.percentile(x, _PCTS)
            res[k] = {f"p{q}": float(val) for q, val in zip(_PCTS, p)}
            res[k].update(mean=float(np.mean(x)), count=int(x.size))
            if bad:
                res[k]["non_finite_excluded"] = bad
        return res

    info = batch.info
    run_s = info["run_s"]
    return {
        "n": n,
        "converged": counts["converged"],
        "converged_fraction": counts["converged"] / n,
        "not_converged": counts["not_converged"],
        "diverged": int(sum(diverged.values())),
        "diverged_by_reason": diverged,
        "status_counts": counts,
        "statistics_over": "finished runs (converged + not_converged); diverged runs are "
                           "counted above and excluded",
        "metrics": stats(finished),
        "metrics_converged": stats(conv),
        # over the runs this call did (a resumed batch's stored chunks took no time here)
        "throughput_steps_per_s": (info.get("runs_here", n) * info["n_steps"] / run_s
                                   if run_s > 0 else None),
        "runs_resumed": n - info.get("runs_here", n),
        "compile_s": info["compile_s"],
        "run_s": run_s,
        "devices": info["devices"],
        "device_kind": info["device_kind"],
        "chunk": info["chunk"],
        "n_chunks": info["n_chunks"],
        "precision": info["precision"],
        "n_steps": info["n_steps"],
        "dt": info["dt"],
        "horizon": info["horizon"],
        "mode": info["mode"],
        "controller": info.get("controller"),
        "plant": info.get("plant", "exact"),
        "converge_tol": info["converge_tol"],
        "max_error": info["max_error"],
    }
