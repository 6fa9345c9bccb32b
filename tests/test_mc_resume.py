"""Resumable Monte Carlo: ``auvjax montecarlo --resume`` continues a batch killed by
SIGTERM (or SIGKILL) from its completed chunks in ``OUT/chunks/`` and gives the same
``runs.npz`` as an uninterrupted run; a resume with other settings is refused.

One batch shape (chunk 4, 50-s horizon at dt = 0.05, float32) for every run here: the
killed runs happen in subprocesses (``python -m auvjax``, as a scheduler would start
them, importing the auvjax under test), the reference and the resumes in this process.
"""

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _pkg import subprocess_env

from _cli import run_cli

N, CHUNK = 40, 4
ARGS = ["montecarlo", "--n", str(N), "--chunk", str(CHUNK), "--seed", "3",
        "--set", "sim.horizon=50.0", "--set", "sim.dt=0.05", "--no-figures", "--no-progress",
        "--cpu-devices", "1"]


def _main(argv):
    rc, _, err = run_cli(argv)
    return rc, err


def _arrays(d):
    with np.load(d / "runs.npz") as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("mc_ref")
    rc, err = _main(ARGS + ["--out", str(d)])
    assert rc == 0, err
    assert not (d / "chunks").exists()  # removed once runs.npz is written
    return _arrays(d)


def _killed_run(out: Path, sig) -> subprocess.CompletedProcess:
    """Start the batch in a subprocess and send ``sig`` once its first chunk is saved."""
    env = subprocess_env(AUVJAX_CPU_DEVICES="1")  # the auvjax under test (tests/_pkg.py)
    p = subprocess.Popen([sys.executable, "-m", "auvjax", *ARGS, "--out", str(out)], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not list((out / "chunks").glob("chunk-*.npz")):
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < 300, "no chunk written"
        time.sleep(0.05)
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=120)
    return subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_resume_after_a_kill_equals_uninterrupted(sig, reference, tmp_path):
    out = tmp_path / "mc"
    p = _killed_run(out, sig)
    saved = sorted((out / "chunks").glob("chunk-*.npz"))
    assert 1 <= len(saved) < N // CHUNK, (len(saved), p.stderr)  # stopped mid-batch
    assert not (out / "runs.npz").exists()
    if sig == signal.SIGTERM:
        lines = p.stderr.strip().splitlines()
        assert p.returncode == 143, p.stderr
        assert lines == [f"auvjax: terminated (SIGTERM); {len(saved)} completed chunk(s) in "
                         f"{out / 'chunks'} (continue with --resume)"], p.stderr
    else:  # SIGKILL: nothing handled; what was saved is every chunk completed, and
        assert p.returncode == -signal.SIGKILL  # the lock of --out is left, stale
        rc, err = _main(ARGS + ["--out", str(out), "--resume"])
        assert rc == 2 and "stale lock" in err and "--force" in err, err
    force = ["--force"] if sig == signal.SIGKILL else []
    # a plain rerun over the unfinished batch is refused (no completed work lost)
    rc, err = _main(ARGS + force + ["--out", str(out)])
    assert rc == 2 and "--resume" in err and len(err.strip().splitlines()) == 1, err
    # the resumed batch runs only the missing chunks and equals the uninterrupted one
    rc, err = _main(ARGS + force + ["--out", str(out), "--resume"])
    assert rc == 0, err
    got = _arrays(out)
    assert got.keys() == reference.keys()
    for k, v in reference.items():
        np.testing.assert_array_equal(got[k], v, err_msg=k)
    assert not (out / "chunks").exists()


@pytest.fixture(scope="module")
def _unfinished(reference, tmp_path_factory):
    """An unfinished batch: the manifest and the first two chunks of a run of ARGS
    (a run whose chunk directory is kept, its later chunks deleted)."""
    from auvjax.batch import ChunkStore

    out = tmp_path_factory.mktemp("mc_unfinished") / "mc"
    orig = ChunkStore.remove
    ChunkStore.remove = lambda self: None  # keep the chunks of this run
    try:
        rc, err = _main(ARGS + ["--out", str(out)])
    finally:
        ChunkStore.remove = orig
    assert rc == 0, err
    for f in sorted((out / "chunks").glob("chunk-*.npz"))[2:]:
        f.unlink()
    (out / "runs.npz").unlink()
    return out


