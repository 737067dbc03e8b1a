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

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .checks import (
    OutOfPlaneStability,
    buckling_message,
    inverted_element,
    load_value,
    rigid_body_modes,
)
from .errors import SolveError
from .kernels import KernelError
from .linear import Factorization, LinearSolver, SingularMatrix  # noqa: F401 (re-exported)
from .problem import Problem
from .scene import StaticSettings

MAX_CUTS = 12  # halvings of the load increment before giving up
CONTRACTION_LIMIT = 0.25  # modified Newton refactorizes when the residual falls slower
# a Newton step may raise the scaled residual this much (measured: the first step of an
# h/L = 1e-4 plate raises it ~3e4 and converges); NaN, kernel errors and inverted
# elements are what the line search and the inversion check are for
RESIDUAL_GROWTH_LIMIT = 1e8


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
    converged: bool = False
    message: str = ""
    assembly_seconds: float = 0.0
    solve_seconds: float = 0.0
    linear_backends: dict[str, int] = field(default_factory=dict)  # factorizations by backend


def _increment_ok(problem: Problem, dx: np.ndarray, x: np.ndarray, tol: float) -> bool:
    """The free unknowns' increments converged per field (``Problem.increment_converged``);
    the multiplier part of ``dx`` is judged through the residual of the joints' rows."""
    return problem.increment_converged(dx[:problem.free.size], x, tol)


def newton(problem: Problem, x: np.ndarray, lam: np.ndarray, scales: dict[int, float],
           settings: StaticSettings, result: StaticResult,
           linear: LinearSolver) -> tuple[np.ndarray, np.ndarray, int]:
    """Newton with a backtracking line search on ‖R‖; raises _NewtonFailed.

    ``settings.newton == "modified"`` keeps the factorization (``linear.last``, also from
    the previous load step) while the scaled residual falls by CONTRACTION_LIMIT per
    iteration, and then needs only force evaluations; "full" refactorizes every iteration.
    """
    x = problem.prescribed(x.copy(), scales)
    lam = lam.copy()
    n_free = problem.free.size
    modified = settings.newton == "modified"
    factorization = linear.last if modified else None
    r: np.ndarray | None = None  # the residual at x, when the line search already has it
    norm0 = None
    for it in range(1, settings.max_iterations + 1):
        start = time.perf_counter()
        try:
            if factorization is None or r is None:
                r, jac = problem.residual_and_jacobian(x, lam, scales,
                                                       want_k=factorization is None)
        except KernelError as exc:
            raise _NewtonFailed(str(exc)) from exc
        result.assembly_seconds += time.perf_counter() - start
        if not np.all(np.isfinite(r)):
            raise _NewtonFailed("non-finite residual")
        try:
            if factorization is None:
                factorization = linear.factorize(jac, problem.ordering)
            solve_start = time.perf_counter()
            dx = factorization.solve(-r)
            linear.seconds += time.perf_counter() - solve_start
        except SingularMatrix as exc:
            raise _NewtonFailed(f"singular Newton matrix (rigid-body motion or a mechanism): "
                                f"{exc}") from exc
        # merit: the residual in the scaled unknowns (√energy per unknown), so the
        # mechanical (N) and electric (C) rows are comparable
        weight = factorization.scale
        norm = np.linalg.norm(weight * r)
        norm0 = norm if norm0 is None else norm0
        alpha = 1.0
        # backtracking: accept unless the residual explodes. A Newton step may raise the
        # residual for a while (a stiff membrane turns a tiny misplacement into a large
        # force, e.g. after a large rotation increment) and still converge; halving such a
        # step only slows it down (measured on the roll-up: 17 iterations a load step).
        for _ in range(8):
            x_try = x.copy()
            x_try[problem.free] += alpha * dx[:n_free]
            lam_try = lam + alpha * dx[n_free:]
            try:
                r_try, _ = problem.residual_and_jacobian(x_try, lam_try, scales, want_k=False)
                ok = bool(np.all(np.isfinite(r_try))) and \
                    np.linalg.norm(weight * r_try) <= RESIDUAL_GROWTH_LIMIT * norm + 1e-300
            except KernelError:
                ok = False
            if ok or alpha < 1e-2:
                break
            alpha *= 0.5
        if not ok:
            raise _NewtonFailed("the line search found no acceptable step")
        x, lam, r = x_try, lam_try, r_try
        result.newton_iterations += 1
        norm_new = np.linalg.norm(weight * r_try)
        if alpha == 1.0 and _increment_ok(problem, dx, x, settings.tolerance):
            return x, lam, it
        # or the scaled residual fell by the tolerance from the step's start (the potential
        # increments of a weakly driven field can sit at round-off above tol·|φ|)
        if alpha == 1.0 and it >= 2 and norm_new <= settings.tolerance * norm0:
            return x, lam, it
        if not modified or alpha < 1.0 or norm_new > CONTRACTION_LIMIT * norm:
            factorization = None  # a fresh Jacobian next iteration
    raise _NewtonFailed(f"no convergence in {settings.max_iterations} iterations "
                        f"(residual {norm:.3e}, started at {norm0:.3e})")


