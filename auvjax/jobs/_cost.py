"""What a command will cost, estimated before any work, and refusal of what cannot fit.

Memory and disk come from the shapes: the saved trajectory (``horizon / dt /
save_every + 1`` samples of the controller's record, its bytes per sample from
``jax.eval_shape`` of a two-step run, which traces but compiles nothing), the batch's
per-run arrays (the sampled start and vehicle, the final state, the metrics and the
status of each run, all kept to write ``runs.npz``), and the reverse-mode tape of a
gradient (every step's carry of every run in the minibatch). Time comes from the RK4
steps and the rates of :data:`RATES`: a lane of a batch (or a single run) at
``RATES["lane"]`` steps/s, the whole batch at most ``RATES["batch"]`` steps/s, forward
and reverse gradients at fixed multiples. These are rounded-up calibrations of a
2-core x86 machine (benchmarks/README.md, "Throughput"): the time is an order of
magnitude, which is what is needed to see that a request would take days.

:func:`check_cost` refuses (``ConfigError``: one line naming the key, exit 2 on the
command line, before anything is compiled) a request whose memory exceeds the
available memory (``MemAvailable`` of ``/proc/meminfo``, or ``$AUVJAX_MEMORY_LIMIT``
in bytes, suffixes K, M, G, T allowed) or whose outputs exceed the free disk of
``--out``; asks for ``--yes`` for one estimated at more than :data:`ABSURD_S` or at
more than :data:`CROWDED` of the available memory; and
prints the estimate in one line when the job is expected to take more than
:data:`ANNOUNCE_S`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
from typing import NamedTuple, Optional

import jax

from .._errors import ConfigError
from .._simulate import Metrics, simulate
from .._state import State
from .._vehicle import VehicleParams

__all__ = ["Cost", "RATES", "ABSURD_S", "ANNOUNCE_S", "CROWDED", "memory_limit", "time_limit",
           "simulate_cost", "batch_cost", "tune_cost", "manoeuvre_cost", "identify_cost",
           "check_cost"]

#: RK4 steps per second: one lane (a single run, or a run of a small batch), a whole
#: batch at most, and the slowdown of a gradient by forward (per tuned parameter) and
#: reverse mode.
RATES = {"lane": 1e5, "batch": 3e7, "forward_per_param": 1.0, "reverse": 4.0}
#: A request estimated at more than this [s] (a day; ``$AUVJAX_TIME_LIMIT`` instead,
#: if set) needs ``--yes``.
ABSURD_S = 86400.0
#: A job expected to take longer than this [s] prints its estimate first.
ANNOUNCE_S = 5.0
#: A request expected to hold more than this fraction of the available memory needs
#: ``--yes`` (it would starve the machine's other work); more than all of it is refused.
CROWDED = 0.5
#: Peak host memory of a single run per byte of its saved record: the record on the
#: device, XLA's stacked observations before they are cast into it and the host copy
#: (the peak RSS of ``simulate`` grows by 2.6 record bytes per saved sample between
#: 1.5e4 and 4e5 samples; XLA's largest single buffer was 3.4 record bytes in the
#: out-of-memory report of issue 29), rounded up.
_RECORD_FACTOR = 4.0
#: Bytes of host memory per run of a batch besides its arrays (NumPy and Python
#: overheads, the sampling's temporaries), from the peak RSS of 10^5-run batches.
_PER_RUN_OVERHEAD = 256


class Cost(NamedTuple):
    """An estimate: ``memory`` and ``disk`` [bytes], ``seconds``; for the messages, the
    key and value that set the memory (``key``: ``"sim.save_every = 10"``), what the
    memory is (``what``) and the ways out (``remedy``), and the keys that set the time
    (``time_key``)."""

    memory: float
    disk: float
    seconds: float
    key: str
    what: str
    remedy: str
    time_key: str


def _gib(b: float) -> str:
    for unit, s in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if b >= s:
            return f"{b / s:.3g} {unit}"
    return f"{b / 1024:.3g} KiB"


def _duration(s: float) -> str:
    for unit, d in (("days", 86400), ("h", 3600), ("min", 60)):
        if s >= d:
            return f"{s / d:.3g} {unit}"
    return f"{s:.2g} s"


def _parse_bytes(text: str) -> float:
    t = text.strip().upper().rstrip("B")
    mult = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}.get(t[-1:], 1)
    try:
        v = float(t[:-1] if t[-1:] in "KMGT" else t) * mult
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"$AUVJAX_MEMORY_LIMIT must be a positive size in bytes (e.g. "
                          f"8G), got {text!r}")
    return v


def memory_limit() -> Optional[float]:
    """``$AUVJAX_MEMORY_LIMIT`` if set, else ``MemAvailable`` [bytes] (``None`` if it
    cannot be read)."""
    env = os.environ.get("AUVJAX_MEMORY_LIMIT")
    if env:
        return _parse_bytes(env)
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def time_limit() -> float:
    """``$AUVJAX_TIME_LIMIT`` [s] if set, else :data:`ABSURD_S`: the estimate above which
    a command needs ``--yes``."""
    env = os.environ.get("AUVJAX_TIME_LIMIT")
    if not env:
        return ABSURD_S
    try:
        v = float(env)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"$AUVJAX_TIME_LIMIT must be a positive number of seconds, got {env!r}")
    return v


def _itemsize(precision: Optional[str]) -> int:
    return 4 if precision == "float32" else 8


def _bytes_per_sample(sc, opts, plant, controller, params) -> float:
    """Bytes of one saved sample of the run's record (``jax.eval_shape`` of a two-step
    run: traced, not compiled)."""
    short = dataclasses.replace(opts, horizon=2 * opts.dt, save_every=1, control_rate=0.0)
    out = jax.eval_shape(lambda: simulate(sc, short, plant, controller, params).trajectory)
    return float(sum(math.prod(a.shape[1:]) * a.dtype.itemsize
                     for a in jax.tree.leaves(out)))


def simulate_cost(sc, opts, plant, controller, params, runs: int = 1) -> Cost:
    """:class:`Cost` of ``runs`` single runs with saved trajectories (``simulate``,
    ``compare``): the trajectory on the device and its host copy, then on disk."""
    n = opts.n_steps
    seconds = runs * n / RATES["lane"]
    time_key = f"sim.horizon = {opts.horizon!r} with sim.dt = {opts.dt!r}"
    if opts.save_every is None:
        return Cost(0.0, 0.0, seconds, "", "", "", time_key)
    samples = n // opts.save_every + 1
    rough = samples * 8 * 256.0  # an upper bound: a record of at most 256 float64 fields
    lim = memory_limit() or math.inf
    bps = (_bytes_per_sample(sc, opts, plant, controller, params)
           if rough > 0.01 * lim else 8 * 256.0)
    traj = samples * bps
    return Cost(memory=_RECORD_FACTOR * runs * traj, disk=traj * runs, seconds=seconds,
                key=f"sim.save_every = {opts.save_every!r}", time_key=time_key,
                what=f"{samples:.3g} saved samples of {bps:.0f} B ({_gib(traj)} a run, held "
                     f"~{_RECORD_FACTOR:g} times over: on the device, in XLA's buffers and "
                     "on the host)",
                remedy="a larger sim.save_every, sim.save_every = \"none\" (metrics only), a "
                       "shorter sim.horizon or a larger sim.dt")


def batch_cost(n: int, opts, precision: Optional[str], compressed: bool = True) -> Cost:
    """:class:`Cost` of an ``n``-run batch of :class:`auvjax.SimOptions` ``opts``
    (``montecarlo``)."""
    n_steps = opts.n_steps
    per_run = _itemsize(precision) * (2 * len(State._fields) + len(VehicleParams._fields)
                                      + len(Metrics._fields) + 8) + 16
    seconds = n * n_steps / min(n * RATES["lane"], RATES["batch"])
    return Cost(memory=n * (3 * per_run + _PER_RUN_OVERHEAD),
                disk=n * per_run * (0.6 if compressed else 1.0), seconds=seconds,
                key=f"montecarlo.n = {n!r}",
                time_key=f"montecarlo.n = {n!r}, sim.horizon = {opts.horizon!r} with sim.dt "
                         f"= {opts.dt!r}",
                what=f"{n:.3g} runs of {per_run} B of inputs and results each, kept to "
                     "write runs.npz",
                remedy="fewer runs per command (a smaller --n; several --seed values make a "
                       "larger sample)")


def tune_cost(batch: int, heldout: int, steps: int, opts, gradient: str, n_params: int,
              carry_floats: int = 64) -> Cost:
    """:class:`Cost` of a tune: ``steps`` gradients over ``batch`` runs plus the
    held-out evaluations; reverse mode keeps every step's carry (``carry_floats``
    numbers a run) of the minibatch as its tape. ``opts``: the training runs'
    :class:`auvjax.SimOptions`."""
    n_steps, precision = opts.n_steps, opts.precision
    per_grad = (n_params * RATES["forward_per_param"] if gradient == "forward"
                else RATES["reverse"])
    lane = lambda b: min(b * RATES["lane"], RATES["batch"])  # noqa: E731
    seconds = steps * (batch * n_steps * (1 + per_grad) / lane(batch)
                       + heldout * n_steps / lane(heldout) / 10)
    tape = batch * n_steps * carry_floats * _itemsize(precision) if gradient == "reverse" else 0
    return Cost(memory=float(tape), disk=0.0, seconds=seconds,
                key=f"tuning.gradient = {gradient!r}",
                time_key=f"tuning.steps = {steps}, tuning.batch = {batch}, tuning.horizon = "
                         f"{opts.horizon!r} with tuning.dt = {opts.dt!r}",
                what=f"the reverse-mode tape of {batch} runs x {n_steps} steps",
                remedy="tuning.gradient = \"forward\", a smaller tuning.batch, a shorter "
                       "tuning.horizon or a larger tuning.dt")


def manoeuvre_cost(duration: float, dt: float, n_sub: int, columns: int = 16) -> Cost:
    """:class:`Cost` of a trial (``auvjax manoeuvre``) of ``duration / dt`` log rows of
    ``n_sub`` RK4 steps each: the recorded states and forces (``columns`` float64 a row)
    on the device, on the host and in the log."""
    rows, row = duration / dt + 1, 8.0 * columns
    key = f"--duration {duration!r} with --dt {dt!r}"
    return Cost(memory=_RECORD_FACTOR * rows * row, disk=rows * row * 2.5,
                seconds=rows * n_sub / RATES["lane"], key=key,
                time_key=f"{key} and --n-sub {n_sub}", what=f"{rows:.3g} rows of {row:.0f} B",
                remedy="a shorter --duration or a larger --dt")


def identify_cost(rows: int, n_params: int) -> Cost:
    """:class:`Cost` of a fit (``auvjax identify``) of logs of ``rows`` residuals in all
    to ``n_params`` parameters: the dense Jacobian (float64) and its products in the
    solver, about three of it. No time: the solver's steps are not known in advance."""
    jac = 8.0 * rows * n_params
    return Cost(memory=3 * jac, disk=0.0, seconds=0.0, key=f"--log with {rows} residuals",
                time_key="", what=f"a {rows} x {n_params} Jacobian ({_gib(jac)}), about three "
                "times over", remedy="shorter or fewer logs (a log's rows can be thinned), or "
                "fewer --free parameters")


