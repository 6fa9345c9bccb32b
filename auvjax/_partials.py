"""Cheap derivatives of small pointwise functions: a JVP rule built from partials.

The controller evaluates a few functions of one or two scalars per vehicle whose
*own* definition already uses :func:`jax.jvp` -- the path geometry ``p(eta) ->
(psi_F, c_c, dc/ds, d^2c/ds^2)`` (nested jvp of ``p``), the look-ahead ``Delta(c_c)``
(6), the transition factor ``f(u)`` (29) and ``S(a, b)`` of (12). Differentiating the
closed loop through them (the gradient of the tuning cost, in forward or reverse
mode) would otherwise push every tangent direction, or the cotangent, through
their whole nested-jvp graph.

:func:`by_partials` gives such a function ``y = g(x_1, ..., x_n)`` the JVP rule

    dy = sum_i (dg/dx_i) dx_i,

where each partial ``dg/dx_i`` is a forward derivative of ``g`` with a unit tangent,
computed once at the primal point; only the arguments whose tangent is not a symbolic
zero are differentiated. The linear part is then ``n`` multiplications per tangent
direction (forward mode) and per cotangent (reverse mode: its transpose is as
cheap). The partials are themselves wrapped, so second and higher derivatives
(``jvp`` of ``jvp``, as in the paper rates of :mod:`auvjax.controllers.paper_laws`) stay cheap too.

This is exact, not an approximation: the rule is the chain rule, with the partials
taken from ``g`` itself by autodiff. It needs ``g`` to be *pointwise* in its
arguments: output element ``j`` depends only on element ``j`` of each argument (with
broadcasting, so a scalar gain may meet an array of states). Arguments for which that
is false (a path's coefficient arrays) are listed in ``generic_argnums`` and
differentiated by a plain :func:`jax.jvp` with their actual tangent.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero

__all__ = ["by_partials"]


def _is_zero(t) -> bool:
    return isinstance(t, SymbolicZero) or t is None or (
        hasattr(t, "dtype") and t.dtype == jax.dtypes.float0)


def _add(acc, tree):
    return tree if acc is None else jax.tree.map(jnp.add, acc, tree)


def by_partials(fn=None, *, generic_argnums: tuple = ()):
    """Wrap a pointwise function ``fn(*args)`` in the JVP rule of the module docstring.

    Args:
        fn: the function; its arguments may be arrays or pytrees of arrays (each leaf
            a separate variable), its output any pytree of float arrays.
        generic_argnums: positions of arguments that are not pointwise (differentiated
            by a plain ``jax.jvp`` along their tangent).

    Returns:
        A :func:`jax.custom_jvp` function equal to ``fn``.
    """
    if fn is None:
        return functools.partial(by_partials, generic_argnums=generic_argnums)
    generic_argnums = tuple(generic_argnums)
    wrapped = jax.custom_jvp(fn)

    @functools.lru_cache(maxsize=None)
    def partial_fn(i: int, k: int):
        """``d fn / d (leaf k of argument i)`` as a function of all arguments."""

        def d(*args):
            leaves, treedef = jax.tree.flatten(args[i])

            def along(x):
                new = list(leaves)
                new[k] = x
                a = list(args)
                a[i] = jax.tree.unflatten(treedef, new)
                return fn(*a)

            x = jnp.asarray(leaves[k])
            return jax.jvp(along, (x,), (jnp.ones_like(x),))[1]

        d.__name__ = f"d_{getattr(fn, '__name__', 'fn')}_{i}_{k}"
        return by_partials(d, generic_argnums=generic_argnums)

    def rule(primals, tangents):
        out = wrapped(*primals)
        acc = None
        for i, (p, t) in enumerate(zip(primals, tangents)):
            t_leaves, t_def = jax.tree.flatten(t, is_leaf=_is_zero)
            live = [not _is_zero(tl) for tl in t_leaves]
            if not any(live):
                continue
            p_leaves = t_def.flatten_up_to(p)
            if i in generic_argnums:
                t_full = jax.tree.unflatten(t_def, [
                    tl if lv else jnp.zeros_like(pl)
                    for tl, pl, lv in zip(t_leaves, p_leaves, live)])
                along = lambda a, i=i: fn(*primals[:i], a, *primals[i + 1:])
                acc = _add(acc, jax.jvp(along, (p,), (t_full,))[1])
                continue
            for k, (tl, lv) in enumerate(zip(t_leaves, live)):
                if lv:
                    dk = partial_fn(i, k)(*primals)
                    acc = _add(acc, jax.tree.map(lambda g, tl=tl: g * tl, dk))
        if acc is None:
            acc = jax.tree.map(jnp.zeros_like, out)
        return out, acc

    wrapped.defjvp(rule, symbolic_zeros=True)
    functools.update_wrapper(wrapped, fn)
    return wrapped
