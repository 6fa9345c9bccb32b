"""``benchmarks/run_all.py --quick``: the one command that regenerates the published
figures runs end to end at smoke size, stores its result with the machine, and rewrites
the marked tables of (copies of) the READMEs from that result, idempotently."""

import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import run_all  # noqa: E402
import run_all_docs  # noqa: E402


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    docs = tmp_path_factory.mktemp("docs")
    (docs / "benchmarks").mkdir()
    shutil.copy(ROOT / "README.md", docs / "README.md")
    shutil.copy(ROOT / "benchmarks" / "README.md", docs / "benchmarks" / "README.md")
    run_all.main(["--quick", "--only", "baselines", "--out", str(out), "--docs", str(docs)])
    return out, docs


@pytest.mark.slow
def test_quick_run_stores_checked_results_and_the_machine(quick):
    out, _ = quick
    rec = json.loads((out / "run_all" / "baselines.json").read_text())
    m = rec["machine"]
    assert m["cpu_count"] >= 1 and len(m["load_avg_start"]) == 3 and m["devices"]
    res = rec["result"]
    assert all(c["passed"] for c in res["checks"].values()) and "numpy float64" in res["checks"]
    for B, impls in res["batch"].items():
        assert {"auvjax float64", "numpy float64"} <= set(impls)
        for r in impls.values():
            assert len(r["wall_s"]) == res["repeats"] and r["steps_per_s"]["median"] > 0
    assert (out / "run_all" / "summary.md").exists()


@pytest.mark.slow
def test_quick_run_rewrites_the_marked_tables(quick):
    out, docs = quick
    res = json.loads((out / "run_all" / "baselines.json").read_text())["result"]
    B = next(iter(res["ratios"]))
    ratio = res["ratios"][B]["auvjax float64 / numpy float64"]["median"]
    bench = (docs / "benchmarks" / "README.md").read_text()
    readme = (docs / "README.md").read_text()
    block = bench.split("<!-- run_all:baselines -->")[1].split("<!-- /run_all:baselines -->")[0]
    assert f"{ratio:.2f}×" in block and "No stored result" not in block
    assert f"{ratio:.1f}×" in readme.split("<!-- run_all:readme-speed -->")[1]
    # a second rewrite from the same stored results changes nothing
    assert run_all_docs.write_docs(str(out), str(docs), allow_quick=True) == []
    # without allow_quick a smoke-size result never reaches the documents
    run_all_docs.write_docs(str(out), str(docs))
    speed = (docs / "README.md").read_text().split("<!-- run_all:readme-speed -->")[1]
    assert speed.lstrip().startswith("No stored result")


def test_replace_between_keeps_the_markers():
    text = "a\n<!-- run_all:x -->\nold\n<!-- /run_all:x -->\nb\n"
    new = run_all_docs.replace_between(text, "x", "new\nlines")
    assert new == "a\n<!-- run_all:x -->\nnew\nlines\n<!-- /run_all:x -->\nb\n"
    assert run_all_docs.replace_between(new, "y", "z") == new  # no marker: unchanged
