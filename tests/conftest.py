"""Test-suite dtype policy: 64-bit JAX is enabled for the whole session.

Tests that run in float32 say so explicitly (``SimOptions(precision="float32")``)
and state their own tolerances; everything else is float64.
"""

import os
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")
# JAX's persistent compilation cache, shared by this process and the subprocesses the
# tests start (notebook kernels, the 2-device run): the same closed loop is compiled
# once per suite instead of once per process. Set before JAX is imported.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR",
                      os.path.join(tempfile.gettempdir(), "auvjax-test-jax-cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
# The CLI asks for one XLA device per core, which is only possible before JAX starts; in
# this process JAX starts first, so the in-process CLI runs use the one device it has.
# Several devices are tested in subprocesses (test_montecarlo, test_tuning).
os.environ.setdefault("AUVJAX_CPU_DEVICES", "1")
# float64 with XLA's sin/cos/atan2, float32 with the polynomials (auvjax._numerics): the
# CPU default uses the polynomials in float64 too, which run the batched step 2.4x
# faster but take XLA longer to compile (3.7 against 2.9 CPU-s for the batch,
# benchmarks/results/run_all/trig.json), and this suite is mostly compiling.
# The float64 polynomials are tested on their own (tests/test_trig.py: accuracy, and the
# whole 150 s paper run against XLA's functions to 1e-12). Inherited by subprocesses.
os.environ.setdefault("AUVJAX_TRIG", "poly32")

import jax  # noqa: E402
import jax.monitoring  # noqa: E402

jax.config.update("jax_enable_x64", True)

import pytest  # noqa: E402

import auvjax as aj  # noqa: E402

#: Compiles that validation itself does before any work (the paper path's initial
#: cross-track error), not counted by :func:`compiles`.
VALIDATION_COMPILES = ("jit(_initial_y_e)",)


@pytest.fixture
def compiles():
    """The XLA compiles while a test runs (bad input must be refused before any)."""
    n = []
    listener = lambda event, duration, **kw: n.append(kw.get("fun_name")) if event.endswith(  # noqa: E731
        "backend_compile_duration") and kw.get("fun_name") not in VALIDATION_COMPILES else None
    jax.monitoring.register_event_duration_secs_listener(listener)
    yield n
    jax.monitoring.unregister_event_duration_listener(listener)


#: Tolerances by dtype for quantities of order one.
RTOL = {"float64": 1e-9, "float32": 1e-4}


@pytest.fixture(scope="session")
def paper_run():
    """The paper scenario, 150 s, dt = 0.01 s, saved every 10 steps (float64)."""
    return aj.simulate(aj.paper_scenario(), aj.SimOptions(save_every=10, precision="float64"))


#: Tests that take a minute or more of one core each (a fresh kernel, several processes,
#: every block of a guide). They are started first, so that with ``pytest-xdist`` (the
#: default, ``-n auto`` in pyproject.toml) the other worker's short tests fill the time
#: and no worker is left with a long test at the end.
LONG_FIRST = ("test_notebooks.py::test_notebook_runs", "test_distributed.py::",
              "test_docs.py::test_python_blocks_run", "test_cli_tune.py::")


def pytest_collection_modifyitems(config, items):
    rank = lambda item: next((i for i, k in enumerate(LONG_FIRST) if k in item.nodeid),
                             len(LONG_FIRST))
    items.sort(key=rank)  # stable: the collection order otherwise


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker per core, at most 4 (each worker is a JAX process that
    compiles the closed loop; more workers than cores only contend)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    return max(1, min(cores, 4))