@pytest.fixture
def unfinished(_unfinished, tmp_path):
    return Path(shutil.copytree(_unfinished, tmp_path / "mc"))


@pytest.mark.parametrize("extra, field", [
    (["--seed", "4"], "montecarlo.seed = 3, now 4"),
    (["--n", "44"], "montecarlo.n = 40, now 44"),
    (["--set", "gains.k_u=0.5"], "config.gains.k_u"),
    (["--precision", "float64"], "precision = 'float32', now 'float64'"),
    (["--chunk", "8"], "chunk"),
])
def test_resume_with_other_settings_is_refused(unfinished, extra, field):
    argv = [a for a in ARGS]
    for flag in extra[::2]:  # replace a flag of ARGS rather than repeat it
        if flag in argv:
            i = argv.index(flag)
            del argv[i:i + 2]
    rc, err = _main(argv + extra + ["--out", str(unfinished), "--resume"])
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("auvjax: error: --resume:"), err
    assert field in lines[0], lines[0]
    assert len(list((unfinished / "chunks").glob("chunk-*.npz"))) == 2  # untouched


def test_resume_of_an_unfinished_batch_fills_it_in(unfinished, reference):
    rc, err = _main(ARGS + ["--out", str(unfinished), "--resume"])
    assert rc == 0, err
    for k, v in reference.items():
        np.testing.assert_array_equal(_arrays(unfinished)[k], v, err_msg=k)


def test_resume_without_a_batch_is_refused(tmp_path):
    rc, err = _main(ARGS + ["--out", str(tmp_path / "none"), "--resume"])
    assert rc == 2 and "no unfinished batch" in err and len(err.strip().splitlines()) == 1


def test_chunk_store_rules(tmp_path):
    """The store without a batch: what is refused, what is kept, what is ignored."""
    import jax

    from auvjax import ConfigError
    from auvjax.batch import ChunkStore

    d, fp = tmp_path / "chunks", {"seed": 1, "config": {"sim": {"dt": 0.01}}}
    tree = (np.arange(4, dtype=np.int32), {"a": np.linspace(0.0, 1.0, 4)})
    assert ChunkStore(d, fp).begin(10, 4, 3) == set()
    assert ChunkStore(d, fp).begin(10, 4, 3) == set()  # nothing completed: a fresh start
    s = ChunkStore(d, fp)
    s.begin(10, 4, 3)
    s.save(1, tree)
    (d / "chunk-000002.npz.tmp").write_bytes(b"half a file")  # a write killed mid-way
    with pytest.raises(ConfigError, match="holds 1 completed chunk"):
        ChunkStore(d, fp)
    r = ChunkStore(d, fp, resume=True)
    assert r.begin(10, 4, 3) == {1}
    got = r.load(1, jax.tree.structure(tree))
    np.testing.assert_array_equal(got[0], tree[0])
    np.testing.assert_array_equal(got[1]["a"], tree[1]["a"])
    with pytest.raises(ConfigError, match=r"config\.sim\.dt = 0\.01, now 0\.02"):
        ChunkStore(d, {"seed": 1, "config": {"sim": {"dt": 0.02}}}, resume=True)
    with pytest.raises(ConfigError, match="chunk = 4, now 8"):
        ChunkStore(d, fp, resume=True).begin(10, 8, 2)
    ChunkStore(d, fp, write=False).begin(10, 4, 3)  # a reader neither refuses nor writes
    assert ChunkStore(d, fp, resume=True).completed() == [1]


def test_saved_config_reruns_the_batch(reference, tmp_path):
    """``montecarlo --n N --seed S --precision float32 --out A`` then ``montecarlo
    --config A/config.toml --out B``: the flags are in A/config.toml, and B/runs.npz is
    A/runs.npz byte for byte (and the reference's arrays)."""
    a, b = tmp_path / "A", tmp_path / "B"
    rc, err = _main(ARGS + ["--precision", "float32", "--out", str(a)])
    assert rc == 0, err
    rc, err = _main(["montecarlo", "--config", str(a / "config.toml"), "--no-figures",
                     "--no-progress", "--out", str(b)])
    assert rc == 0, err
    assert (b / "runs.npz").read_bytes() == (a / "runs.npz").read_bytes()
    got = _arrays(b)
    assert set(got) == set(reference)
    for k, v in reference.items():
        np.testing.assert_array_equal(got[k], v, err_msg=k)
