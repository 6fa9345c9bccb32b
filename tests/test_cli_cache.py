"""The command line's persistent compilation cache: which directory, and off."""

import os

import jax
import pytest

from auvjax.cli import _cache


def test_default_is_in_the_user_cache_directory(tmp_path):
    assert _cache.cache_dir({"XDG_CACHE_HOME": str(tmp_path)}) == str(tmp_path / "auvjax" / "jax")
    home = os.path.expanduser("~")
    assert _cache.cache_dir({}) == os.path.join(home, ".cache", "auvjax", "jax")
    assert _cache.cache_dir({"XDG_CACHE_HOME": ""}) == os.path.join(home, ".cache", "auvjax", "jax")


def test_environment_variable_moves_or_disables_it(tmp_path):
    env = {"XDG_CACHE_HOME": "/elsewhere", "AUVJAX_CACHE_DIR": str(tmp_path / "c")}
    assert _cache.cache_dir(env) == str(tmp_path / "c")
    assert _cache.cache_dir({"AUVJAX_CACHE_DIR": "~/x"}) == os.path.expanduser("~/x")
    for off in ("", "0", "off", "OFF", " none ", "false", "no"):
        assert _cache.cache_dir({"AUVJAX_CACHE_DIR": off}) is None, off


def test_explicit_jax_setting_is_left_to_jax(tmp_path):
    env = {"JAX_COMPILATION_CACHE_DIR": str(tmp_path), "AUVJAX_CACHE_DIR": "/x"}
    assert _cache.cache_dir(env) is None
    before = jax.config.jax_compilation_cache_dir
    assert _cache.enable_compile_cache(env) is None
    assert jax.config.jax_compilation_cache_dir == before


def test_enable_sets_jax_and_creates_the_directory(tmp_path, monkeypatch):
    before = (jax.config.jax_compilation_cache_dir,
              jax.config.jax_persistent_cache_min_compile_time_secs)
    try:
        d = tmp_path / "deep" / "cache"
        got = _cache.enable_compile_cache({"AUVJAX_CACHE_DIR": str(d),
                                           "AUVJAX_CACHE_MIN_COMPILE_S": "0.5"})
        assert got == str(d) and d.is_dir()
        assert jax.config.jax_compilation_cache_dir == str(d)
        assert jax.config.jax_persistent_cache_min_compile_time_secs == 0.5
        with pytest.raises(ValueError, match="AUVJAX_CACHE_MIN_COMPILE_S"):
            _cache.enable_compile_cache({"AUVJAX_CACHE_DIR": str(d),
                                         "AUVJAX_CACHE_MIN_COMPILE_S": "soon"})
        blocked = tmp_path / "file"
        blocked.write_text("")
        assert _cache.enable_compile_cache({"AUVJAX_CACHE_DIR": str(blocked / "c")}) is None
    finally:
        jax.config.update("jax_compilation_cache_dir", before[0])
        jax.config.update("jax_persistent_cache_min_compile_time_secs", before[1])


def test_help_tells_the_user(capsys):
    from auvjax.cli import main

    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "AUVJAX_CACHE_DIR=off" in out and "~/.cache/auvjax/jax" in out
