"""``auvjax animate`` and :func:`auvjax.plots.animate.animate_runs`.

One short batched simulation (2 runs, 6 s) is shared by every test; the GIFs are read
back with PIL (frame count, pixel size, frames that actually change).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

import auvjax as aj
from auvjax import load_config, to_toml
from auvjax.plots.animate import DPI, _FIGSIZE, animate_runs, frame_indices, guidance_points
from auvjax.cli import main

OPTS = aj.SimOptions(dt=0.01, horizon=6.0, save_every=10, precision="float64")
SIZE = (round(_FIGSIZE[0] * DPI), round(_FIGSIZE[1] * DPI))


@pytest.fixture(scope="module")
def two_runs():
    sc = aj.paper_scenario()
    ini = sc.initial
    xs = jnp.asarray([60.0, 40.0])
    batch = jax.vmap(lambda x: aj.simulate(sc._replace(initial=ini._replace(x=x)), OPTS))(xs)
    return sc, jax.device_get(batch.trajectory)


def _one(traj, i):
    return type(traj)(*[np.asarray(a)[i] for a in traj])


def _frames(path):
    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
        return im.size, frames


def test_frame_indices_bound_and_end():
    for n in (1, 2, 50, 51, 1501):
        for m in (1, 2, 20, 200):
            idx = frame_indices(n, None, m)
            assert len(idx) <= max(m, 2) and idx[0] == 0 and idx[-1] == n - 1
            assert np.all(np.diff(idx) > 0)
    assert frame_indices(10, 3).tolist() == [0, 3, 6, 9]
    assert frame_indices(11, 3).tolist() == [0, 3, 6, 9, 10]
    with pytest.raises(ValueError, match="--every must be >= 1"):
        frame_indices(10, 0)


def test_guidance_points_line_closed_form():
    # On a straight line c_c = 0, so Delta = 2L (6) and the LOS point lies 2L ahead of
    # P along the heading.
    heading = 0.3
    sc = aj.paper_scenario()._replace(path=aj.Line(1.0, -2.0, heading))
    eta = np.array([0.0, 5.0, 12.5])
    P, los = guidance_points(sc, eta)
    L = sc.vehicle.L
    np.testing.assert_allclose(P, np.stack([1.0 + eta * math.cos(heading),
                                            -2.0 + eta * math.sin(heading)], -1), atol=1e-12)
    np.testing.assert_allclose(los - P, np.tile([2 * L * math.cos(heading),
                                                 2 * L * math.sin(heading)], (3, 1)), atol=1e-12)


def test_guidance_points_on_paper_path(two_runs):
    sc, traj = two_runs
    P, los = guidance_points(sc, traj.eta)
    d = np.linalg.norm(los - P, axis=-1)
    L = sc.vehicle.L
    assert np.all(d >= L - 1e-9) and np.all(d <= 2 * L + 1e-9)  # Delta in [L, 2L] (6)
    # P is the target the errors (4) are measured from: |p - P| = sqrt(x_e^2 + y_e^2)
    np.testing.assert_allclose(np.hypot(traj.x - P[..., 0], traj.y - P[..., 1]),
                               np.hypot(traj.x_e, traj.y_e), rtol=1e-9, atol=1e-9)


def test_animate_one_run(two_runs, tmp_path):
    sc, traj = two_runs
    one = _one(traj, 0)
    out = tmp_path / "one.gif"
    info = animate_runs([one], sc, out, fps=10, max_frames=20)
    n = one.t.shape[0]
    expected = len(frame_indices(n, None, 20))
    assert info["frames"] == expected <= 20
    size, frames = _frames(out)
    assert len(frames) == expected and size == SIZE == info["size"]
    # the hull moves: the first and last frames differ
    assert np.any(frames[0] != frames[-1])
    assert info["hull_scale"] >= 1.0
    with Image.open(out) as im:
        assert im.info["duration"] == pytest.approx(100, abs=1)  # 10 fps


def test_animate_several_runs_batched(two_runs, tmp_path):
    sc, traj = two_runs
    out = tmp_path / "two.gif"
    info = animate_runs([traj], sc, out, every=15)
    n = traj.t.shape[1]
    assert info["runs"] == 2
    assert info["frames"] == len(range(0, n, 15)) + (0 if (n - 1) % 15 == 0 else 1)
    size, frames = _frames(out)
    assert len(frames) == info["frames"] and size == SIZE


def test_animate_bad_out(two_runs, tmp_path):
    sc, traj = two_runs
    with pytest.raises(ValueError, match=r"\.gif"):
        animate_runs([_one(traj, 0)], sc, tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="no trajectories"):
        animate_runs([], sc, tmp_path / "x.gif")


def test_cli_bad_from(tmp_path, capsys):
    assert main(["animate", "--out", str(tmp_path / "a.gif"), "--from",
                 str(tmp_path / "nope")]) == 2
    assert "--from" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["animate", "--out", str(tmp_path / "a.gif"), "--from", str(empty)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("auvjax: error:") and "trajectory.npz" in err and "runs.npz" in err
    assert not (tmp_path / "a.gif").exists()


def test_cli_from_simulate_dir(two_runs, tmp_path, capsys):
    # the layout `auvjax simulate --out DIR` writes: trajectory.npz + config.toml
    sc, traj = two_runs
    d = tmp_path / "run"
    d.mkdir()
    np.savez(d / "trajectory.npz", **_one(traj, 0)._asdict())
    cfg = load_config(overrides=["sim.horizon=6"])
    (d / "config.toml").write_text(to_toml(cfg.sections))
    out = tmp_path / "from.gif"
    assert main(["animate", "--from", str(d), "--out", str(out), "--max-frames", "12"]) == 0
    size, frames = _frames(out)
    assert len(frames) == len(frame_indices(traj.t.shape[1], None, 12)) and size == SIZE
    assert f"{len(frames)} frames" in capsys.readouterr().out


def test_cli_from_dir_without_config(two_runs, tmp_path, capsys):
    sc, traj = two_runs
    d = tmp_path / "run"
    d.mkdir()
    np.savez(d / "trajectory.npz", **_one(traj, 0)._asdict())
    assert main(["animate", "--from", str(d), "--out", str(tmp_path / "a.gif")]) == 2
    assert "config.toml" in capsys.readouterr().err


def test_cli_from_montecarlo_dir(tmp_path, capsys):
    # `auvjax montecarlo --out DIR` stores sampled starts and plants in runs.npz, not
    # trajectories: animate re-runs the first --runs of them.
    cfg = load_config(overrides=["sim.horizon=4", "sim.dt=0.02"])
    sc = cfg.scenario
    d = tmp_path / "mc"
    d.mkdir()
    arrays = {f"initial_{f}": np.full(3, float(v)) for f, v in sc.initial._asdict().items()}
    arrays["initial_y"] = np.asarray([-20.0, -10.0, 0.0])
    arrays["initial_x"] = np.asarray([60.0, 50.0, 40.0])
    arrays.update({f"plant_{f}": np.full(3, float(v)) for f, v in sc.vehicle._asdict().items()})
    arrays["status_name"] = np.asarray(["converged"] * 3)
    np.savez(d / "runs.npz", **arrays)
    (d / "config.toml").write_text(to_toml(cfg.sections))
    out = tmp_path / "mc.gif"
    assert main(["animate", "--from", str(d), "--out", str(out), "--runs", "2",
                 "--max-frames", "10"]) == 0
    assert "2 run(s)" in capsys.readouterr().out
    size, frames = _frames(out)
    assert len(frames) <= 10 and size == SIZE
    # a runs.npz without the sampled inputs is refused
    np.savez(d / "runs.npz", status=np.zeros(3))
    assert main(["animate", "--from", str(d), "--out", str(out)]) == 2
    assert "runs.npz lacks initial_x" in capsys.readouterr().err
