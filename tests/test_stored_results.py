"""``benchmarks/results/`` holds the stored results that the documentation quotes, not
history: every file there is referenced from a Markdown file of the repository, and
every Markdown link into it points to a file that exists. Reads text only (no JAX)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
_SKIP = {"venv", "node_modules", "__pycache__", "build", "dist"}


def _markdown():
    """``{path: text}`` of the repository's Markdown files, less hidden and build folders
    and the generated files under ``benchmarks/results/`` themselves."""
    out = {}
    for p in ROOT.rglob("*.md"):
        rel = p.relative_to(ROOT)
        if any(part.startswith(".") or part in _SKIP for part in rel.parts[:-1]):
            continue
        if RESULTS in p.parents:
            continue
        out[p] = p.read_text(errors="replace")
    return out


def _stored():
    return sorted(p for p in RESULTS.rglob("*") if p.is_file())


def test_every_stored_result_is_referenced():
    """A file counts as referenced when ``results/<its path>`` or ``results/<a parent
    folder>`` (a path under ``benchmarks/results/``) appears in some Markdown text."""
    text = "\n".join(_markdown().values())
    unreferenced = []
    for f in _stored():
        rel = f.relative_to(RESULTS).parts
        cands = ["results/" + "/".join(rel[:i]) for i in range(1, len(rel) + 1)]
        # whole path segments only: results/run_all never stands for results/run_all_old
        ok = any(re.search(re.escape(c) + r"(?![\w-])", text) for c in cands)
        if not ok:
            unreferenced.append(str(f.relative_to(ROOT)))
    assert not unreferenced, (
        "stored results referenced from no README or doc (link them where their figure is "
        f"quoted, or remove them): {unreferenced}")


_LINK = re.compile(r"\]\(([^)\s]+)\)")


def test_markdown_links_into_results_exist():
    """Every Markdown link ``[...](...benchmarks/results/...)`` (or ``results/...`` from
    ``benchmarks/``) resolves, relative to its file, to an existing file or folder."""
    missing = []
    for md, text in _markdown().items():
        for target in _LINK.findall(text):
            path = target.split("#", 1)[0]
            if "results/" not in path or "://" in path:
                continue
            dest = (md.parent / path).resolve()
            if RESULTS != dest and RESULTS not in dest.parents:
                continue
            if not dest.exists():
                missing.append(f"{md.relative_to(ROOT)}: {target}")
    assert not missing, f"links to stored results that do not exist: {missing}"


def test_results_folder_holds_files():
    """The checks above are not vacuous: results are stored and some are linked."""
    assert len(_stored()) >= 10
    assert any("benchmarks/results/" in t or "](results/" in t for t in _markdown().values())
