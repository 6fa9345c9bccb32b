"""The tuner's checkpoint file: a pytree of arrays, the PRNG key and JSON metadata in one
``.npz``, replaced atomically (:func:`auvjax.outputs.save_npz`), so that a run killed
at any instant leaves either the previous checkpoint or the new one."""

from __future__ import annotations

import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from auvjax.outputs import save_npz

__all__ = ["save_state", "load_state"]


def save_state(path, tree, key, meta, extra=None):
    """Write ``tree``'s leaves, ``key``, ``meta`` (JSON) and ``extra`` (``{name: uint8
    array}``, e.g. a search method's serialised state) to ``path`` atomically."""
    leaves = jax.tree.leaves(tree)
    arrays = {f"leaf_{i}": np.asarray(x) for i, x in enumerate(leaves)}
    arrays["key"] = np.asarray(jax.random.key_data(key))
    arrays["meta"] = np.array(json.dumps(meta))
    for k, v in (extra or {}).items():
        arrays[f"extra_{k}"] = np.asarray(v)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    save_npz(path, arrays)


def load_state(path, template, extra=()):
    """``(tree, key, meta)`` of :func:`save_state` (leaves cast to ``template``'s dtypes),
    plus ``{name: array}`` of the ``extra`` names when some are asked for."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        treedef = jax.tree.structure(template)
        n = treedef.num_leaves
        leaves = [z[f"leaf_{i}"] for i in range(n)]
        key = jax.random.wrap_key_data(jnp.asarray(z["key"]))
        ext = {k: np.array(z[f"extra_{k}"]) for k in extra}
    tmpl_leaves = jax.tree.leaves(template)
    leaves = [jnp.asarray(l, dtype=jnp.asarray(t).dtype) for l, t in zip(leaves, tmpl_leaves)]
    out = (jax.tree.unflatten(treedef, leaves), key, meta)
    return out + (ext,) if extra else out
