"""The loop every tuning method shares: fresh minibatches, held-out selection, atomic
checkpoints, a progress bar, and a stop that can be resumed exactly.

A method supplies one function, ``advance(theta, batch, sub) -> (theta_next, row,
commit)``: the proposed θ after one step on the minibatch ``batch`` (drawn with the key
``sub``), its history row (``loss, tracking, effort, diverged, bad_grad, grad_norm``)
and a ``commit()`` that makes the method's own state (Adam's
moments, CMA-ES's distribution) that of the step. Nothing of the loop's state changes
before the step is committed, so a checkpoint written on Ctrl-C is consistent.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, NamedTuple

import jax
from tqdm.auto import tqdm

from auvjax.batch import is_writer
from auvjax.jobs import check_interrupt

from ._checkpoint import load_state, save_state

__all__ = ["LoopState", "Outcome", "heldout_best", "initial_state", "restore", "checkpoint",
           "drive"]


class LoopState(NamedTuple):
    """Everything the loop carries from step to step (a checkpoint holds all of it)."""

    theta: Any
    best_theta: Any
    key: Any
    step: int
    history: list
    baseline: dict
    best_J: float
    best_step: int


#: What a tuning method returns: the :class:`LoopState` at the end.
Outcome = LoopState


def initial_state(theta0, key, baseline: dict) -> LoopState:
    """The state before step 1: θ0 is the best so far, at the held-out ``baseline``."""
    return LoopState(theta=theta0, best_theta=theta0, key=key, step=0, history=[],
                     baseline=baseline, best_J=baseline["objective"], best_step=0)


def _meta(state: LoopState, fp: dict) -> dict:
    rows = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in h.items()}
            for h in state.history]
    return dict(step=state.step, history=rows, baseline=state.baseline,
                best_heldout=state.best_J, best_step=state.best_step, fingerprint=fp)


def checkpoint(ckpt, state: LoopState, fp: dict, tree, extra=None) -> None:
    """Write the checkpoint of ``state`` (the method's arrays ``tree`` and ``extra``);
    nothing without a path, and only in process 0 of several."""
    if ckpt is None or not is_writer():
        return
    save_state(ckpt, tree, state.key, _meta(state, fp), extra)


def restore(ckpt, template, extra=()):
    """``(tree, partial LoopState, ext)`` of a checkpoint: the method's arrays (shaped
    like ``template``) and the loop's state with θ and the best θ left to the method."""
    out = load_state(ckpt, template, extra)
    (tree, key, meta), ext = out[:3], (out[3] if extra else {})
    history = [{k: (math.nan if v is None else v) for k, v in h.items()}
               for h in meta["history"]]
    state = LoopState(theta=None, best_theta=None, key=key, step=meta["step"],
                      history=history, baseline=meta["baseline"],
                      best_J=meta["best_heldout"], best_step=meta["best_step"])
    return tree, state, ext


def heldout_best(model, s, heldout, theta, step: int, rec: dict, best_J: float, baseline):
    """The held-out evaluation after ``step`` (every ``s.eval_every`` steps and at the
    last), shared by every method: fills ``rec["heldout"]``, ``rec["heldout_diverged"]``
    and returns ``(theta, J, step)`` if ``theta`` is the new best (a lower held-out
    objective, diverging no more than the paper's gains), else ``None``."""
    if step % s.eval_every and step != s.steps:
        return None
    h = model.value(theta, heldout)
    rec["heldout"], rec["heldout_diverged"] = float(h.objective), float(h.diverged)
    if float(h.objective) < best_J and float(h.diverged) <= baseline["diverged"]:
        return (theta, float(h.objective), step)
    return None


def _postfix(state: LoopState, rec: dict) -> dict:
    last_h = next((r["heldout"] for r in reversed(state.history)
                   if not math.isnan(r["heldout"])), math.nan)
    out = dict(loss=f"{rec['loss']:.4g}")
    if not math.isnan(last_h):  # none before the first held-out evaluation
        out["heldout"] = f"{last_h:.4g}"
    if not math.isnan(rec["grad_norm"]):
        out["gnorm"] = f"{rec['grad_norm']:.3g}"
    return out


def drive(model, s, heldout, draw, state: LoopState, advance: Callable,
          save: Callable[[LoopState], None], *, stop_after=None, progress=True,
          desc="tune", unit="step") -> LoopState:
    """Run steps ``state.step + 1 .. s.steps`` (at most ``stop_after`` of them): each
    draws a fresh minibatch, advances the method, scores the held-out batch every
    ``s.eval_every`` steps, commits, and checkpoints (``save(state)``) every
    ``s.checkpoint_every`` steps, at the last, at a stop and on Ctrl-C."""
    bar = None
    if progress:
        bar = tqdm(total=s.steps, initial=state.step, desc=desc, unit=unit,
                   dynamic_ncols=True)
    t0 = time.perf_counter() - (state.history[-1]["wall"] if state.history else 0.0)
    done_here = 0
    try:
        while state.step < s.steps and (stop_after is None or done_here < stop_after):
            key_next, sub = jax.random.split(state.key)
            theta_next, row, commit = advance(state.theta, draw(sub), sub)
            check_interrupt()  # a Ctrl-C lost in a callback while the step compiled
            rec = dict(step=state.step + 1, **row, heldout=math.nan, heldout_diverged=math.nan)
            new_best = heldout_best(model, s, heldout, theta_next, state.step + 1, rec,
                                    state.best_J, state.baseline)
            rec["wall"] = time.perf_counter() - t0
            commit()  # the step is taken: nothing above changed the state
            state = state._replace(theta=theta_next, key=key_next, step=state.step + 1,
                                   history=state.history + [rec])
            if new_best:
                state = state._replace(best_theta=new_best[0], best_J=new_best[1],
                                       best_step=new_best[2])
            done_here += 1
            if state.step % s.checkpoint_every == 0 or state.step == s.steps:
                save(state)
            if bar is not None:
                bar.set_postfix(**_postfix(state, rec), refresh=False)
                bar.update(1)
    except KeyboardInterrupt:
        save(state)
        raise
    finally:
        if bar is not None:
            bar.close()
    save(state)
    return state
