"""The tuning loop: optax Adam on the log-gains, fresh minibatches, held-out selection,
atomic checkpoints and exact resume.

Each step ``k = 1..steps``:

1. ``key, sub = split(key)``; a fresh minibatch of ``batch`` runs is drawn from the
   ``[montecarlo]`` distributions with ``sub``;
2. ``(J, ∇J)`` at the current θ (:class:`tuning._cost.CostModel`); the gradient's
   global norm is clipped to ``clip_norm``; Adam with a cosine-decayed step size
   (``learning_rate`` -> ``learning_rate * lr_final`` over ``steps``) updates θ;
3. every ``eval_every`` steps (and at the last one) the updated θ is scored on the
   fixed held-out batch (drawn once from the seed); the best held-out θ whose diverged
   fraction does not exceed that of the starting gains is kept;
4. every ``checkpoint_every`` steps (and at the last one, at a step limit, and on
   Ctrl-C) ``DIR/checkpoint/state.npz`` is replaced atomically (temp file +
   ``os.replace``) with θ, the optimiser state, the PRNG key, the best θ and the
   history. Resuming restores all of them, so a run stopped and resumed ends with
   exactly the same gains as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from typing import Any, Optional

import jax
import jax.numpy as jnp
import numpy as np
import optax

from auvjax import (ConfigError, SimOptions, check_options, is_writer, plant_errors,
                    plant_from_config)

from ._cost import GRADIENTS, CostModel, CostWeights
from ._params import ParamSpace, parse_tune
from ._sampling import batch_sampler, sample_batch

__all__ = ["TuneSettings", "settings_from_config", "TuneResult", "tune"]

CHECKPOINT = os.path.join("checkpoint", "state.npz")


@dataclasses.dataclass(frozen=True)
class TuneSettings:
    """The validated ``[tuning]`` section (see ``auvjax.SCHEMA['tuning']``)."""

    w_x: float
    w_y: float
    w_psi: float
    lam: float
    tau_u_bar: float
    tau_v_bar: float
    tau_r_bar: float
    penalty: float
    horizon: float
    dt: float
    precision: str
    gradient: str
    remat: bool
    batch: int
    steps: int
    seed: int
    learning_rate: float
    lr_final: float
    clip_norm: float
    eval_every: int
    heldout: int
    checkpoint_every: int
    tune: tuple

    def weights(self) -> CostWeights:
        return CostWeights(**{k: getattr(self, k) for k in CostWeights._fields})

    def sim_options(self, sim: SimOptions) -> SimOptions:
        """Training-run options: ``[tuning]`` dt/horizon/precision; everything else
        (mode, max_error, derivatives, ...) from ``[sim]``."""
        return dataclasses.replace(sim, dt=self.dt, horizon=self.horizon, save_every=None,
                                   precision=self.precision,
                                   checkpoint=self.remat and self.gradient == "reverse")

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["tune"] = list(self.tune)
        return d


def settings_from_config(cfg, steps=None, batch=None, seed=None, tune=None) -> TuneSettings:
    """Validate ``cfg["tuning"]`` (with CLI overrides) into :class:`TuneSettings`.

    Raises :class:`auvjax.ConfigError` naming ``tuning.<key>`` and the value.
    """
    t = dict(cfg.sections["tuning"])
    for k, v in (("steps", steps), ("batch", batch), ("seed", seed), ("tune", tune)):
        if v is not None:
            t[k] = v

    def need(key, ok, what):
        if not ok(t[key]):
            raise ConfigError(f"tuning.{key} must be {what}, got {t[key]!r}")

    for k in ("w_x", "w_y", "w_psi", "lambda"):
        need(k, lambda v: v >= 0, ">= 0")
    if t["w_x"] == t["w_y"] == t["w_psi"] == t["lambda"] == 0:
        raise ConfigError("tuning: all weights w_x, w_y, w_psi, lambda are 0; the cost is 0")
    for k in ("tau_u_bar", "tau_v_bar", "tau_r_bar", "penalty", "learning_rate", "clip_norm"):
        need(k, lambda v: v > 0, "> 0")
    need("lr_final", lambda v: 0 < v <= 1, "in (0, 1]")
    for k in ("batch", "steps", "eval_every", "heldout", "checkpoint_every"):
        need(k, lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,
             "an integer >= 1")
    need("seed", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
         "an integer >= 0")
    if t["gradient"] not in GRADIENTS:
        raise ConfigError(f"tuning.gradient must be one of {', '.join(GRADIENTS)}; "
                          f"got {t['gradient']!r}")
    names = parse_tune(t["tune"])
    s = TuneSettings(
        w_x=t["w_x"], w_y=t["w_y"], w_psi=t["w_psi"], lam=t["lambda"],
        tau_u_bar=t["tau_u_bar"], tau_v_bar=t["tau_v_bar"], tau_r_bar=t["tau_r_bar"],
        penalty=t["penalty"], horizon=t["horizon"], dt=t["dt"], precision=t["precision"],
        gradient=t["gradient"], remat=t["remat"], batch=t["batch"], steps=t["steps"],
        seed=t["seed"], learning_rate=t["learning_rate"], lr_final=t["lr_final"],
        clip_norm=t["clip_norm"], eval_every=t["eval_every"], heldout=t["heldout"],
        checkpoint_every=t["checkpoint_every"], tune=names,
    )

    try:
        check_options(dataclasses.replace(s.sim_options(cfg.sim), precision=None))
    except ValueError as exc:
        raise ConfigError(str(exc).replace("sim.", "tuning.")) from None
    return s


def make_optimizer(s: TuneSettings):
    """Clip by global norm, then Adam with a cosine-decayed step size."""
    sched = optax.cosine_decay_schedule(s.learning_rate, s.steps, alpha=s.lr_final)
    return optax.chain(optax.clip_by_global_norm(s.clip_norm), optax.adam(sched))


@dataclasses.dataclass
class TuneResult:
    """Outcome of :func:`tune`.

    Attributes:
        theta / best_theta: final and best held-out log-parameters (dicts of floats).
        values / best_values: the physical values of those.
        baseline: held-out :class:`CostAux` of the starting (paper) gains, as a dict.
        best_heldout: held-out cost of ``best_theta``; ``best_step`` its step.
        history: one dict per step (``step, loss, tracking, effort, diverged, grad_norm,
            heldout, heldout_diverged, wall``); ``heldout`` is NaN between evaluations.
        step: steps done; ``finished``: ``step == steps``.
    """

    settings: TuneSettings
    space: ParamSpace
    theta: dict
    best_theta: dict
    values: dict
    best_values: dict
    baseline: dict
    best_heldout: float
    best_step: int
    history: list
    step: int
    finished: bool
    model: Any = None
    heldout_batch: Any = None
    scenario: Any = None


def _aux_dict(aux) -> dict:
    return {k: float(v) for k, v in aux._asdict().items()}


def _fingerprint(s: TuneSettings, cfg, controller=None) -> dict:
    secs = {k: v for k, v in cfg.sections.items() if k != "tuning"}
    fp = {"settings": s.as_dict(), "config": json.loads(json.dumps(secs, default=str))}
    if controller is not None:
        fp["controller"] = repr(controller)
    return fp


def _save(path, tree, key, meta):
    leaves = jax.tree.leaves(tree)
    arrays = {f"leaf_{i}": np.asarray(x) for i, x in enumerate(leaves)}
    arrays["key"] = np.asarray(jax.random.key_data(key))
    arrays["meta"] = np.array(json.dumps(meta))
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _load(path, template):
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        treedef = jax.tree.structure(template)
        n = treedef.num_leaves
        leaves = [z[f"leaf_{i}"] for i in range(n)]
        key = jax.random.wrap_key_data(jnp.asarray(z["key"]))
    tmpl_leaves = jax.tree.leaves(template)
    leaves = [jnp.asarray(l, dtype=jnp.asarray(t).dtype) for l, t in zip(leaves, tmpl_leaves)]
    return jax.tree.unflatten(treedef, leaves), key, meta


def _first_difference(a, b, prefix=""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _first_difference(a.get(k), b.get(k), f"{prefix}{k}.")
            if d:
                return d
        return None
    return None if a == b else (prefix.rstrip("."), a, b)


def tune(cfg, settings: TuneSettings, out_dir: Optional[str] = None, resume: bool = False,
         stop_after: Optional[int] = None, progress: bool = True,
         controller=None) -> TuneResult:
    """Run (or resume) the tuning loop of the module docstring.

    Args:
        cfg: a :class:`auvjax.Config` (scenario, ``[montecarlo]``, ``[sim]`` mode).
        settings: :class:`TuneSettings`.
        out_dir: directory for ``checkpoint/state.npz`` (None: no checkpoints).
        resume: continue from the checkpoint in ``out_dir``.
        stop_after: stop after this many steps of *this* call (checkpoint written),
            as if interrupted; ``None`` runs to ``settings.steps``.
        progress: show a tqdm bar (loss, held-out loss, gradient norm).
        controller: the :class:`auvjax.Controller` of the runs (default: the paper's, in
            ``[sim] mode``); the tuned names set the scenario values its default
            parameters read.
    """
    s = settings
    ckpt = os.path.join(out_dir, CHECKPOINT) if out_dir else None
    fp = _fingerprint(s, cfg, controller)
    if resume:  # refuse before any work
        if not ckpt or not os.path.exists(ckpt):
            raise ValueError(f"--resume: no checkpoint at {ckpt!r}")
        with np.load(ckpt, allow_pickle=False) as z:
            diff = _first_difference(json.loads(str(z["meta"]))["fingerprint"], fp)
        if diff:
            raise ValueError(
                f"--resume: the checkpoint in {out_dir!r} was written with {diff[0]} = "
                f"{diff[1]!r}, now {diff[2]!r}; use the same settings or a new --out")
    elif ckpt and os.path.exists(ckpt):
        raise ValueError(f"{out_dir!r} already holds a checkpoint; pass --resume to "
                         "continue it, or choose another --out")
    sc = cfg.scenario
    mc = cfg.sections.get("montecarlo")
    space = ParamSpace(s.tune)
    opts = s.sim_options(cfg.sim)
    plant, errors = plant_from_config(cfg), plant_errors(cfg)
    model = CostModel(sc, space, opts, s.weights(), gradient=s.gradient, plant=plant,
                      plant_errors=errors, controller=controller)
    tx = make_optimizer(s)
    theta0 = space.to_theta(sc)
    opt0 = tx.init(theta0)
    k_held, k_train = jax.random.split(jax.random.key(s.seed))
    heldout = sample_batch(k_held, s.heldout, sc, mc)
    draw = batch_sampler(s.batch, sc, mc)

    @jax.jit
    def update(theta, opt_state, g):
        upd, opt_state = tx.update(g, opt_state, theta)
        return optax.apply_updates(theta, upd), opt_state

    template = (theta0, opt0, theta0)
    if resume:
        (theta, opt_state, best_theta), key, meta = _load(ckpt, template)
        step, history = meta["step"], meta["history"]
        baseline, best_J, best_step = meta["baseline"], meta["best_heldout"], meta["best_step"]
        history = [{k: (math.nan if v is None else v) for k, v in h.items()} for h in history]
    else:
        theta, opt_state, best_theta, key = theta0, opt0, theta0, k_train
        step, history, best_step = 0, [], 0
        baseline = _aux_dict(model.value(theta0, heldout))
        best_J = baseline["J"]

    def save():
        if ckpt is None or not is_writer():  # several processes: process 0 writes
            return
        meta = dict(step=step, history=[{k: (None if isinstance(v, float) and math.isnan(v)
                                             else v) for k, v in h.items()} for h in history],
                    baseline=baseline, best_heldout=best_J, best_step=best_step,
                    fingerprint=fp)
        _save(ckpt, (theta, opt_state, best_theta), key, meta)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=s.steps, initial=step, desc="tune", unit="step", dynamic_ncols=True)
    t0 = time.perf_counter() - (history[-1]["wall"] if history else 0.0)
    done_here = 0
    try:
        while step < s.steps and (stop_after is None or done_here < stop_after):
            key_next, sub = jax.random.split(key)
            batch = draw(sub)
            aux, g = model.value_and_grad(theta, batch)
            gnorm = float(optax.tree.norm(g))
            theta_next, opt_next = update(theta, opt_state, g)
            rec = dict(step=step + 1, loss=float(aux.J), tracking=float(aux.tracking),
                       effort=float(aux.effort), diverged=float(aux.diverged),
                       bad_grad=int(aux.bad_grad), grad_norm=gnorm, heldout=math.nan,
                       heldout_diverged=math.nan)
            new_best = None
            if (step + 1) % s.eval_every == 0 or step + 1 == s.steps:
                h = model.value(theta_next, heldout)
                rec["heldout"], rec["heldout_diverged"] = float(h.J), float(h.diverged)
                if float(h.J) < best_J and float(h.diverged) <= baseline["diverged"]:
                    new_best = (theta_next, float(h.J), step + 1)
            rec["wall"] = time.perf_counter() - t0
            # commit the step (nothing above changed the state)
            theta, opt_state, key, step = theta_next, opt_next, key_next, step + 1
            history.append(rec)
            if new_best:
                best_theta, best_J, best_step = new_best
            done_here += 1
            if step % s.checkpoint_every == 0 or step == s.steps:
                save()
            if bar is not None:
                last_h = next((r["heldout"] for r in reversed(history)
                               if not math.isnan(r["heldout"])), math.nan)
                bar.set_postfix(loss=f"{rec['loss']:.4g}", heldout=f"{last_h:.4g}",
                                gnorm=f"{gnorm:.3g}", refresh=False)
                bar.update(1)
    except KeyboardInterrupt:
        save()
        raise
    finally:
        if bar is not None:
            bar.close()
    save()
    to_f = lambda th: {k: float(v) for k, v in th.items()}
    vals = lambda th: {k: float(v) for k, v in space.values(th, sc).items()}
    return TuneResult(s, space, to_f(theta), to_f(best_theta), vals(theta), vals(best_theta),
                      baseline, best_J, best_step, history, step, step == s.steps, model,
                      heldout, sc)
