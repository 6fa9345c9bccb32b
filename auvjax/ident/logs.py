"""Logged runs: the one format that :mod:`auvjax.ident` reads and writes.

A log is a table of rows ``t, x, y, psi, u, v, r, tau_u, tau_v, tau_r`` in SI units:
time [s] (strictly increasing), the inertial position [m] and heading [rad] of (1),
the body-frame velocities over ground [m/s, m/s, rad/s] of (2), and the forces and
torque commanded to the vehicle [N, N, N m].

* Any subset of the six state columns may be present, each at its own rate: a sample
  that a sensor did not give is an empty CSV cell or ``NaN`` in an ``.npz``; an absent
  column is entirely missing. At least one state column is required.
* The forces are held from one row to the next (zero-order hold): the row at ``t_k``
  gives the force applied on ``[t_k, t_k+1)``, as a controller running at the log rate
  commands it. A force column may be absent (that force is 0, e.g. a vehicle without
  a lateral thruster); a present one may not have a missing value.

Files: CSV with a header naming the columns (any order, a subset of the names above),
or ``.npz`` with one 1-D array per column. Every problem names the file, the column
and the row (CSV rows counted from 1 after the header) in a one-line
:class:`auvjax.ConfigError`.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._errors import ConfigError
from .._userpaths import read_npz
from ..outputs import save_npz, write_text

__all__ = ["Log", "STATE_COLUMNS", "FORCE_COLUMNS", "COLUMNS", "read_log", "write_log",
           "make_log", "force_at"]

STATE_COLUMNS = ("x", "y", "psi", "u", "v", "r")
FORCE_COLUMNS = ("tau_u", "tau_v", "tau_r")
COLUMNS = ("t",) + STATE_COLUMNS + FORCE_COLUMNS


class Log(NamedTuple):
    """One logged run (NumPy arrays, float64).

    Attributes:
        t: sample times, shape ``(N,)``, strictly increasing [s].
        state: ``(N, 6)`` samples of ``x, y, psi, u, v, r``; ``NaN`` where not measured.
        tau: ``(N, 3)`` forces ``tau_u, tau_v, tau_r`` held on ``[t_k, t_k+1)``.
        name: where it came from (a file name), for messages.
    """

    t: np.ndarray
    state: np.ndarray
    tau: np.ndarray
    name: str = "log"

    @property
    def measured(self) -> tuple:
        """The state columns with at least one sample."""
        return tuple(c for i, c in enumerate(STATE_COLUMNS)
                     if np.any(np.isfinite(self.state[:, i])))

    def columns(self) -> dict:
        """``{column: array}`` of the measured state columns, all forces and ``t``."""
        out = {"t": self.t}
        out.update({c: self.state[:, i] for i, c in enumerate(STATE_COLUMNS)
                    if c in self.measured})
        out.update({c: self.tau[:, i] for i, c in enumerate(FORCE_COLUMNS)})
        return out


def make_log(columns: dict, name: str = "log") -> Log:
    """A validated :class:`Log` from ``{column: 1-D array}`` (the names of
    :data:`COLUMNS`; absent state columns are unmeasured, absent forces are 0)."""
    unknown = [k for k in columns if k not in COLUMNS]
    if unknown:
        raise ConfigError(f"{name}: unknown column {unknown[0]!r} (columns: {', '.join(COLUMNS)})")
    if "t" not in columns:
        raise ConfigError(f"{name}: no column 't' (time [s])")
    t = np.asarray(columns["t"], dtype=float)
    n = t.shape[0] if t.ndim == 1 else -1
    for k, v in columns.items():
        if np.ndim(v) != 1 or len(v) != n:
            raise ConfigError(f"{name}: column {k!r} must be 1-D with the length of 't' "
                              f"({n}), got shape {np.shape(v)}")
    if n < 2:
        raise ConfigError(f"{name}: column 't' needs at least 2 rows, got {n}")
    _check_time(name, t)
    if not any(k in columns for k in STATE_COLUMNS):
        raise ConfigError(f"{name}: no state column (need at least one of "
                          f"{', '.join(STATE_COLUMNS)})")
    state = np.stack([np.asarray(columns.get(c, np.full(n, np.nan)), dtype=float)
                      for c in STATE_COLUMNS], axis=1)
    for i, c in enumerate(STATE_COLUMNS):
        bad = np.flatnonzero(np.isinf(state[:, i]))
        if bad.size:
            raise ConfigError(f"{name}: column {c!r}, row {bad[0] + 1}: infinite value")
    if not np.any(np.isfinite(state)):
        raise ConfigError(f"{name}: no state column has a value")
    tau = np.stack([np.asarray(columns.get(c, np.zeros(n)), dtype=float)
                    for c in FORCE_COLUMNS], axis=1)
    for i, c in enumerate(FORCE_COLUMNS):
        bad = np.flatnonzero(~np.isfinite(tau[:, i]))
        if bad.size:
            raise ConfigError(f"{name}: column {c!r}, row {bad[0] + 1}: missing or non-finite "
                              "force (forces are held from row to row: give every row)")
    return Log(t=t, state=state, tau=tau, name=name)


def _check_time(name, t):
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ConfigError(f"{name}: column 't', row {bad[0] + 1}: missing or non-finite time")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = bad[0] + 1
        raise ConfigError(f"{name}: column 't', row {k + 1}: time {float(t[k])!r} does not increase "
                          f"(row {k}: {float(t[k - 1])!r})")


def force_at(log: Log, t) -> np.ndarray:
    """The held forces at times ``t`` (zero-order hold: the last row with ``t_k <= t``;
    before the first row, the first row's), shape ``t.shape + (3,)``."""
    k = np.clip(np.searchsorted(log.t, np.asarray(t), side="right") - 1, 0, len(log.t) - 1)
    return log.tau[k]


def _parse_cell(name, col, row, text):
    text = text.strip()
    if text == "" or text.lower() == "nan":
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{name}: column {col!r}, row {row}: not a number: {text!r}") from None


def _read_csv(path: Path, name: str) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ConfigError(f"--log: cannot read {name!r}: {why}") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise ConfigError(f"{name}: empty file (expected a header row naming the columns)")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise ConfigError(f"{name}: column {dup!r} appears twice in the header")
    data = {h: [] for h in header}
    for i, row in enumerate(rows[1:], start=1):
        if not row:
            continue
        if len(row) != len(header):
            raise ConfigError(f"{name}: row {i}: {len(row)} cells, the header has {len(header)}")
        for h, cell in zip(header, row):
            data[h].append(_parse_cell(name, h, i, cell))
    return {h: np.asarray(v, dtype=float) for h, v in data.items()}


def read_log(path) -> Log:
    """Read and validate a log file (``.csv`` or ``.npz``, see the module docstring)."""
    p = Path(path)
    name = str(path)
    if p.suffix.lower() == ".npz":
        if not p.is_file():
            raise ConfigError(f"--log: no such file {name!r}")
        arrays = read_npz(p, option="--log")
        columns = {k: np.asarray(v, dtype=float) for k, v in arrays.items()}
    elif p.suffix.lower() == ".csv":
        if not p.is_file():
            raise ConfigError(f"--log: no such file {name!r}")
        columns = _read_csv(p, name)
    else:
        raise ConfigError(f"--log {name!r}: expected a .csv or .npz file")
    return make_log(columns, name=name)


def write_log(log: Log, path) -> Path:
    """Write ``log`` to ``path`` (``.csv``: header and ``repr`` floats, empty cells for
    missing samples; ``.npz``: one array per column). Unmeasured state columns are
    left out. Returns the path."""
    p = Path(path)
    cols = log.columns()
    if p.suffix.lower() == ".npz":
        save_npz(p, cols)
    elif p.suffix.lower() == ".csv":
        names = list(cols)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(names)
        for k in range(len(log.t)):
            w.writerow(["" if not np.isfinite(cols[c][k]) else repr(float(cols[c][k]))
                        for c in names])
        write_text(p, buf.getvalue())
    else:
        raise ConfigError(f"--out {str(path)!r}: expected a .csv or .npz file")
    return p
