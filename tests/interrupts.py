"""Ctrl-C inside the solver, for the tests of interrupted runs."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from piezoancf.fem.assembly import Problem
from piezoancf.solvers import genalpha


@contextlib.contextmanager
def ctrl_c_at(evaluation: int) -> Iterator[None]:
    """Within the block, the ``evaluation``-th call of ``Problem.residual_and_jacobian``
    raises KeyboardInterrupt (what Ctrl-C raises); the method is restored on leaving.
    Newton's kept iterations in C (``pz_kept_iterations``) evaluate their residuals without
    that method, so they are off in the block: every evaluation is counted here."""
    original = Problem.residual_and_jacobian
    original_kept = genalpha._Integrator._make_fast_kept
    genalpha._Integrator._make_fast_kept = lambda self: None  # type: ignore[method-assign]
    calls = 0

    def interrupting(self, *args, **kwargs):
        nonlocal calls
        calls += 1
        if calls == evaluation:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    Problem.residual_and_jacobian = interrupting  # type: ignore[method-assign]
    try:
        yield
    finally:
        Problem.residual_and_jacobian = original  # type: ignore[method-assign]
        genalpha._Integrator._make_fast_kept = original_kept  # type: ignore[method-assign]
