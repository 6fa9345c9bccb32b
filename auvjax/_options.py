"""Static options of a run (:class:`SimOptions`), their validation, and the one rule
from a precision setting to a dtype."""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["SimOptions", "PRECISIONS", "CHECKPOINTS", "check_options", "checkpoint_scheme",
           "control_steps", "run_dtype", "cast"]

#: Precisions of a run; ``None`` means JAX's default float.
PRECISIONS = ("float32", "float64")

#: Reverse-mode checkpointing schemes of :attr:`SimOptions.checkpoint` (compared by
#: ``benchmarks/bench_tuning.py grad``; see docs/tuning.md "Gradient cost"):
#:
#: * ``"step"``: ``jax.checkpoint`` of each RK4 step; the backward pass recomputes the
#:   whole step, transcendentals included. Memory: one carry per step.
#: * ``"pointwise"``: the same, with a policy that saves the outputs of the expensive
#:   pointwise primitives (sin, cos, atan2, exp, log, pow, sqrt, tanh, ...) computed in
#:   the forward pass (the derivative's own cos of a sin included), so the backward pass
#:   recomputes only arithmetic. Memory: those outputs for every step.
#: * ``"nested"``: two-level (√T) checkpointing: the steps run in segments of
#:   ``⌈√T⌉``; only each segment's first carry is stored, and the backward pass
#:   recomputes one segment at a time with ``"step"`` inside it. Memory: ``√T``
#:   carries plus one segment's carries.
#:
#: ``checkpoint=True`` selects :data:`CHECKPOINT_BEST`: ``"step"``, one carry per step
#: (``"pointwise"`` keeps more per step and was measured the slower; docs/tuning.md).
CHECKPOINTS = ("step", "pointwise", "nested")
CHECKPOINT_BEST = "step"


