"""What the parts of ``bench_tuning.py`` share: the JAX set-up (x64, the host device
count) and the tuner's imports, the process's peak RSS, and the machine record stored with
each result."""

from __future__ import annotations

import os
import resource
import time


def setup(devices=None):
    import jax

    jax.config.update("jax_enable_x64", True)
    if devices:
        jax.config.update("jax_num_cpu_devices", int(devices))
    import auvjax as aj
    from tuning import DEFAULT_TUNE, CostModel, CostWeights, build_space, sample_batch

    return jax, aj, CostModel, CostWeights, build_space, DEFAULT_TUNE, sample_batch


def rss_gib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def machine():
    import platform

    import jax

    return dict(node=platform.node(), processor=platform.processor(), cpus=os.cpu_count(),
                jax=jax.__version__, loadavg=os.getloadavg(),
                date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))
