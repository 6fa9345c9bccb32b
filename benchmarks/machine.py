"""The machine record stored with a benchmark's result (CPU model, cores, load, JAX, Python,
the JAX devices, date)."""

from __future__ import annotations

import os
import platform
import time

import jax

__all__ = ["machine"]


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            return next(l.split(":", 1)[1].strip() for l in fh if l.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def machine() -> dict:
    """``{cpu, cores, load_average, jax, python, devices, date}`` of this machine, now."""
    return {"cpu": _cpu(), "cores": os.cpu_count(), "load_average": list(os.getloadavg()),
            "jax": jax.__version__, "python": platform.python_version(),
            "devices": [str(d) for d in jax.devices()],
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
