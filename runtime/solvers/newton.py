"""One Newton for statics and dynamics: convergence per field in physical units, a
backtracking line search, factorization reuse.

A caller wraps its nonlinear system in a :class:`NewtonSystem` (statics: the load step's
equilibrium; dynamics: one generalized-α step) and calls :func:`newton`. The system owns
its state and its scaling; Newton sees only scaled residuals, Jacobians and increments.

**Line search.** The merit is the size of the Newton increment, measured in each field's
physical units (positions against the plate size, slopes against 1, ...): a trial point
``y + α d`` is accepted when the next Newton increment there is no larger than ``d``. A
residual norm is the wrong merit on a thin plate: its stiff membrane turns a tiny
misplacement into a large force, so a full rotation step raises ‖r‖ by orders of
magnitude and still converges in a few iterations (a residual test, or Deuflhard's
simplified correction with the old Jacobian, which grows ~5000× there, halved such steps
to 1/16 and took 3–10× the iterations). The next increment is computed with the trial's
own Jacobian, which the next iteration needs anyway, so an accepted full step costs
nothing extra; a non-finite or rejected trial is halved.

**Factorization reuse** (``variant = "modified"``): the factorization is kept, also into
the caller's next solve, while the residual contracts fast enough to converge within the
iteration budget at the observed rate and the increments do not grow; "full" refactorizes
every iteration.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sps

from ..fem.kernels import KernelError
from ..la.linear import Factorization, LinearSolver, SingularMatrix

#: halvings of a load increment or a time step before a solve gives up (statics, dynamics);
#: a step that needs more is, in every case measured, not a step worth taking (a 0.5 s step
#: of a 10 C/m² plate converged after 11 halvings and then crawled for minutes to a fold)
MAX_CUTS = 10
#: modified Newton refactorizes when the scaled residual falls by less than this per
#: iteration, or when the observed rate predicts more than the iteration budget
CONTRACTION_LIMIT = 0.5
#: below this share of the first residual the rate says nothing (round-off): keep going
ROUNDOFF_FLOOR = 1e-10
#: line search: trial step halvings before Newton gives up on an iteration
MAX_BACKTRACKS = 8
#: the line search's reference: the largest Newton increment of the last this many
#: iterations (non-monotone, Grippo–Lampariello–Lucidi: large-rotation Newton may raise its
#: increment for an iteration and still converge quadratically after)
MONOTONICITY_WINDOW = 4
#: after a line search cut, the smallest step accepted
MIN_STEP = 1.0 / 2 ** MAX_BACKTRACKS


class NewtonFailed(Exception):
    """A Newton solve did not converge; the message says why (the caller cuts its step)."""


class _StaleDirection(Exception):
    """The increment of a kept factorization leads nowhere: redo it with a fresh one."""


class NewtonSystem(Protocol):
    """A nonlinear system ``r(y) = 0`` in scaled rows and unknowns, with its own state.

    ``evaluate`` works at the current iterate, ``move`` sets the iterate to the last
    accepted one plus ``alpha·d`` (``d`` in scaled unknowns), ``accept`` makes the current
    iterate the accepted one, ``converged`` judges an increment per field in physical
    units at the current iterate, and ``increment_scales`` gives those units for ``d`` (the line
    search's norm).
    """

    ordering: np.ndarray | None

    def evaluate(self, want_jacobian: bool) -> tuple[np.ndarray, sps.csr_matrix | None]: ...

    def move(self, d: np.ndarray, alpha: float) -> None: ...

    def accept(self) -> None: ...

    def converged(self, d: np.ndarray) -> bool: ...

    def increment_scales(self) -> np.ndarray: ...


@dataclass
class NewtonOptions:
    tolerance: float
    max_iterations: int
    variant: str = "modified"  # "modified" | "full"


@dataclass
class NewtonStats:
    """Counters a solve adds to (one per run)."""

    iterations: int = 0
    assembly_seconds: float = 0.0
    backtracks: int = 0


@dataclass
class NewtonOutcome:
    iterations: int
    factorization: Factorization | None  # what modified Newton may carry into the next solve


def newton(system: NewtonSystem, options: NewtonOptions, linear: LinearSolver,
           stats: NewtonStats, kept: Factorization | None = None,
           trace: Callable[[int, float, float], None] | None = None) -> NewtonOutcome:
    """Solve ``system`` from its current state; raises :class:`NewtonFailed`.

    ``kept`` is a factorization from an earlier solve of the same matrix structure and
    scaling (modified Newton only). ``trace(iteration, residual, step)`` is called after
    every iteration (the command line's ``-v -v`` log).
    """
    modified = options.variant == "modified"
    factorization = kept if modified else None
    r, jac = _evaluate(system, factorization is None, stats)
    fresh = factorization is None  # the factorization is the current point's own Jacobian
    if fresh:
        factorization = _factorize(linear, jac, system.ordering)
    d = _solve(linear, factorization, -r)
    norm0 = previous = np.inf
    sizes: list[float] = []  # the increments' sizes, in the fields' units
    for it in range(1, options.max_iterations + 1):
        norm = float(np.linalg.norm(factorization.scale * r))
        norm0 = norm if it == 1 else norm0
        system.move(d, 1.0)
        if system.converged(d):
            system.accept()
            stats.iterations += 1
            _trace(trace, it, norm, 1.0)
            return NewtonOutcome(it, factorization if modified else None)
        refresh = not modified or _slow(norm, previous, norm0, it, options)
        units = system.increment_scales()
        sizes.append(float(np.linalg.norm(d / units)))
        reference = max(sizes[-MONOTONICITY_WINDOW:])
        try:
            alpha, r, factorization, d, fresh = _line_search(
                system, d, units, reference, factorization, refresh, not fresh, linear, stats)
            if not (fresh or modified):  # full Newton after a shortened step
                system.accept()
                r, jac = _evaluate(system, True, stats)
                factorization, fresh = _factorize(linear, jac, system.ordering), True
                d = _solve(linear, factorization, -r)
        except _StaleDirection:
            # back to the accepted point, with a fresh Jacobian there (a full Newton step)
            system.move(d, 0.0)
            r, jac = _evaluate(system, True, stats)
            factorization = _factorize(linear, jac, system.ordering)
            fresh = True
            d = _solve(linear, factorization, -r)
            sizes.pop()
            continue
        system.accept()
        stats.iterations += 1
        _trace(trace, it, norm, alpha)
        # or the scaled residual fell by the tolerance from the solve's start (the increments
        # of a weakly driven potential can sit at round-off above tol·|φ|)
        if alpha == 1.0 and it >= 2 and \
                float(np.linalg.norm(factorization.scale * r)) <= options.tolerance * norm0:
            return NewtonOutcome(it, factorization if modified else None)
        previous = norm
    raise NewtonFailed(f"no convergence in {options.max_iterations} Newton iterations "
                       f"(scaled residual {norm:.3e}, started at {norm0:.3e})")


def _slow(norm: float, previous: float, norm0: float, it: int, options: NewtonOptions) -> bool:
    """Modified Newton: drop the factorization when the residual contracts too slowly to
    converge within the iteration budget (or not at all). Near round-off the rate says
    nothing, so the factorization is kept there."""
    if norm <= ROUNDOFF_FLOOR * norm0 or not np.isfinite(previous):
        return False
    rate = norm / previous
    if rate > CONTRACTION_LIMIT:
        return True
    target = options.tolerance * norm0
    if norm <= target or rate <= 0.0:
        return False
    needed = np.log(target / norm) / np.log(rate)  # iterations left at this rate
    return it + needed > options.max_iterations


def _line_search(system: NewtonSystem, d: np.ndarray, units: np.ndarray, reference: float,
                 factorization: Factorization, refresh: bool, stale: bool,
                 linear: LinearSolver, stats: NewtonStats
                 ) -> tuple[float, np.ndarray, Factorization, np.ndarray, bool]:
    """Backtrack from the full step (already moved to) until the next Newton increment at
    the trial point, in the fields' ``units``, is no larger than ``reference`` (the
    largest of the last few increments); returns α and the residual, factorization and
    increment at the accepted trial, and whether that factorization is the trial's own.
    ``stale``: ``d`` came from a factorization of another point (modified Newton); when
    even the trial's own Jacobian rejects it, :class:`_StaleDirection` asks for a fresh
    Newton step instead of a shorter stale one.

    With ``refresh`` (full Newton) the full step's next increment uses the trial's own
    Jacobian, which the next iteration needs anyway; modified Newton tries the kept
    factorization first and refreshes it, at the same trial, when the increment would grow.
    """
    why = "non-finite residual"
    try:
        r, jac = _evaluate(system, refresh, stats)
        trial = _factorize(linear, jac, system.ordering) if refresh else factorization
        d_next = _solve(linear, trial, -r)
        if not refresh and np.linalg.norm(d_next / units) > reference:
            # the kept factorization no longer contracts here: a fresh one, same trial
            refresh = True
            r, jac = _evaluate(system, True, stats)
            trial = _factorize(linear, jac, system.ordering)
            d_next = _solve(linear, trial, -r)
    except NewtonFailed as exc:
        why = str(exc)
    else:
        if np.linalg.norm(d_next / units) <= reference:
            return 1.0, r, trial, d_next, refresh
        why = "the Newton increment grew at every trial step"
    if stale:  # not a Newton direction here: no shorter step along it helps
        raise _StaleDirection
    # shorter steps, each judged by the simplified correction with this point's own
    # factorization (Deuflhard's restricted monotonicity test): a residual and a
    # back-substitution per trial, no assembly of K
    size = float(np.linalg.norm(d / units))
    alpha = 1.0
    for _ in range(MAX_BACKTRACKS):
        stats.backtracks += 1
        alpha *= 0.5
        system.move(d, alpha)
        try:
            r, _ = _evaluate(system, False, stats)
            d_bar = _solve(linear, factorization, -r)
        except NewtonFailed as exc:
            why = str(exc)
            continue
        if np.linalg.norm(d_bar / units) <= (1.0 - 0.25 * alpha) * size:
            return alpha, r, factorization, d_bar, False
        why = "the Newton increment grew at every trial step"
    raise NewtonFailed(f"the line search found no acceptable step down to {alpha:.3g} of "
                       f"the Newton step ({why})")


def _evaluate(system: NewtonSystem, want_jacobian: bool,
              stats: NewtonStats) -> tuple[np.ndarray, sps.csr_matrix | None]:
    start = time.perf_counter()
    try:
        r, jac = system.evaluate(want_jacobian)
    except KernelError as exc:
        raise NewtonFailed(f"kernel error: {exc}") from exc
    finally:
        stats.assembly_seconds += time.perf_counter() - start
    if not np.all(np.isfinite(r)):
        raise NewtonFailed("non-finite residual")
    return r, jac


def _factorize(linear: LinearSolver, jac: sps.csr_matrix | None,
               ordering: np.ndarray | None) -> Factorization:
    if jac is None:  # pragma: no cover - the loop always assembles before it factorizes
        raise NewtonFailed("no Jacobian to factorize")
    try:
        return linear.factorize(jac, ordering)
    except SingularMatrix as exc:
        raise NewtonFailed(f"singular Newton matrix (rigid-body motion or a mechanism): "
                           f"{exc}") from exc


def _solve(linear: LinearSolver, factorization: Factorization, rhs: np.ndarray) -> np.ndarray:
    start = time.perf_counter()
    try:
        d = factorization.solve(rhs)
    except SingularMatrix as exc:
        raise NewtonFailed(f"singular Newton matrix: {exc}") from exc
    finally:
        linear.seconds += time.perf_counter() - start
    if not np.all(np.isfinite(d)):
        raise NewtonFailed("non-finite Newton increment")
    return d


def _trace(trace: Callable[[int, float, float], None] | None, it: int, norm: float,
           alpha: float) -> None:
    if trace is not None:
        trace(it, norm, alpha)
