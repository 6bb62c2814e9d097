"""The code ``sympy.lambdify(..., modules="math")`` prints, for generated per-tick functions.

Per-tick arithmetic on a few floats (an Euler step along the fields, a projection on a field)
is generated Python: it evaluates each entry by the code lambdify printed for it, in the
namespace of the lambdified function, so its numbers are that function's bit for bit.
:func:`print_entry` prints an entry as lambdify does, :func:`returns` says whether a
lambdified function returns exactly a given expression (otherwise the caller keeps calling it).
"""

from __future__ import annotations

import inspect
from typing import Callable, Sequence

import sympy as sp

__all__ = ["print_entry", "returns", "plain_names"]


def print_entry(expr: sp.Basic) -> str:
    """``expr`` as lambdify's "math" printer writes it (its printer and settings)."""
    from sympy.printing.pycode import PythonCodePrinter

    printer = PythonCodePrinter({"fully_qualified_modules": False, "inline": True,
                                 "allow_unknown_functions": True, "user_functions": {}})
    return printer.doprint(expr)


def returns(fn: Callable, source: str) -> bool:
    """Whether the lambdified ``fn`` is ``return <source>`` (its printed code, as read back)."""
    try:
        return f"return {source}\n" in inspect.getsource(fn)
    except (OSError, TypeError):
        return False


def plain_names(symbols: Sequence[sp.Symbol]) -> list[str] | None:
    """The names of ``symbols`` if each is a plain identifier not starting with ``_`` (as
    lambdify then names its arguments, and generated code may use them), else ``None``."""
    names = [s.name for s in symbols]
    if all(n.isidentifier() and not n.startswith("_") for n in names):
        return names
    return None
