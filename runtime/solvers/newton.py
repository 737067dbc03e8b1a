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

**Factorization reuse** (``variant = "modified"``), by measured cost: a caller's
:class:`Reuse` carries the factorization from one solve into the next with the measured
costs of an iteration (a residual and a back-substitution) and of a refresh (the Jacobian's
assembly and a factorization). Within a solve the kept factorization is refreshed when the
iterations it still needs at its observed rate cost more than a refresh and the iterations
after one; between solves the renewal rule of a replacement problem minimises the mean
cost per solve: a solve starts with a fresh factorization when the last one cost more than
the mean per solve since the kept factorization was made, its making included. "full"
refactorizes every iteration.

**One call into C.** Where the system offers ``kept_iterations`` (a dynamic step with the
C helpers), the iterations with a kept factorization run in one call: the same move, test,
rule, residual, solve and line-search test in the same order, handing back to the loop
here any iteration that needs more (a refresh, a shorter step, a failed evaluation); both
routes decide alike (``tests/test_fast_iteration.py``).

**Stopping test**: every increment per field in its physical units
(``NewtonSystem.increment_scales`` at the point it leads to) below the tolerance. The
error estimate from the contraction rate, θ/(1 − θ)|d| (Hairer & Wanner), is not used:
with θ from two increments it misjudged slow components (a floating conductor's charge, a
tiny vibration's energy) by up to ten times, for 8 % fewer iterations on the 4×4 pendulum.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sps

from ..fem.kernels import KernelError, c_helpers
from ..la.linear import Factorization, LinearSolver, SingularMatrix, solver_choice

#: halvings of a load increment or a time step before a solve gives up (statics, dynamics);
#: a step that needs more is, in every case measured, not a step worth taking (a 0.5 s step
#: of a 10 C/m² plate converged after 11 halvings and then crawled for minutes to a fold)
MAX_CUTS = 10
#: iterations a solve takes after a fresh factorization: one Newton step to the tolerance
#: and one more increment that shows it (the cost rule's price of a refresh, in iterations)
FRESH_ITERATIONS = 2
#: best of this many timings of each part when the costs are measured
COST_REPEATS = 3
#: dry calls of the C loop per count, for the time of one of its iterations
KEPT_TIMING_REPEATS = 5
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
    iterate the accepted one, and ``increment_scales`` gives the fields' physical units for
    ``d`` at the current iterate (the stopping test's and the line search's measure).

    Optional, for speed: ``move_and_test(d, tol)`` moves by the full ``d`` and returns the
    stopping test there (None: Newton tests), and ``kept_iterations(factorization, loop,
    tol, costs, max_iterations)`` runs the iterations with a kept factorization, and the
    solve's start with it, in one call (the dynamic step's C loop, ``KeptIterations``).
    """

    ordering: np.ndarray | None

    def evaluate(self, want_jacobian: bool) -> tuple[np.ndarray, sps.csr_matrix | None]: ...

    def move(self, d: np.ndarray, alpha: float) -> None: ...

    def accept(self) -> None: ...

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


@dataclass(frozen=True)
class NewtonCosts:
    """Measured seconds of an iteration with a kept factorization (``iteration``: a
    residual and a back-substitution) and of what a fresh one adds (``refresh``: the
    Jacobian's assembly and the factorization)."""

    iteration: float
    refresh: float

    @property
    def ratio(self) -> float:
        """A refresh's cost in iterations."""
        return self.refresh / self.iteration

    def to_dict(self) -> dict[str, float]:
        return {"iteration": self.iteration, "refresh": self.refresh}

    @classmethod
    def from_dict(cls, data: dict[str, float]) -> NewtonCosts:
        return cls(float(data["iteration"]), float(data["refresh"]))


@dataclass
class Reuse:
    """What modified Newton carries from one solve into the next (one per run): the kept
    factorization, the measured costs (measured in the first solve unless given: a resumed
    run passes the interrupted run's, so its decisions are the same), and the current
    cycle, the solves since the kept factorization was made, for the renewal rule (costs in
    iterations, the making counted as ``costs.ratio``)."""

    costs: NewtonCosts | None = None
    factorization: Factorization | None = None
    cycle_cost: float = 0.0
    cycle_solves: int = 0
    last: float = 0.0  # the last solve's iterations with the kept factorization

    def drop(self) -> None:
        """Forget the factorization and its cycle (the costs stay)."""
        self.factorization, self.cycle_cost, self.cycle_solves, self.last = None, 0.0, 0, 0.0

    def renew(self) -> bool:
        """Start the next solve with a fresh factorization: the last solve cost more than
        the cycle's mean per solve (with increasing costs per solve, this minimises the
        long-run mean; Barlow & Proschan's age replacement)."""
        return self.factorization is not None and self.cycle_solves > 0 and \
            self.last > self.cycle_cost / self.cycle_solves

    def refreshed(self, factorization: Factorization) -> None:
        """A new cycle: ``factorization`` was just made."""
        assert self.costs is not None
        self.factorization, self.cycle_cost, self.cycle_solves = factorization, \
            self.costs.ratio, 0

    def solved(self, factorization: Factorization, iterations: int) -> None:
        """A solve converged after ``iterations`` with ``factorization`` (kept)."""
        self.factorization = factorization
        self.cycle_cost += iterations
        self.cycle_solves += 1
        self.last = float(iterations)


@dataclass
class NewtonOutcome:
    iterations: int


@dataclass
class KeptIterations:
    """Newton's loop variables, for a system that runs the iterations with a kept
    factorization in one call (``kept_iterations``, a C loop of the same operations): the
    increment to take and the fields' units at the accepted iterate, the last increment's
    size in them (None: not yet known), the sizes so far (the line search's reference), the
    iterations with this factorization, the last one's share of the tolerance, the
    iteration's number, and the scaled residual at the iterate and at the solve's start.
    The call updates them, and reports what it did: ``committed`` iterations (accepted),
    ``residuals`` evaluated, the seconds of those and of the solves."""

    d: np.ndarray | None
    units: np.ndarray | None
    size: float | None
    sizes: list[float]
    used: int
    q_prev: float
    it: int
    norm: float
    norm0: float
    start: bool = False  # the call makes the solve's start (d, units, norm0) first
    committed: int = 0
    residuals: int = 0
    residual_seconds: float = 0.0
    solve_seconds: float = 0.0


def newton(system: NewtonSystem, options: NewtonOptions, linear: LinearSolver,
           stats: NewtonStats, reuse: Reuse | None = None,
           trace: Callable[[int, float, float], None] | None = None) -> NewtonOutcome:
    """Solve ``system`` from its current state; raises :class:`NewtonFailed`.

    ``reuse`` (modified Newton) carries a factorization of the same matrix structure and
    scaling from the caller's earlier solves, and the costs the rule weighs (measured here
    when it has none). ``trace(iteration, residual, step)`` is called after every
    iteration (the command line's ``-v -v`` log).
    """
    modified = options.variant == "modified"
    if reuse is None or not modified:
        reuse = Reuse()
    if modified and reuse.costs is None:
        reuse.costs = measure_costs(system)
    if modified and reuse.renew():
        reuse.drop()
    factorization = reuse.factorization if modified else None
    tol = options.tolerance
    sizes: list[float] = []  # the increments' sizes, in the fields' units
    # the kept factorization's iterations in one call, where the system offers it (the
    # dynamic step with the C helpers); an iteration it hands back runs below
    kept = getattr(system, "kept_iterations", None) if modified and trace is None else None
    loop = None
    if kept is not None and factorization is not None:  # the start in the same call
        loop = KeptIterations(None, None, None, sizes, 0, np.inf, 1, 0.0, 0.0, start=True)
        converged = _run_kept(kept, factorization, loop, tol, options, reuse, stats, linear)
        if converged:
            return NewtonOutcome(loop.it)
        if converged is None:
            kept = loop = None
        elif loop.start:  # handed back before its start was made: made below
            loop = None
    size: float | None = None  # |d| in the fields' units, when already known
    if loop is None:
        fresh = factorization is None  # the factorization is the current point's own Jacobian
        r, jac = _evaluate(system, fresh, stats)
        if fresh:
            factorization = _factorize(linear, jac, system.ordering)
            if modified:
                reuse.refreshed(factorization)
        assert factorization is not None
        d = _solve(linear, factorization, -r)
        norm = norm0 = _norm(factorization.scale * r)  # the scaled residual at the iterate
        units = system.increment_scales()  # the fields' units at the iterate
        used = 0  # iterations with the current factorization
        q_prev = np.inf  # the last increment's largest share of the tolerance (this one's)
        it, try_kept = 0, True
    else:  # the iteration the call handed back runs first, here
        assert loop.d is not None and loop.units is not None
        fresh = False
        d, units, size, used, q_prev, norm, norm0 = (loop.d, loop.units, loop.size,
                                                     loop.used, loop.q_prev, loop.norm,
                                                     loop.norm0)
        it, try_kept = loop.it - 1, False
    assert factorization is not None
    while it < options.max_iterations:
        it += 1
        if kept is not None and try_kept:
            loop = KeptIterations(d, units, size, sizes, used, q_prev, it, norm, norm0)
            converged = _run_kept(kept, factorization, loop, tol, options, reuse, stats, linear)
            if converged:
                return NewtonOutcome(loop.it)
            if converged is None:  # the system cannot take this factorization: not again
                kept = None
            else:
                assert loop.d is not None and loop.units is not None
                d, units, size, used, q_prev, norm = (loop.d, loop.units, loop.size,
                                                      loop.used, loop.q_prev, loop.norm)
                if loop.committed:
                    fresh = False
                it = loop.it
                if it > options.max_iterations:
                    break
        try_kept = True
        largest, in_units, _ = increment_size(d, units, tol)
        q = largest / tol
        rate = q / q_prev if used else np.inf  # contraction of this factorization's iteration
        used += 1
        # converged: every increment below the tolerance in its field's units (NaN compares
        # False: a non-finite increment never is), judged at the point it leads to
        converged = _move_and_test(system, d, tol)
        trial_units = system.increment_scales()
        if converged:
            system.accept()
            stats.iterations += 1
            _trace(trace, it, norm, 1.0)
            if modified:
                reuse.solved(factorization, used)
            return NewtonOutcome(it)
        refresh = not modified or _refresh_pays(q, rate, reuse.costs, it, options)
        sizes.append(in_units if size is None else size)
        reference = max(sizes[-MONOTONICITY_WINDOW:])
        try:
            alpha, r, factorization, d, fresh, size = _line_search(
                system, d, units, trial_units, reference, factorization, refresh, not fresh,
                linear, stats)
            units = trial_units if alpha == 1.0 else system.increment_scales()
            if not (fresh or modified):  # full Newton after a shortened step
                system.accept()
                r, jac = _evaluate(system, True, stats)
                factorization, fresh = _factorize(linear, jac, system.ordering), True
                d, size = _solve(linear, factorization, -r), None
        except _StaleDirection:
            # back to the accepted point (its units stay), with a fresh Jacobian there (a
            # full Newton step)
            system.move(d, 0.0)
            r, jac = _evaluate(system, True, stats)
            factorization = _factorize(linear, jac, system.ordering)
            fresh = True
            d, size = _solve(linear, factorization, -r), None
            norm = _norm(factorization.scale * r)
            sizes.pop()
            used, q_prev = 0, np.inf
            if modified:
                reuse.refreshed(factorization)
            continue
        if fresh:
            used, q_prev = 0, np.inf
            if modified:
                reuse.refreshed(factorization)
        else:
            q_prev = q
        system.accept()
        stats.iterations += 1
        _trace(trace, it, norm, alpha)
        norm = _norm(factorization.scale * r)
        # or the scaled residual fell by the tolerance from the solve's start (the increments
        # of a weakly driven potential can sit at round-off above tol·|φ|)
        if alpha == 1.0 and it >= 2 and norm <= tol * norm0:
            if modified:
                reuse.solved(factorization, used)
            return NewtonOutcome(it)
    raise NewtonFailed(f"no convergence in {options.max_iterations} Newton iterations "
                       f"(scaled residual {norm:.3e}, started at {norm0:.3e})")


def _run_kept(kept: Callable[..., bool | None], factorization: Factorization,
              loop: KeptIterations, tol: float, options: NewtonOptions, reuse: Reuse,
              stats: NewtonStats, linear: LinearSolver) -> bool | None:
    """One ``kept_iterations`` call from ``loop``: None when the system cannot take the
    factorization, else whether the solve converged, with the call's iterations and
    seconds booked into the solve's counters (and the factorization kept for the next
    solve when it converged)."""
    converged = kept(factorization, loop, tol, reuse.costs, options.max_iterations)
    if converged is not None:
        stats.iterations += loop.committed
        stats.assembly_seconds += loop.residual_seconds
        linear.seconds += loop.solve_seconds
        if converged:
            reuse.solved(factorization, loop.used)
    return converged


def _move_and_test(system: NewtonSystem, d: np.ndarray, tol: float) -> bool:
    """Move the system by the full increment ``d`` and test it at the new iterate: one
    call where the system offers ``move_and_test`` and it tests (the dynamic step's C
    helper; None when it only moved)."""
    mover = getattr(system, "move_and_test", None)
    below = mover(d, tol) if mover is not None else system.move(d, 1.0)
    if below is not None:
        return bool(below)
    return increment_size(d, system.increment_scales(), tol)[2]


def _norm(v: np.ndarray) -> float:
    """The 2-norm (numpy's own for a vector, without its argument handling)."""
    return math.sqrt(float(v @ v))


def increment_size(d: np.ndarray, units: np.ndarray,
                   tol: float = 0.0) -> tuple[float, float, bool]:
    """The increment ``d`` in its fields' ``units``: the largest |d_i| / units_i, the
    2-norm of d / units, and whether every |d_i| <= tol units_i (a NaN never is). One call
    into the C helpers when they are built (five numpy passes otherwise)."""
    helpers = c_helpers()
    if helpers is not None and d.dtype == units.dtype == np.float64 and \
            d.flags.c_contiguous and units.flags.c_contiguous:
        ffi, lib = helpers
        out = np.empty(2)
        below = lib.pz_increment_size(d.size, ffi.from_buffer("double[]", d),
                                      ffi.from_buffer("double[]", units), tol,
                                      ffi.from_buffer("double[]", out))
        return float(out[0]), float(out[1]), bool(below)
    scaled = np.abs(d) / units
    return (float(scaled.max(initial=0.0)), _norm(scaled),
            bool((np.abs(d) <= tol * units).all()))


def _refresh_pays(q: float, rate: float, costs: NewtonCosts | None, it: int,
                  options: NewtonOptions) -> bool:
    """Modified Newton: refactorize when the iterations the kept factorization still
    needs at its observed ``rate``, from ``q`` times the tolerance, cost more than a refresh
    and the iterations after one, or would exceed the iteration budget. The first increment
    of a factorization shows no rate: it is kept for a second one."""
    if not np.isfinite(rate):
        return False
    if rate >= 1.0:
        return True
    # math.log: the C loop's log (pz_kept_iterations), so both decide alike
    needed = math.log(q) / -math.log(rate) if q > 1.0 and rate > 0.0 else 0.0
    ratio = costs.ratio if costs is not None else 0.0
    return needed > ratio + FRESH_ITERATIONS or it + needed > options.max_iterations


#: measured costs by the kind and size of system and the linear solver chosen, for the
#: process's lifetime: the runs of one size in one process decide alike (the same scene
#: gives the same bits) and measure once
_MEASURED: dict[tuple[str, int, str, bool], NewtonCosts] = {}


def measure_costs(system: NewtonSystem, repeats: int = COST_REPEATS) -> NewtonCosts:
    """Time an iteration with a kept factorization (a residual, a back-substitution, the
    move to the new iterate and its units: what the loop does besides its few vector
    operations) and a refresh (the Jacobian's assembly and a factorization, less the
    residual an iteration makes anyway) at the system's current state, best of
    ``repeats``, with a solver of its own, so the caller's counters and choices stay as
    they are; the state is left where it was. Measured once per kind and size of system in
    a process (``_MEASURED``). (Timing the residual and the solve alone put the iteration at
    half its cost in a run on the 4×4 pendulum, 0.48 against 0.97 ms, and so kept
    factorizations too long.)"""
    size = -1 if system.ordering is None else int(np.size(system.ordering))
    kept = getattr(system, "kept_iterations", None)
    key = (type(system).__name__, size, solver_choice(), kept is not None)
    if key in _MEASURED:
        return _MEASURED[key]
    linear, stats = LinearSolver(), NewtonStats()
    residual = refresh = iteration = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        r, jac = _evaluate(system, True, stats)
        factorization = _factorize(linear, jac, system.ordering)
        refresh = min(refresh, time.perf_counter() - start)
        _solve(linear, factorization, -r)  # a factorization's first solve checks itself
        start = time.perf_counter()
        r, _ = _evaluate(system, False, stats)
        residual = min(residual, time.perf_counter() - start)
        start = time.perf_counter()
        r, _ = _evaluate(system, False, stats)
        d = _solve(linear, factorization, -r)  # as a kept factorization's iteration solves
        system.move(d, 1.0)
        system.increment_scales()
        seconds = time.perf_counter() - start
        system.move(d, 0.0)
        if kept is not None:  # the iteration as the system runs it, in one call into C
            seconds = _kept_iteration_seconds(kept, factorization, d,
                                              system.increment_scales(), seconds)
        iteration = min(iteration, seconds)
    costs = _MEASURED[key] = NewtonCosts(iteration, max(refresh - residual, 0.0))
    return costs


def _kept_iteration_seconds(kept: Callable[..., bool | None], factorization: Factorization,
                            d: np.ndarray, units: np.ndarray, otherwise: float) -> float:
    """An iteration's seconds in a system's ``kept_iterations``: the fastest of
    KEPT_TIMING_REPEATS dry calls of one iteration less the fastest of as many of none (the
    call's own set-up is paid once a solve, not once an iteration), and never less than the
    residual and solve seconds the call measured inside; or ``otherwise`` when the call does
    not apply or did not make the iteration whole. (One call of each, differenced, is at the
    mercy of one pause in either: a 4×4 pendulum run measured 0.018 ms for a 0.1 ms
    iteration, kept its factorizations about ten times too long and took 10 228 iterations
    where 7 000 do.) Tolerance 0: never converged, so the iteration is done whole; dry: the
    state stays."""
    fastest = [np.inf, np.inf]  # by iterations allowed: 0, 1
    inside = np.inf
    for _ in range(KEPT_TIMING_REPEATS):
        for count in (0, 1):
            loop = KeptIterations(d, units, None, [], 0, np.inf, 1, 0.0, 0.0)
            start = time.perf_counter()
            ran = kept(factorization, loop, 0.0, None, count, dry=True)
            fastest[count] = min(fastest[count], time.perf_counter() - start)
            if ran is None:
                return otherwise
        if not loop.residuals:
            return otherwise
        inside = min(inside, loop.residual_seconds + loop.solve_seconds)
    return max(fastest[1] - fastest[0], inside)


def _line_search(system: NewtonSystem, d: np.ndarray, units: np.ndarray,
                 trial_units: np.ndarray, reference: float, factorization: Factorization,
                 refresh: bool, stale: bool, linear: LinearSolver, stats: NewtonStats
                 ) -> tuple[float, np.ndarray, Factorization, np.ndarray, bool, float | None]:
    """Backtrack from the full step (already moved to) until the next Newton increment at
    the trial point, in the fields' units (``trial_units`` at the full step, the current
    point's ``units`` for shorter ones), is no larger than ``reference`` (the largest of the
    last few increments); returns α and the residual, factorization and increment at the
    accepted trial, whether that factorization is the trial's own, and the increment's size
    in the trial's units (None after a shorter step).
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
        size = increment_size(d_next, trial_units)[1]
        if not refresh and size > reference:
            # the kept factorization no longer contracts here: a fresh one, same trial
            refresh = True
            r, jac = _evaluate(system, True, stats)
            trial = _factorize(linear, jac, system.ordering)
            d_next = _solve(linear, trial, -r)
            size = increment_size(d_next, trial_units)[1]
    except NewtonFailed as exc:
        why = str(exc)
    else:
        if size <= reference:
            return 1.0, r, trial, d_next, refresh, size
        why = "the Newton increment grew at every trial step"
    if stale:  # not a Newton direction here: no shorter step along it helps
        raise _StaleDirection
    # shorter steps, each judged by the simplified correction with this point's own
    # factorization (Deuflhard's restricted monotonicity test): a residual and a
    # back-substitution per trial, no assembly of K
    size = _norm(d / units)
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
        if _norm(d_bar / units) <= (1.0 - 0.25 * alpha) * size:
            return alpha, r, factorization, d_bar, False, None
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
    if not np.isfinite(r).all():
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
    return d  # finite: Factorization.solve checks


def _trace(trace: Callable[[int, float, float], None] | None, it: int, norm: float,
           alpha: float) -> None:
    if trace is not None:
        trace(it, norm, alpha)
