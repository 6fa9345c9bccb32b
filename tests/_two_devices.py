"""A test module's code run again in a fresh Python with 2 host CPU devices.

JAX fixes its device count when it starts, and the test process has one device, so
multi-device checks run in a subprocess. It is started early (a module fixture) so
that it compiles while the module's other tests run; :meth:`TwoDeviceRun.results`
waits for it and returns the arrays it saved.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from _pkg import subprocess_env

# argv: the calling test file (its directory: to import the test module by name), the
# .npz to write; the auvjax under test comes from PYTHONPATH (_pkg.subprocess_env)
_PRELUDE = textwrap.dedent("""
    import os, sys
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    sys.path.insert(0, os.path.dirname(sys.argv[1]))
    assert len(jax.devices()) == 2, jax.devices()
    OUT = sys.argv[2]
""")


class TwoDeviceRun:
    """Start ``body`` (which may use ``jax``, ``np``, ``OUT``, and import the test
    module by name) in a subprocess with 2 devices."""

    def __init__(self, body: str, test_file: str, out):
        env = subprocess_env(JAX_PLATFORMS="cpu")
        env.pop("XLA_FLAGS", None)
        self.out = out
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _PRELUDE + textwrap.dedent(body), test_file,
             str(out)],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def results(self, timeout: float = 600) -> dict:
        try:
            _, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:  # pragma: no cover
            self.proc.kill()
            pytest.fail("2-device subprocess timed out")
        assert self.proc.returncode == 0, err[-3000:]
        return dict(np.load(self.out))

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