def check_cost(cost: Cost, out=None, *, yes: bool = False, echo=print,
               command: str = "this run") -> None:
    """Refuse what cannot fit, ask ``--yes`` for what would take more than a day, and
    announce the estimate of a job longer than :data:`ANNOUNCE_S` (module docstring)."""
    lim = memory_limit()
    if lim is not None and cost.memory > lim:
        raise ConfigError(f"{cost.key}: {command} needs ~{_gib(cost.memory)} of memory "
                          f"({cost.what}), more than the {_gib(lim)} available; "
                          f"ask for less: {cost.remedy}")
    if lim is not None and cost.memory > CROWDED * lim and not yes:
        raise ConfigError(f"{cost.key}: {command} needs ~{_gib(cost.memory)} of memory "
                          f"({cost.what}), more than half of the {_gib(lim)} available; "
                          f"pass --yes to start it anyway, or ask for less: {cost.remedy}")
    if out is not None and cost.disk > 0:
        try:
            free = shutil.disk_usage(out).free
        except OSError:
            free = None
        if free is not None and cost.disk > free:
            raise ConfigError(f"{cost.key}: {command} writes ~{_gib(cost.disk)} to {str(out)!r}, "
                              f"which has {_gib(free)} free; {cost.remedy}")
    if cost.seconds > time_limit() and not yes:
        raise ConfigError(f"{cost.time_key}: {command} is estimated at "
                          f"~{_duration(cost.seconds)} of computing; pass --yes to start it "
                          "anyway, or ask for less")
    if cost.seconds > ANNOUNCE_S:
        mem = f", memory ~{_gib(cost.memory)}" if cost.memory > 2**20 else ""
        echo(f"estimate: ~{_duration(cost.seconds)} of computing{mem} (an order of "
             "magnitude, compilation not included)")
