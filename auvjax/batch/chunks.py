"""Completed chunks of a batch on disk, so that a killed batch can be resumed.

:func:`auvjax.run_batch` (``store=``) saves each chunk's per-run results as
``DIR/chunk-000012.npz`` as soon as the chunk is fetched, atomically
(:mod:`auvjax.outputs`), and on a resumed batch runs only the chunks not there.
``DIR/manifest.json`` records what the chunks are results of (the caller's fingerprint:
configuration, seed, n, precision, ..., plus the chunk size), and a resume with any
other value is refused, naming the first difference. The same inputs through the same
compiled chunk give the same bits, so a resumed batch equals an uninterrupted one.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jax
import numpy as np

from .._errors import ConfigError
from ..outputs import save_npz, write_text

__all__ = ["ChunkStore", "first_difference"]

MANIFEST = "manifest.json"
_CHUNKING = ("n_runs", "chunk", "n_chunks")


def first_difference(a, b, prefix=""):
    """The first difference of two fingerprints (nested dicts, keys in sorted order):
    ``(dotted key, a's value, b's value)``, or ``None`` if equal. The resume checks of
    :class:`ChunkStore` and of the tuner's checkpoints name it."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = first_difference(a.get(k), b.get(k), f"{prefix}{k}.")
            if d:
                return d
        return None
    return None if a == b else (prefix.rstrip("."), a, b)


class ChunkStore:
    """The chunk directory of one batch.

    Args:
        directory: where the chunks go (created).
        fingerprint: a JSON-able dict of everything the results depend on.
        resume: continue the batch already in ``directory`` (refused, one line, if
            there is none or its fingerprint differs); without it, a directory holding
            completed chunks of an unfinished batch is refused too, so that no completed
            work is lost by mistake.
        option: how to name the resume switch in messages.
        write: save chunks and the manifest (False on the processes other than the
            first of a multi-process run, which read them only; a resumed
            multi-process batch needs ``directory`` on a shared file system).
    """

    def __init__(self, directory, fingerprint: dict, resume: bool = False,
                 option: str = "--resume", write: bool = True):
        self.dir = Path(directory)
        self.write = write
        self.fingerprint = json.loads(json.dumps(fingerprint, default=str))
        self.resume = resume
        self.option = option
        manifest = self.dir / MANIFEST
        if resume:
            if not manifest.is_file():
                raise ConfigError(f"{option}: no unfinished batch in {str(self.dir)!r} "
                                  f"(no {MANIFEST}); run without {option}")
            old = dict(self._manifest().get("fingerprint", {}))
            for k in _CHUNKING:  # checked by begin(), once the chunk size is known
                old.pop(k, None)
            diff = first_difference(old, self.fingerprint)
            if diff:
                raise ConfigError(
                    f"{option}: the batch in {str(self.dir)!r} was run with {diff[0]} = "
                    f"{diff[1]!r}, now {diff[2]!r}; use the same settings or a new --out")
        elif write and manifest.is_file() and self.completed():  # work would be lost
            k = len(self.completed())
            raise ConfigError(f"{str(self.dir)!r} holds {k} completed chunk(s) of an "
                              f"unfinished batch; pass {option} to continue it, or delete "
                              "that directory, or choose another --out")

    def _manifest(self) -> dict:
        path = self.dir / MANIFEST
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            doc["fingerprint"]["n_chunks"]
            return doc
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{self.option}: {str(path)!r} is not a chunk manifest "
                              f"written by auvjax ({type(exc).__name__}); delete "
                              f"{str(self.dir)!r} to start over") from None

    def _file(self, i: int) -> Path:
        return self.dir / f"chunk-{i:06d}.npz"

    def completed(self) -> list[int]:
        """Indices of the chunks on disk."""
        if not self.dir.is_dir():
            return []
        return sorted(int(p.stem.split("-")[1]) for p in self.dir.glob("chunk-*.npz"))

    def begin(self, n: int, chunk: int, n_chunks: int) -> set:
        """Called by :func:`auvjax.run_batch` once the chunk size is known: write the
        manifest (new batch) or check it (resume). Returns the completed chunks."""
        fp = {**self.fingerprint, "n_runs": n, "chunk": chunk, "n_chunks": n_chunks}
        manifest = self.dir / MANIFEST
        if self.resume:
            old = self._manifest()["fingerprint"]
            diff = first_difference(old, fp)
            if diff:
                raise ConfigError(
                    f"{self.option}: the batch in {str(self.dir)!r} was run with {diff[0]} "
                    f"= {diff[1]!r}, now {diff[2]!r} (same --chunk and devices needed)")
            return {i for i in self.completed() if i < n_chunks}
        if not self.write:
            return set()
        self.dir.mkdir(parents=True, exist_ok=True)
        for i in self.completed():  # leftovers of a finished batch
            self._file(i).unlink()
        text = json.dumps({"fingerprint": fp}, indent=1)
        write_text(manifest, text)
        return set()

    def save(self, i: int, result) -> None:
        """Write chunk ``i``'s results (a pytree of NumPy arrays) atomically."""
        if not self.write:
            return
        arrays = {f"leaf_{k}": np.asarray(a) for k, a in enumerate(jax.tree.leaves(result))}
        save_npz(self._file(i), arrays)

    def load(self, i: int, treedef):
        """Chunk ``i``'s results as the pytree ``treedef``."""
        with np.load(self._file(i), allow_pickle=False) as z:
            leaves = [z[f"leaf_{k}"] for k in range(treedef.num_leaves)]
        return jax.tree.unflatten(treedef, leaves)

    def remove(self) -> None:
        """Delete the chunk directory (after the batch's outputs are written)."""
        if self.write:
            shutil.rmtree(self.dir, ignore_errors=True)
