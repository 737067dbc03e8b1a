"""Ctrl-C inside the solver, for the tests of interrupted runs."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from piezoancf.fem.assembly import Problem


@contextlib.contextmanager
def ctrl_c_at(evaluation: int) -> Iterator[None]:
    """Within the block, the ``evaluation``-th call of ``Problem.residual_and_jacobian``
    raises KeyboardInterrupt (what Ctrl-C raises); the method is restored on leaving."""
    original = Problem.residual_and_jacobian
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
