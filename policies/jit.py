"""The one way Groundhog compiles a function: ``numba.njit`` with the compiled code cached on disk.

Compiled rules are ordinary Python functions over numbers and arrays; :func:`njit` compiles one
the first time it is called and caches the machine code beside the source (``__pycache__``) or,
where that folder is read-only (an installed package), in the user's cache folder
(``~/.cache/numba``, or ``NUMBA_CACHE_DIR``). ``NUMBA_DISABLE_JIT=1`` runs every rule as plain
Python, slowly and with the same results, for debugging.

:func:`borrowed` takes the reference counting out of a compiled loop's arrays. Numba counts
references to every array a compiled function holds: a function increfs its array arguments on
entry and decrefs them on exit, one atomic instruction each. Its pruning pass removes those pairs
except in a function that calls another compiled function which is not inlined — the error path
after such a call returns without the decrefs, and the pass does not recognise it as a raise. A
trial loop is all such calls (perceive, act, apply, … per robot and step, each with a dozen arrays),
so before this a swarm recording spent a third of its time (more than half of the compiled loop's)
counting references. A borrowed array is the same array without its owner record (a null
meminfo): the counting is skipped at a null test.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

__all__ = ["borrowed", "njit"]

F = TypeVar("F", bound=Callable[..., Any])
T = TypeVar("T")


def njit(function: F) -> F:
    """``function`` compiled in nopython mode, cached on disk."""
    return cast(F, numba.njit(cache=True)(function))


def borrowed(value: T) -> T:
    """``value`` — an array, or a tuple or named tuple of arrays (nested, with numbers beside) —
    whose arrays compiled code no longer reference-counts; the same value in Python.

    Call it at the top of a compiled function on the arrays its caller passed in, and use only
    what it returns from there on: those arrays stay alive because the caller holds them for the
    whole call. Never return a borrowed array, or keep one in anything that outlives the call.
    """
    return value


def _install() -> None:
    """Compile :func:`borrowed` as an intrinsic that copies each array's data pointer, shape and
    strides into a new array record with no owner (and increfs whatever else the value holds, as
    any new value must)."""
    from numba.core import types
    from numba.extending import intrinsic, overload
    from numba.np.arrayobj import populate_array

    def view(context: Any, builder: Any, typ: Any, value: Any) -> Any:
        if isinstance(typ, types.Array):
            source = context.make_array(typ)(context, builder, value=value)
            out = context.make_array(typ)(context, builder)
            populate_array(
                out,
                data=source.data,
                shape=source.shape,
                strides=source.strides,
                itemsize=source.itemsize,
                meminfo=None,
            )
            return out._getvalue()
        if isinstance(typ, types.BaseTuple):
            for k, member in enumerate(cast(Any, typ).types):
                value = builder.insert_value(value, view(context, builder, member, builder.extract_value(value, k)), k)
            return value
        context.nrt.incref(builder, typ, value)
        return value

    def typing(typingctx: Any, value: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return view(context, builder, signature.args[0], args[0])

        return value(value), codegen

    borrow: Any = intrinsic(typing)

    @overload(borrowed)
    def _borrowed(value: Any) -> Any:
        def implementation(value: Any) -> Any:
            return borrow(value)

        return implementation


_install()
