"""The ``manoeuvre`` and ``identify`` jobs.

``manoeuvre_job`` runs one trial (:mod:`auvjax.ident.manoeuvres`) on the configured plant
(the ``[vehicle]`` and ``[plant]`` sections; ``--controller`` closes the loop with a
configured controller on the scenario's path) and writes one log file
(:mod:`auvjax.ident.logs`).

``identify_job`` fits the vehicle to logs (:func:`auvjax.ident.fit`) and writes, in
``--out DIR``:

``vehicle.toml``
    a ``[vehicle]`` section with every Table 1 parameter (the fitted ones and the
    rest from the start), loadable by ``auvjax simulate --config``, ``montecarlo`` and
    ``tune``.
``fit.json``
    the estimates, their standard errors (Gauss-Newton covariance with the residual
    variance), the correlation matrix, the condition number, the held parameters and
    the warnings (the parameters that cannot be separated or identified), the cost,
    the solver's steps and whether it converged; a fitted current (components, and the
    ``[plant]`` keys ``current_speed``, ``current_direction``) and sensor biases.
``figures/``
    the fitted run over each log's columns, the residuals, the correlation matrix.

Everything is written to a temporary directory beside ``DIR`` and renamed into place
at the end, so an error leaves nothing half-written. Returns 0, or 1 for a fit that did
not converge (outputs still written, flagged).
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from .._errors import ConfigError
from .._userpaths import prepare_out_dir, prepare_out_file
from ..outputs import atomic_path, write_json, write_text
from .._vehicle import VehicleParams
from ..config import plant_from_config
from ..config.schema import toml_value
from ..ident import fit as fit_logs
from ..ident import DEFAULT_SEGMENT, read_log, write_log
from ..ident.manoeuvres import add_noise, check_manoeuvre, run_manoeuvre, select_columns
from ..plants.nominal import NominalPlant
from ..plots.identify import write_identify_figures
from ._cost import check_cost, identify_cost, manoeuvre_cost

__all__ = ["manoeuvre_job", "identify_job", "vehicle_toml"]


def manoeuvre_job(cfg, manoeuvre, out, noise=None, columns=None, controller=None,
                  bias=None, echo=print, yes: bool = False) -> int:
    """Run ``manoeuvre`` on the plant of the :class:`auvjax.Config` ``cfg`` and write the
    log to ``out`` (``.csv`` or ``.npz``); ``controller``: a configured controller. A trial
    that cannot fit is refused, one past a day needs ``yes`` (:func:`check_cost`)."""
    suffix = Path(out).suffix.lower()
    if suffix not in (".csv", ".npz"):
        raise ConfigError(f"--out must name a .csv or .npz file, got {str(out)!r}")
    path = prepare_out_file(out, suffix=suffix)
    check_manoeuvre(manoeuvre)  # its keys first, then its cost
    check_cost(manoeuvre_cost(manoeuvre.duration, manoeuvre.dt, manoeuvre.n_sub), path.parent,
               yes=yes, echo=echo, command="manoeuvre")
    plant = plant_from_config(cfg) or NominalPlant(cfg.scenario.vehicle)
    ctrl = None if controller is None else controller
    log = run_manoeuvre(manoeuvre, plant, ctrl and ctrl.controller, cfg.scenario,
                        ctrl and ctrl.params)
    if noise or bias:
        log = add_noise(log, noise or {}, manoeuvre.seed, bias=bias)
    if columns:
        log = select_columns(log, columns)
    with atomic_path(path) as tmp:
        write_log(log, tmp)
    echo(f"{manoeuvre.kind}: {len(log.t)} rows over {log.t[-1]:.4g} s, columns "
         f"{', '.join(log.columns())} -> {path}")
    return 0


def vehicle_toml(vp: VehicleParams) -> str:
    """A ``[vehicle]`` section with every field of ``vp``."""
    return "[vehicle]\n" + "".join(f"{k} = {toml_value(float(v))}\n"
                                   for k, v in vp._asdict().items())


def _report(res) -> dict:
    names = list(res.names)
    return {
        "converged": res.converged, "steps": res.steps, "cost": res.cost,
        "residual_variance": res.residual_variance,
        "estimates": dict(zip(names, map(float, res.estimates))),
        "standard_errors": dict(zip(names, map(float, res.se))),
        "correlation": np.round(res.correlation, 6).tolist(), "parameters": names,
        "condition_number": res.condition, "held": res.held, "warnings": list(res.warnings),
        "derived": {k: float(getattr(res.vehicle, k)) for k in ("m_u", "m_v", "m_r")},
        "vehicle": {k: float(v) for k, v in res.vehicle._asdict().items()},
        "current": None if res.current is None else _current(res.current),
        "bias": res.bias,
    }


def _current(c) -> dict:
    """The fitted current, also as the ``[plant]`` keys of a steady current."""
    vx, vy = c
    return {"V_x": vx, "V_y": vy, "current_speed": math.hypot(vx, vy),
            "current_direction": math.atan2(vy, vx)}


def identify_job(cfg, log_paths, free, outdir, sigma=None, segment=DEFAULT_SEGMENT, n_sub=10,
                 max_steps=200, progress=True, figures=True, echo=print) -> int:
    """Fit the vehicle of ``cfg`` (the start) to the logs and write ``outdir``."""
    logs = [read_log(p) for p in log_paths]  # every log checked before any work
    # the Jacobian's columns: the free parameters (a current is two) and the six initial
    # states of every shooting segment (a bad --segment is refused by the fit, by name)
    if isinstance(segment, (int, float)) and math.isfinite(segment) and segment > 0:
        segments = sum(math.ceil((log.t[-1] - log.t[0]) / segment) for log in logs)
        rows = sum(len(log.t) * len(log.columns()) for log in logs)
        check_cost(identify_cost(rows, len(free) + 1 + 6 * segments), echo=echo,
                   command="identify")
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        prepare_out_dir(out)  # raises, naming --out
    parent = prepare_out_dir(out.parent if str(out.parent) else ".")
    bar = tqdm(total=max_steps, unit="step", desc="identify", disable=not progress,
               leave=False)

    def tick(steps, cost):
        bar.n = min(steps, max_steps)
        bar.set_postfix(cost=f"{cost:.3e}")
        bar.refresh()

    try:
        res = fit_logs(logs, free, cfg.scenario.vehicle, sigma=sigma, segment=segment,
                       n_sub=n_sub, max_steps=max_steps, progress=tick)
    finally:
        bar.close()
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}-"))
    try:
        write_text(tmp / "vehicle.toml", vehicle_toml(res.vehicle))
        write_json(tmp / "fit.json", _report(res))
        if figures:
            write_identify_figures(logs, res, tmp / "figures")
        if not out.exists():
            os.replace(tmp, out)
        else:  # replace our outputs only, not what else the directory holds
            for item in tmp.iterdir():
                old = out / item.name
                if old.is_dir():
                    shutil.rmtree(old)
                os.replace(item, old)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    for w in res.warnings:
        print(f"auvjax: warning: {w}", file=sys.stderr)
    lines = [f"{n} = {e:.6g} +- {s:.2g}" for n, e, s in zip(res.names, res.estimates, res.se)]
    echo(f"fit: {'converged' if res.converged else 'NOT converged'} in {res.steps} steps, "
         f"cost {res.cost:.3e}, condition number {res.condition:.3g}\n  " + "\n  ".join(lines)
         + f"\noutputs in {out}")
    return 0 if res.converged else 1