@dataclasses.dataclass(frozen=True)
class SimOptions:
    """Static options of a run (hashable; changing them recompiles).

    Attributes:
        dt: RK4 step [s].
        horizon: simulated time [s]; must be a whole number of steps.
        save_every: store every n-th step in :attr:`Solution.trajectory`; ``None``
            stores nothing (only :class:`Metrics`), for batches and gradients.
        precision: ``"float32"``, ``"float64"`` or ``None`` (JAX's default float).
        max_error: bound on ``|x_e|, |y_e|`` [m] beyond which a run is diverged.
        checkpoint: reverse-mode checkpointing: ``False`` (none: every residual of
            every step is stored), ``True`` (the best measured scheme,
            :data:`CHECKPOINT_BEST`) or one of :data:`CHECKPOINTS`. The forward pass
            and the gradient's values are the same for all (to round-off).
        control_rate: the controller's sampling rate ``1 / T_c`` [Hz]: it is evaluated
            at ``t_j = j T_c`` and its outputs are held (zero-order hold) over the RK4
            steps between (:func:`control_steps`; docs/guide.md "Sampled-data
            control"). ``0`` (the default): continuous, evaluated in every RK4 stage.
            ``T_c`` must be a whole number of steps ``dt``.

    The controller's own choices (the paper's ``mode`` and ``derivatives``) are fields
    of the controller (:class:`auvjax.PaperController`), not options of the run.
    """

    dt: float = 0.01
    horizon: float = 150.0
    save_every: Optional[int] = 10
    precision: Optional[str] = None
    max_error: float = 1000.0
    checkpoint: bool | str = False
    control_rate: float = 0.0

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps, ``horizon / dt`` (validated: a whole number)."""
        return check_options(self)


def check_options(opts: SimOptions) -> int:
    """Validate :class:`SimOptions` (``ValueError`` naming ``sim.<key>``); return the
    number of steps."""
    for key in ("dt", "horizon", "max_error", "control_rate"):
        val = getattr(opts, key)
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise ValueError(f"sim.{key} must be a number, got {val!r}")
        if not math.isfinite(val):
            raise ValueError(f"sim.{key} must be finite, got {val!r}")
    if opts.horizon <= 0:
        raise ValueError(f"sim.horizon must be > 0, got {opts.horizon!r}")
    if opts.dt <= 0:
        raise ValueError(f"sim.dt must be > 0, got {opts.dt!r}")
    if opts.dt > opts.horizon:
        raise ValueError(f"sim.dt must be <= sim.horizon = {opts.horizon!r}, got {opts.dt!r}")
    if opts.max_error <= 0:
        raise ValueError(f"sim.max_error must be > 0, got {opts.max_error!r}")
    control_steps(opts)
    checkpoint_scheme(opts.checkpoint)
    if opts.precision not in (None,) + PRECISIONS:
        raise ValueError(f"sim.precision must be 'float32' or 'float64', got {opts.precision!r}")
    if opts.precision == "float64" and not jax.config.jax_enable_x64:
        raise ValueError(
            "sim.precision = 'float64' needs 64-bit JAX: call "
            "jax.config.update('jax_enable_x64', True) first (the CLI does this)"
        )
    n = round(opts.horizon / opts.dt)
    if abs(n * opts.dt - opts.horizon) > 1e-9 * max(1.0, opts.horizon):
        raise ValueError(
            f"sim.horizon = {opts.horizon!r} must be a whole number of steps sim.dt = {opts.dt!r}"
        )
    se = opts.save_every
    if se is not None:
        if isinstance(se, bool) or not isinstance(se, int) or se < 1:
            raise ValueError(f"sim.save_every must be a positive integer, got {se!r}")
        if n % se:
            raise ValueError(
                f"sim.save_every = {se} must divide the number of steps "
                f"horizon/dt = {n}"
            )
    return n


def control_steps(opts: SimOptions) -> Optional[int]:
    """RK4 steps per control period, ``T_c / dt = 1 / (control_rate dt)``, or ``None``
    for continuous control (``control_rate = 0``); ``ValueError`` naming
    ``sim.control_rate`` for a negative rate, one above the integration rate ``1 / dt``,
    or a period that is not a whole number of steps (relative tolerance 1e-9)."""
    rate, dt = opts.control_rate, opts.dt
    if rate == 0:
        return None
    if rate < 0:
        raise ValueError(f"sim.control_rate must be >= 0 [Hz] (0 = continuous), got {rate!r}")
    if rate * dt > 1.0 + 1e-9:
        raise ValueError(f"sim.control_rate = {rate!r} Hz must be <= the integration rate "
                         f"1/sim.dt = {1.0 / dt!r} Hz")
    m = round(1.0 / (rate * dt))
    if abs(m * rate * dt - 1.0) > 1e-9:
        raise ValueError(f"sim.control_rate = {rate!r} Hz: its period 1/rate = "
                         f"{1.0 / rate:.6g} s must be a whole number of steps sim.dt = {dt!r} s")
    return m


def checkpoint_scheme(checkpoint):
    """The scheme of a :attr:`SimOptions.checkpoint` value (``None`` for no
    checkpointing); ``ValueError`` naming ``sim.checkpoint`` for anything else."""
    if checkpoint is False or checkpoint is None:
        return None
    if checkpoint is True:
        return CHECKPOINT_BEST
    if checkpoint in CHECKPOINTS:
        return checkpoint
    raise ValueError(f"sim.checkpoint must be true, false or one of {', '.join(CHECKPOINTS)}; "
                     f"got {checkpoint!r}")


def run_dtype(precision: Optional[str]):
    """The dtype of a run at ``precision``: that float type, or JAX's default float
    (float64 with x64 enabled, else float32) for ``None``."""
    return jnp.dtype(precision) if precision else jnp.dtype(jnp.result_type(float))


def cast(tree, dtype):
    """Cast every numeric leaf of ``tree`` (Python numbers included) to ``dtype``.

    Integer leaves become floats too, so that a user's ``Gains(k2=10)`` can be
    differentiated; booleans are left alone.
    """

    def f(x):
        if isinstance(x, (bool, np.bool_)):
            return x
        arr = jnp.asarray(x)
        if jnp.issubdtype(arr.dtype, jnp.number):
            return arr.astype(dtype)
        return arr

    return jax.tree.map(f, tree)
