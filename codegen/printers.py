"""C99 and numpy printers: integer powers become products, half-integer powers sqrt.

Both print the same CSE'd assignment lists, so the C and Python kernels are the same
arithmetic and can be compared to round-off.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter


def _expanded_power(printer, expr: sp.Pow, sqrt_name: str, one: str) -> str | None:
    base, exponent = expr.as_base_exp()
    if exponent.is_Integer and 0 < abs(int(exponent)) <= 8:
        n = abs(int(exponent))
        b = printer.parenthesize(base, sp.printing.precedence.PRECEDENCE["Mul"] + 1)
        product = "*".join([b] * n) if n == 1 else "(" + "*".join([b] * n) + ")"
        return product if exponent > 0 else f"({one}/{product})"
    if exponent.is_Rational and exponent.q == 2 and abs(exponent.p) <= 7:
        root = f"{sqrt_name}({printer._print(base)})"
        n = abs(int(exponent.p))
        product = root if n == 1 else "(" + "*".join([root] * n) + ")"
        return product if exponent > 0 else f"({one}/{product})"
    return None


class CPrinter(C99CodePrinter):
    """C99 with expanded powers and full-precision double literals."""

    def _print_Pow(self, expr):  # noqa: N802 (SymPy printer protocol)
        return _expanded_power(self, expr, "sqrt", "1.0") or super()._print_Pow(expr)

    def _print_Float(self, expr):  # noqa: N802
        return repr(float(expr))

    def _print_Rational(self, expr):  # noqa: N802
        return repr(expr.p / expr.q)  # correctly rounded, as C would fold p.0/q.0


class NumpyPrinter(NumPyPrinter):
    """numpy expressions with expanded powers (fast, and exact for complex-step input)."""

    def _print_Pow(self, expr, rational=False):  # noqa: N802
        return _expanded_power(self, expr, "numpy.sqrt", "1.0") or super()._print_Pow(expr, rational)

    def _print_Float(self, expr):  # noqa: N802
        return repr(float(expr))

    def _print_Rational(self, expr):  # noqa: N802
        return repr(expr.p / expr.q)  # correctly rounded, as C would fold p.0/q.0

    def _print_atan2(self, expr):  # noqa: N802
        # numpy.arctan2 has no complex loop; the template's _atan2 is analytic (complex step)
        return f"_atan2({self._print(expr.args[0])}, {self._print(expr.args[1])})"


def c_code(expr: sp.Expr) -> str:
    return CPrinter().doprint(expr)


def numpy_code(expr: sp.Expr) -> str:
    return NumpyPrinter().doprint(expr)  # functions as numpy.X; the template imports numpy
