"""Static Newton on the coupled system: load increments, line search, step cutting.

The coupled Jacobian is symmetric indefinite (mechanical block positive, electric block
negative, multiplier rows zero on the diagonal). ``linear.LinearSolver`` scales it
symmetrically (the mechanical ≈ E h and electric ≈ χ/h entries, thirteen orders apart,
to one size) and factorizes it by banded Cholesky when it is positive definite (purely
mechanical), bordered Cholesky with a few multipliers, else SuperLU (or PARDISO when
installed) on the mesh's nested-dissection ordering. Convergence is judged in physical
units for each field.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Collection
from dataclasses import dataclass, field

import numpy as np

from ..errors import SolveError
from ..fem.assembly import Problem
from ..la.linear import Factorization, LinearSolver, SingularMatrix  # noqa: F401 (re-exported)
from ..scene.schema import StaticSettings
from .checks import (
    OutOfPlaneStability,
    buckling_message,
    inverted_element,
    load_value,
    rigid_body_modes,
)
from .newton import MAX_CUTS, NewtonFailed, NewtonOptions, NewtonStats, Reuse, newton

log = logging.getLogger("piezoancf.newton")

@dataclass
class StaticStep:
    factor: float
    x: np.ndarray
    lam: np.ndarray
    iterations: int


@dataclass
class StaticResult:
    steps: list[StaticStep] = field(default_factory=list)
    newton_iterations: int = 0
    cuts: int = 0
    backtracks: int = 0  # line-search halvings of Newton steps
    converged: bool = False
    message: str = ""
    assembly_seconds: float = 0.0
    solve_seconds: float = 0.0
    linear_backends: dict[str, int] = field(default_factory=dict)  # factorizations by backend


class Equilibrium:
    """One load step's equilibrium ``R(x, λ) = 0`` over the free unknowns and the joints'
    multipliers, as a :class:`~piezoancf.solvers.newton.NewtonSystem`."""

    def __init__(self, problem: Problem, x: np.ndarray, lam: np.ndarray,
                 scales: dict[int, float]) -> None:
        self.problem, self.scales = problem, scales
        self.ordering = problem.ordering
        self.x = problem.prescribed(x.copy(), scales)
        self.lam = lam.copy()
        self._accepted = (self.x, self.lam)

    def evaluate(self, want_jacobian: bool):
        return self.problem.residual_and_jacobian(self.x, self.lam, self.scales,
                                                  want_k=want_jacobian)

    def move(self, d: np.ndarray, alpha: float) -> None:
        x0, lam0 = self._accepted
        self.x = self.problem.constraints.expand(x0, alpha * d)
        self.lam = lam0 + alpha * d[self.problem.free.size:]

    def accept(self) -> None:
        self._accepted = (self.x, self.lam)

    def increment_scales(self) -> np.ndarray:
        return self.problem.increment_scales(self.x, self.lam)


def _book(result: StaticResult, linear: LinearSolver, stats: NewtonStats) -> None:
    result.newton_iterations, result.assembly_seconds = stats.iterations, stats.assembly_seconds
    result.backtracks = stats.backtracks
    result.solve_seconds, result.linear_backends = linear.seconds, linear.backend_counts


def _missing_bending(problem: Problem) -> str:
    """Why a failed solve may have failed: out-of-plane loads on a plate without bending."""
    from ..physics.effects import _out_of_plane_reasons

    reasons = _out_of_plane_reasons(problem.scene)
    if "bending" in problem.plan.effects or not reasons:
        return ""
    return (f"; the effect 'bending' is left out of effects = [...] but {reasons[0]}: a flat "
            "plate without bending has no stiffness against it (add 'bending' to effects)")


def solve_static(problem: Problem, settings: StaticSettings | None = None,
                 on_step: Callable[[StaticStep], None] | None = None,
                 only: Collection[int] | None = None,
                 quiet_sources: Collection[str] = ()) -> StaticResult:
    """Load-stepped Newton; every converged step is passed to ``on_step`` as it finishes.
    ``only``: the indices of the loads applied (default all; the others stay at 0, e.g. the
    excitation of a harmonic analysis about a static state); ``quiet_sources``: voltage
    sources ("circuit.j") held at 0 V instead of their value (likewise)."""
    settings = settings or problem.scene.static
    applied = set(range(len(problem.scene.loads)) if only is None else only)
    steps = max([settings.steps] + [load.steps or 1 for i, load in
                                    enumerate(problem.scene.loads) if i in applied])
    free_motions = rigid_body_modes(problem)
    if free_motions:
        raise SolveError("static set-up (reference state)", "the plate has rigid-body motion: "
                         f"{', '.join(free_motions)} not held by any bc or joint (the Newton "
                         'matrix is singular); add a [[bc]] (e.g. fix = "clamp" on an edge, '
                         "or pins) or a [[joint]]")
    result = StaticResult()
    linear = LinearSolver()
    stats = NewtonStats()
    options = NewtonOptions(settings.tolerance, settings.max_iterations, settings.newton)
    reuse = Reuse()  # modified Newton's factorization, carried from one load step to the next

    def trace(it: int, norm: float, alpha: float) -> None:
        log.debug("load step %d (factor %.6g) iteration %d: scaled residual %.3e, step %.3g",
                  step_no + 1, target, it, norm, alpha)

    # the in-plane model checks every converged load step for out-of-plane stability
    stability = OutOfPlaneStability(problem) if problem.plan.in_plane else None
    x = problem.reference_state()
    lam = np.zeros(problem.n_mult)
    factor, increment, cuts_in_row = 0.0, 1.0 / steps, 0
    step_no = 0
    while factor < 1.0 - 1e-12:
        target = min(1.0, factor + increment)
        scales = problem.load_scales(target, only=applied, quiet=quiet_sources)
        try:
            system = Equilibrium(problem, x, lam, scales)
            outcome = newton(system, options, linear, stats, reuse, trace)
            x_new, lam_new, its = system.x, system.lam, outcome.iterations
            # a converged but collapsed or folded plate is not a result: cut the increment
            # (a real fold is then caught with a smaller step), and name the element if not
            inverted = inverted_element(problem, x_new, x)
            if inverted is not None:
                raise NewtonFailed(inverted)
        except NewtonFailed as exc:
            reuse.drop()
            result.cuts += 1
            cuts_in_row += 1
            if cuts_in_row > MAX_CUTS:
                loads = "; ".join(f"load.{i}: {load_value(problem, i, target)}"
                                  for i in range(len(problem.scene.loads)))
                where = f"load step {step_no + 1} (load factor {target:.6g}" + \
                    (f"; {loads})" if loads else ")")
                result.message = f"{where}: {exc}; gave up after {MAX_CUTS} halvings"
                _book(result, linear, stats)
                raise SolveError(where, f"{exc}; gave up after {MAX_CUTS} halvings of the "
                                 f"load increment{_missing_bending(problem)}") from exc
            increment /= 2.0
            continue
        if stability is not None and not stability.stable(x_new):
            # an equilibrium of the in-plane model, but not the plate's: no smaller increment
            # helps, so stop here, the finished (stable) steps kept
            loads = "; ".join(f"load.{i}: {load_value(problem, i, target)}"
                              for i in range(len(problem.scene.loads)))
            where = f"load step {step_no + 1} (load factor {target:.6g}" + \
                (f"; {loads})" if loads else ")")
            why = buckling_message(f"load step {step_no} (load factor {factor:.6g}) was the "
                                   "last stable one" if step_no else "the unloaded plate "
                                   "(load factor 0) was the last stable state")
            result.message = f"{where}: {why}"
            _book(result, linear, stats)
            raise SolveError(where, why)
        step_no += 1
        cuts_in_row = 0
        factor = target
        x, lam = x_new, lam_new
        step = StaticStep(factor, x.copy(), lam.copy(), its)
        result.steps.append(step)
        if on_step is not None:
            on_step(step)
        increment = min(1.0 / steps, increment * 2.0)  # recover after a cut
    result.converged = True
    _book(result, linear, stats)
    return result
