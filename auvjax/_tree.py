"""Leaves of a parameter pytree addressed by path: one route to every number of a run.

A path names a leaf the way its owner spells it: fields of NamedTuples and dataclasses
and keys of dicts joined by dots, positions in tuples, lists and arrays in brackets --
``"gains.k2"`` (the paper's Table 3 gain), ``"schedule.log_ratio.k3[4]"`` (one knot of
a speed schedule), ``"gamma"``, ``"vehicle.X_u"``, ``"tau_max[1]"``. The tuner reaches
the numbers it tunes this way, whatever the controller (as ``optax`` masks and
``equinox.tree_at`` address leaves), and :func:`set_leaf` is traceable: it rebuilds
the tree around the new value, so ``jax.grad`` and ``jax.vmap`` flow through it.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["leaf_paths", "get_leaf", "set_leaf", "parse_path"]

_NAME = r"[^.\[\]]+"
_PATH = re.compile(rf"(?:{_NAME}|\[\d+\])(?:\.{_NAME}|\[\d+\])*")
_STEP = re.compile(rf"({_NAME})|\[(\d+)\]")


def parse_path(path: str) -> tuple:
    """The steps of ``path``: names (str) and positions (int).

    ``"a.b[2].c"`` -> ``("a", "b", 2, "c")``; ``ValueError`` for an empty or malformed
    path (naming it)."""
    if not isinstance(path, str) or not _PATH.fullmatch(path):
        raise ValueError(f"malformed leaf path {path!r} (expected e.g. 'gains.k2' or "
                         "'schedule.log_ratio.k3[4]')")
    return tuple(m.group(1) if m.group(1) is not None else int(m.group(2))
                 for m in _STEP.finditer(path))


def _key_str(k) -> str:
    if isinstance(k, jax.tree_util.GetAttrKey):
        return f".{k.name}"
    if isinstance(k, jax.tree_util.DictKey):
        return f".{k.key}"
    if isinstance(k, jax.tree_util.SequenceKey):
        return f"[{k.idx}]"
    if isinstance(k, jax.tree_util.FlattenedIndexKey):
        return f"[{k.key}]"
    raise TypeError(f"unsupported pytree key {k!r}")


def leaf_paths(tree) -> dict:
    """``{path: leaf}`` for every leaf of ``tree``, in flattening order (``None`` is an
    empty subtree, not a leaf). Array leaves are whole leaves; :func:`get_leaf` also
    reaches their elements (``"schedule.log_ratio.k3[4]"``)."""
    flat, _ = jax.tree_util.tree_flatten_with_path(tree)
    return {"".join(_key_str(k) for k in kp).lstrip("."): leaf for kp, leaf in flat}


def _child(node, step, path):
    if isinstance(step, int):
        try:
            return node[step]
        except (IndexError, TypeError, KeyError):
            raise ValueError(f"{path}: no position [{step}] in {type(node).__name__}") from None
    if isinstance(node, dict):
        if step not in node:
            raise ValueError(f"{path}: no key {step!r} (keys: {', '.join(map(str, node))})")
        return node[step]
    fields = _fields(node)
    if step not in fields:
        have = ", ".join(fields) if fields else "none"
        raise ValueError(f"{path}: {type(node).__name__} has no field {step!r} "
                         f"(fields: {have})")
    return getattr(node, step)


def _fields(node) -> tuple:
    if hasattr(node, "_fields"):
        return tuple(node._fields)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        return tuple(f.name for f in dataclasses.fields(node))
    return ()


def get_leaf(tree, path: str) -> Any:
    """The value at ``path`` in ``tree`` (``ValueError`` naming the path and what is
    there instead, for a path that does not exist)."""
    node = tree
    for step in parse_path(path):
        node = _child(node, step, path)
    return node


def _replace(node, step, value):
    if isinstance(step, int):
        if isinstance(node, (tuple, list)):
            items = list(node)
            items[step] = value
            return type(node)(items) if not hasattr(node, "_fields") else node._replace(
                **{node._fields[step]: value})
        if isinstance(node, np.ndarray) and not isinstance(value, jax.core.Tracer):
            out = node.copy()
            out[step] = value
            return out
        return jnp.asarray(node).at[step].set(value)
    if isinstance(node, dict):
        return {**node, step: value}
    if hasattr(node, "_replace"):
        return node._replace(**{step: value})
    return dataclasses.replace(node, **{step: value})


def set_leaf(tree, path: str, value):
    """``tree`` with the value at ``path`` replaced by ``value`` (traceable: the nodes
    on the way are rebuilt, the rest is shared). ``ValueError`` naming the path for one
    that does not exist."""
    steps = parse_path(path)

    def go(node, i):
        if i == len(steps):
            return value
        return _replace(node, steps[i], go(_child(node, steps[i], path), i + 1))

    return go(tree, 0)