class _NewtonFailed(Exception):
    pass


def _missing_bending(problem: Problem) -> str:
    """Why a failed solve may have failed: out-of-plane loads on a plate without bending."""
    from .effects import _out_of_plane_reasons

    reasons = _out_of_plane_reasons(problem.scene)
    if "bending" in problem.plan.effects or not reasons:
        return ""
    return (f"; the effect 'bending' is left out of effects = [...] but {reasons[0]}: a flat "
            "plate without bending has no stiffness against it (add 'bending' to effects)")


def solve_static(problem: Problem, settings: StaticSettings | None = None,
                 on_step: Callable[[StaticStep], None] | None = None) -> StaticResult:
    """Load-stepped Newton; every converged step is passed to ``on_step`` as it finishes."""
    settings = settings or problem.scene.static
    steps = max([settings.steps] + [load.steps or 1 for load in problem.scene.loads])
    free_motions = rigid_body_modes(problem)
    if free_motions:
        raise SolveError("static set-up (reference state)", "the plate has rigid-body motion: "
                         f"{', '.join(free_motions)} not held by any bc or joint (the Newton "
                         'matrix is singular); add a [[bc]] (e.g. fix = "clamp" on an edge, '
                         "or pins) or a [[joint]]")
    result = StaticResult()
    linear = LinearSolver()
    # the in-plane model checks every converged load step for out-of-plane stability
    stability = OutOfPlaneStability(problem) if problem.plan.in_plane else None
    x = problem.reference_state()
    lam = np.zeros(problem.n_mult)
    factor, increment, cuts_in_row = 0.0, 1.0 / steps, 0
    step_no = 0
    while factor < 1.0 - 1e-12:
        target = min(1.0, factor + increment)
        scales = problem.load_scales(target)
        try:
            x_new, lam_new, its = newton(problem, x, lam, scales, settings, result, linear)
            # a converged but collapsed or folded plate is not a result: cut the increment
            # (a real fold is then caught with a smaller step), and name the element if not
            inverted = inverted_element(problem, x_new, x)
            if inverted is not None:
                raise _NewtonFailed(inverted)
        except _NewtonFailed as exc:
            result.cuts += 1
            cuts_in_row += 1
            if cuts_in_row > MAX_CUTS:
                loads = "; ".join(f"load.{i}: {load_value(problem, i, target)}"
                                  for i in range(len(problem.scene.loads)))
                where = f"load step {step_no + 1} (load factor {target:.6g}" + \
                    (f"; {loads})" if loads else ")")
                result.message = f"{where}: {exc}; gave up after {MAX_CUTS} halvings"
                result.solve_seconds, result.linear_backends = linear.seconds, linear.backend_counts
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
            result.solve_seconds, result.linear_backends = linear.seconds, linear.backend_counts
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
    result.solve_seconds, result.linear_backends = linear.seconds, linear.backend_counts
    return result
