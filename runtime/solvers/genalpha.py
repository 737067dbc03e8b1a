"""Generalized-α time integration of the coupled system (FORMULATION §7, Arnold & Brüls 2007).

Problem form: ``M v̇ + f(q, φ, t) + Φ_qᵀ λ = 0``, Gauss's law ``g(q, φ, t) = 0`` and the
joints ``Φ(q) = 0``, all enforced at ``t_{n+1}``. The mechanical free unknowns carry the
Newmark/α relations; electric unknowns and multipliers are algebraic. The Newton matrix is
scaled after Bottasso, Dopico & Trainelli (2008): the mechanical rows are divided by β' and
the multipliers are solved for as ``Δλ̃ = Δλ/β'``, so that as ``h → 0`` the matrix tends to
``[M 0 Φ_qᵀ; G_q G_φ 0; Φ_q 0 0]`` and stays regular. Convergence is judged in physical
units. A failed step is cut (halved, locally) and the integration recovers to the nominal
grid; after ``MAX_CUTS`` halvings a :class:`SolveError` names the time and the reason.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sps

from ..errors import SolveError
from ..fem.assembly import ELASTIC_EFFECTS, Problem
from ..fem.kernels import KernelError
from ..la.linear import one_blas_thread, same_array
from ..scene.schema import NEWTON_VARIANTS, DynamicSettings
from .checkpoint import Checkpoint
from .checks import EnergyAudit, OutOfPlaneStability, buckling_message, dynamic_state_problem, gauss_normals
from .newton import (
    FRESH_ITERATIONS,
    MAX_CUTS,
    MONOTONICITY_WINDOW,
    KeptIterations,
    NewtonCosts,
    NewtonFailed,
    NewtonOptions,
    NewtonStats,
    Reuse,
    newton,
)
from .static import LinearSolver, SingularMatrix

log = logging.getLogger("piezoancf.newton")

__all__ = ["DynamicResult", "DynamicStep", "alpha_parameters", "beta_prime", "iteration_matrix",
           "mass_matrix", "solve_dynamic"]

MAX_ITERATIONS = 20
FRESH_STEPS_AFTER_STALL = 20  # steps that start with a fresh factorization after a stall
PROGRESS_MIN_STEPS = 200


# ---------------------------------------------------------------------- parameters
def alpha_parameters(rho_inf: float) -> tuple[float, float, float, float]:
    """(α_m, α_f, γ, β) for spectral radius at infinity ρ∞ ∈ [0, 1] (§7, Arnold–Brüls)."""
    if not 0.0 <= rho_inf <= 1.0:
        raise ValueError(f"rho_inf = {rho_inf} is not in [0, 1]")
    alpha_m = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0)
    alpha_f = rho_inf / (rho_inf + 1.0)
    gamma = 0.5 - alpha_m + alpha_f
    beta = 0.25 * (gamma + 0.5) ** 2
    return alpha_m, alpha_f, gamma, beta


def beta_prime(rho_inf: float, h: float) -> float:
    alpha_m, alpha_f, _, beta = alpha_parameters(rho_inf)
    return (1.0 - alpha_m) / (h * h * beta * (1.0 - alpha_f))


def rayleigh_damping(problem: Problem) -> sps.csr_matrix | None:
    """The scene's Rayleigh damping C = α M + β K0 on the Newton unknowns (FORMULATION §15:
    K0 the mechanical tangent at the reference with the potentials grounded, so C is one
    constant matrix), or None without [damping]."""
    settings = problem.scene.damping
    if settings is None or (settings.alpha == 0.0 and settings.beta == 0.0):
        return None
    from .harmonic import reference_stiffness
    from .linearised import linearise

    lin = linearise(problem, "reference")
    c = settings.alpha * lin.mass
    if settings.beta:
        c = c + settings.beta * reference_stiffness(problem, lin)
    c = sps.csr_matrix(c)
    c.sort_indices()
    return c


def mass_matrix(problem: Problem) -> sps.csr_matrix:
    """The global mass matrix over the full state vector (zero rows for electric dofs)."""
    if problem.mass_full is None:
        raise SolveError("dynamic set-up", "the scene has no inertia (a dynamic analysis "
                         "needs the material density and the inertia effect)")
    dofs = problem.mech_dofs
    ne, nm = dofs.shape
    rows = np.broadcast_to(dofs[:, :, None], (ne, nm, nm)).ravel()
    cols = np.broadcast_to(dofs[:, None, :], (ne, nm, nm)).ravel()
    data = np.broadcast_to(problem.mass_full, (ne, nm, nm)).ravel()
    n = problem.n_full
    return sps.csr_matrix((data, (rows, cols)), shape=(n, n))


def _scaling(problem: Problem, bp: float) -> tuple[np.ndarray, np.ndarray]:
    """Row and column scalings of the Bottasso–Dopico–Trainelli scaled Newton matrix, in
    their symmetric form: mechanical rows and columns by 1/sqrt(β'), multiplier rows and
    columns by sqrt(β'). That is D_r J D_c (mechanical rows by 1/β', unknowns Δλ/β') up to
    the diagonal similarity (D_r/D_c)^(-1/2), so the same condition as h → 0 (the
    mechanical block tends to M, the coupling to 0), and it keeps the coupled matrix
    symmetric, so the symmetric factorizations (PARDISO) take it; the one-sided form had
    to go to SuperLU (paper-4.4 at 12×12, 100 steps: 2.0 s against 5.3 s with modified
    Newton, 3.1 against 16.9 s with full Newton, the same states to the Newton tolerance)."""
    n_free = problem.free.size
    scale = np.ones(problem.n_unknowns)
    scale[:n_free][~problem.free_is_electric] = 1.0 / np.sqrt(bp)
    scale[n_free:] = np.sqrt(bp)
    return scale, scale


def iteration_matrix(problem: Problem, x: np.ndarray, lam: np.ndarray,
                     scales: dict[int, float], bp: float, scaled: bool = True) -> sps.csr_matrix:
    """The Newton matrix ``[Mβ' + K_t, K_qφ, Φ_qᵀ; G_q, G_φ, 0; Φ_q, 0, 0]`` at (x, λ).

    With ``scaled`` it is S J S as the integrator solves it (``_scaling``: mechanical rows
    and columns by 1/sqrt(β'), multiplier rows and columns by sqrt(β')).
    """
    _, jac = problem.residual_and_jacobian(x, lam, scales, extra_k=bp * problem.mass_full)
    if not scaled:
        return jac
    row, col = _scaling(problem, bp)
    return (sps.diags(row) @ jac @ sps.diags(col)).tocsr()


# ---------------------------------------------------------------------- results
@dataclass
class DynamicStep:
    """One finished step of the nominal grid (passed to ``on_step``)."""

    index: int
    t: float
    x: np.ndarray
    v: np.ndarray
    lam: np.ndarray
    iterations: int  # Newton iterations of the step (all its sub-steps)
    substeps: int  # 1 unless the step was cut
    vdot: np.ndarray | None = None  # v̇ and the acceleration-like a (checkpoints)
    a: np.ndarray | None = None


@dataclass
class DynamicResult:
    t: list[float] = field(default_factory=list)
    x: list[np.ndarray] = field(default_factory=list)
    v: list[np.ndarray] = field(default_factory=list)
    lam: list[np.ndarray] = field(default_factory=list)
    probes: list[dict[str, dict[str, float]]] = field(default_factory=list)
    energy: dict[str, list[float]] = field(default_factory=dict)
    steps: int = 0
    newton_iterations: int = 0
    max_iterations: int = 0  # the most Newton iterations any (sub-)step took
    step_iterations: list[int] = field(default_factory=list)  # per nominal step
    cuts: int = 0
    backtracks: int = 0  # line-search halvings of Newton steps
    full_newton_retries: int = 0  # modified-Newton steps that were redone with full Newton
    converged: bool = False
    message: str = ""
    wall_seconds: float = 0.0
    assembly_seconds: float = 0.0
    solve_seconds: float = 0.0
    linear_backends: dict[str, int] = field(default_factory=dict)  # factorizations by backend
    newton_costs: NewtonCosts | None = None  # the costs modified Newton decided by
    rho_inf: float = 1.0
    dt: float = 0.0


class _NewtonFailed(NewtonFailed):
    """The dynamic solver's failures (kept as a name for its callers and tests)."""


class CircuitStep:
    """The circuit's part of the dynamic equations (``fem/circuits.py``).

    Each resistor's charge s (passed from a to b) obeys ``ṡ = v/R``, first order. It is
    advanced by the generalized-α velocity update with the mechanical parameters, equations
    at t_{n+1}: ``(1 − α_m) a_{n+1} + α_m a_n = (1 − α_f) ṡ_{n+1} + α_f ṡ_n`` and
    ``s_{n+1} = s_n + h (1 − γ) a_n + h γ a_{n+1}`` (the relation v_{n+1} has with v̇ in §7).
    That is second order by the same condition ``γ = ½ − α_m + α_f``; for ``ρ∞ = 1`` it is the
    trapezoidal rule (whose balance books ``h v̄²/R`` exactly), and in the stiff limit
    ``R C ≪ h`` its roots are ``−ρ∞`` and ``1 − 1/γ``, so it damps as the mechanical step does.
    With ṡ_{n+1} = v_{n+1}/R, s_{n+1} is affine in the potentials, ``base + k v_{n+1}/R`` with
    ``k = h γ (1 − α_f)/(1 − α_m)``, and is eliminated: the conductors' rows get
    ``−A_Rᵀ s + Q(0)`` and the Newton matrix ``−k A_Rᵀ A_R/R``, no new unknowns.

    The state is one flat array: s, ṡ, a (per resistor) and the initial charges Q(0) of the
    free unknowns the branches reach (``Problem.circuit_dofs``: the conductors they touch
    or, for one a source holds against another, the one it follows; their potentials at
    t = 0 are given, not solved)."""

    def __init__(self, problem: Problem, alpha_m: float, alpha_f: float, gamma: float) -> None:
        net = problem.network
        assert net is not None
        self.p, self.net = problem, net
        self.alpha_m, self.alpha_f, self.gamma = alpha_m, alpha_f, gamma
        self.n_r = net.resistors.size
        self.dofs = problem.circuit_dofs  # full coordinates
        self.laplacian = problem.to_unknowns(net.resistor_laplacian) if self.n_r else None

    def unpack(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n = self.n_r
        return c[:n], c[n:2 * n], c[2 * n:3 * n], c[3 * n:]

    def start(self, x: np.ndarray, full_force: np.ndarray) -> np.ndarray:
        """s = 0, ṡ = a = v/R, and Q(0) = −∂Π/∂P at the given initial potentials (the row
        of Tᵀ R: a conductor with those that sources hold against it)."""
        sdot = self.net.resistor_currents(x)
        charge = -self.p.constraints.reduced_force(full_force, self.dofs)
        return np.concatenate([np.zeros(self.n_r), sdot, sdot, charge])

    def predict(self, c: np.ndarray, h: float) -> tuple[np.ndarray, float, np.ndarray]:
        """(base, k, a*): s_{n+1} = base + k ṡ_{n+1}, a_{n+1} = a* + (1−α_f)/(1−α_m) ṡ_{n+1}."""
        s, sdot, a, _ = self.unpack(c)
        am, af, g = self.alpha_m, self.alpha_f, self.gamma
        a_pred = (af * sdot - am * a) / (1.0 - am)
        base = s + h * (1.0 - g) * a + h * g * a_pred
        return base, h * g * (1.0 - af) / (1.0 - am), a_pred

    def force(self, x: np.ndarray, c: np.ndarray, base: np.ndarray, k: float) -> np.ndarray:
        """The circuit's terms of the conductors' rows over the full coordinates (onto the
        Newton unknowns by ``Problem.reduce``)."""
        out = np.zeros(self.p.n_full)
        out[self.dofs] = self.unpack(c)[3]
        if self.n_r:
            out += self.net.resistor_charge_force(base + k * self.net.resistor_currents(x))
        return out

    def finish(self, x: np.ndarray, c: np.ndarray, base: np.ndarray, k: float,
               a_pred: np.ndarray) -> np.ndarray:
        sdot = self.net.resistor_currents(x)
        factor = (1.0 - self.alpha_f) / (1.0 - self.alpha_m)
        return np.concatenate([base + k * sdot, sdot, a_pred + factor * sdot,
                               self.unpack(c)[3]])


# ---------------------------------------------------------------------- integrator
class _Step:
    """One generalized-α step's equations at t_{n+1} as a Newton system, in the
    Bottasso–Dopico–Trainelli scaled form (``_scaling``): the unknowns are the free
    coordinates and the multipliers; the differential ones (inertia) move v and v̇ with
    them by the Newmark relations, the algebraic ones (potentials, multipliers) alone."""

    def __init__(self, integ: _Integrator, x: np.ndarray, v: np.ndarray, lam: np.ndarray,
                 scales: dict[int, float], bp: float, gp: float,
                 circuit: tuple[np.ndarray, np.ndarray, float] | None = None) -> None:
        """``circuit``: (the circuit state at t_n, base, k) of ``CircuitStep.predict``."""
        p = integ.p
        self.integ, self.p, self.scales, self.bp, self.gp = integ, p, scales, bp, gp
        self.circuit = circuit
        self.affine_b: np.ndarray | None = None  # the C loop's constant terms (affine_terms)
        self.ordering = p.ordering
        self.row, self.col = integ.scaling(bp)
        self.extra_k = bp * p.mass_full
        self.extra_jac = integ.step_jacobian_terms(gp, None if circuit is None else circuit[2])
        self.x, self.v, self.lam = x, v, lam
        self.vdot = np.zeros(p.n_full)
        self._accepted = (x, v, self.vdot, lam)
        self._units: np.ndarray | None = None  # the fields' units at the iterate, once known
        self._mover = integ.fast_move
        #: modified Newton's iterations with a kept factorization in one call into the C
        #: helpers (``_Integrator._make_fast_kept``; None: Newton's own loop)
        self.kept_iterations = None if integ.fast_kept is None else \
            functools.partial(integ.fast_kept, self)

    def evaluate(self, want_jacobian: bool):
        r, jac = self.p.residual_and_jacobian(self.x, self.lam, self.scales,
                                              want_k=want_jacobian, extra_k=self.extra_k,
                                              inertia=self.vdot)
        damping = self.integ.damping
        if damping is not None:  # C v
            r = r + damping @ self.integ.unknowns(self.v)
        circuit = self.integ.circuit
        if circuit is not None and self.circuit is not None:  # resistors, initial charges
            c, base, k = self.circuit
            r = r + self.p.reduce(circuit.force(self.x, c, base, k))
        if jac is not None and self.extra_jac is not None:
            jac = (jac + self.extra_jac).tocsr()
            jac.sort_indices()
        if jac is not None and self.integ.scaled:  # in place: S J S on the CSR data
            jac.data *= self.integ.entry_scaling(jac, self.bp, self.row, self.col)
        return self.row * r, jac

    def move(self, y: np.ndarray, alpha: float) -> None:
        self._move(y, alpha, -1.0)

    def move_and_test(self, y: np.ndarray, tol: float) -> bool | None:
        """``move(y, 1)`` and, with the C helper, Newton's stopping test there: every |y_i|
        within ``tol`` of its field's unit at the new iterate (None without it: Newton
        tests)."""
        return self._move(y, 1.0, tol)

    def _move(self, y: np.ndarray, alpha: float, tol: float) -> bool | None:
        """The move; with the C helper (``pz_newmark_move``) also the units at the new
        iterate and the stopping test at ``tol`` (returned), else None."""
        x0, v0, vdot0, lam0 = self._accepted
        if self._mover is not None:
            self.x, self.v, self.vdot, self.lam, self._units, below = self._mover(
                self, y, alpha, tol)
            return below
        self._units = None
        d = alpha * (self.col * y)
        self.x = self.p.constraints.expand(x0, d)
        dq = d[self.integ.differential_index]
        mf = self.integ.differential
        self.v, self.vdot = v0.copy(), vdot0.copy()
        self.v[mf] += self.gp * dq
        self.vdot[mf] += self.bp * dq
        self.lam = lam0 + d[self.p.free.size:]

    def accept(self) -> None:
        self._accepted = (self.x, self.v, self.vdot, self.lam)

    def increment_scales(self) -> np.ndarray:
        if self._units is None:
            self._units = self.p.increment_scales(self.x, self.lam) / self.col
        return self._units


class _Integrator:
    def __init__(self, problem: Problem, rho_inf: float, tol: float, max_iterations: int,
                 result: DynamicResult, scaled: bool = True, newton: str = "modified",
                 costs: NewtonCosts | None = None) -> None:
        if newton not in NEWTON_VARIANTS:
            raise ValueError(f"newton: {newton!r}; allowed: {', '.join(NEWTON_VARIANTS)}")
        self.newton = newton
        #: the factorization modified Newton carries between steps, and the measured costs
        #: its rule weighs (measured in the first step unless given: a resumed run's are the
        #: interrupted run's, so it decides the same)
        self.reuse = Reuse(costs)
        self._entry_scaling: tuple[float, np.ndarray, np.ndarray] | None = None
        self._scalings: tuple[float, np.ndarray, np.ndarray] | None = None  # scaling()
        self._step_terms: tuple[tuple, sps.csr_matrix | None] | None = None
        self._affine: tuple[float | None, sps.csr_matrix] | None = None  # affine_terms()
        self._charge_matrix: np.ndarray | None = None  # _charge_terms()
        self.fresh_steps_left = 0  # steps that start with a fresh factorization
        self.kept_h: float | None = None
        self.p = problem
        self.rho_inf = rho_inf
        self.alpha_m, self.alpha_f, self.gamma, self.beta = alpha_parameters(rho_inf)
        self.tol = tol
        self.max_iterations = max_iterations
        self.result = result
        self.scaled = scaled
        self.linear = LinearSolver()
        self.stats = NewtonStats()
        self.M = mass_matrix(problem)
        p = problem
        # the split of the unknowns, from the fields' time order (the generated catalog):
        # differential (inertia, Newmark relations) and algebraic (Gauss's law, joints)
        order = p.free_time_order
        if np.any(order == 1):  # pragma: no cover - no field of order 1 in the catalog yet
            raise SolveError("dynamic set-up", "first-order unknowns are not integrated yet")
        self.differential_local = order == 2
        self.differential_index = np.flatnonzero(self.differential_local)
        self.differential = p.free[self.differential_local]  # full indices
        #: Rayleigh damping C = α M + β K0 over the Newton unknowns (None without it)
        self.damping = rayleigh_damping(problem)
        self.algebraic = p.free[~self.differential_local]
        #: resistors and capacitors (None without them)
        self.circuit = (CircuitStep(p, self.alpha_m, self.alpha_f, self.gamma)
                        if p.network is not None else None)
        #: a step's move, and the kept factorization's iterations, in one call into the C
        #: helpers each (None where they do not apply)
        self.fast_move = self._make_fast_move()
        self.fast_kept = self._make_fast_kept()

    def _make_fast_move(self) -> Callable[..., tuple] | None:
        """A step's move to a new iterate as one call into the C helpers
        (``pz_newmark_move``: x, v, v̇ and λ by the Newmark relations, the tied coordinates
        from their masters, the fields' units there and the stopping test), for a problem
        whose ties have no offsets (a source held against another conductor moves its tied
        coordinates by the source's value); None otherwise. ``move.plan_for(step)`` is the
        step's C plan, made once per step size."""
        from ..fem.kernels import c_helpers

        p, helpers = self.p, c_helpers()
        c = p.constraints
        if helpers is None or c.offset_keys:
            return None
        ties = c._tie_matrix.tocsr() if c.has_ties else None
        if ties is not None and np.isin(ties.indices, c.dependent).any():
            return None  # a tie on a tied coordinate: the C move sets each from x once
        ffi, lib = helpers
        p.increment_scales(p.reference_state(), np.zeros(p.n_mult))  # its base units, once
        fixed = {"free": p.free.astype(np.int32),
                 "differential": self.differential_local.astype(np.uint8),
                 "base": np.ascontiguousarray(p._increment_scale, dtype=np.float64),
                 "elec": p._free_electric.astype(np.int32)}
        if ties is not None:
            fixed |= {"dep": c.dependent.astype(np.int32),
                      "dep_ptr": ties.indptr.astype(np.int32),
                      "dep_idx": ties.indices.astype(np.int32),
                      "dep_val": np.ascontiguousarray(ties.data, dtype=np.float64)}
        ptr = {k: ffi.from_buffer({"int32": "int[]", "uint8": "unsigned char[]"}.get(
            str(a.dtype), "double[]"), a) for k, a in fixed.items()}
        n_free, n_mult, n_full, n_elec = p.free.size, p.n_mult, p.n_full, fixed["elec"].size
        phi_floor = p.potential_per_strain if n_elec else 0.0
        force_scale = p.force_scale if n_mult else 0.0
        call, double = lib.pz_newmark_move, ffi.from_buffer
        plans: dict[float, tuple] = {}  # (col, its C copy, plan, row) by β' (a step size)

        def plan_for(step: _Step) -> tuple:
            kept = plans.get(step.bp)
            if kept is None or kept[0] is not step.col:
                if len(plans) >= 8:  # a run's step sizes: the nominal one and a few cuts
                    plans.clear()
                col = np.ascontiguousarray(step.col, dtype=np.float64)
                mp = ffi.new("pz_move_plan *", {
                    "n_free": n_free, "n_mult": n_mult, "free": ptr["free"],
                    "col": double("double[]", col), "differential": ptr["differential"],
                    "gp": step.gp, "bp": step.bp, "n_full": n_full, "base": ptr["base"],
                    "n_elec": n_elec, "elec": ptr["elec"], "phi_floor": phi_floor,
                    "force_scale": force_scale,
                    "n_dep": c.dependent.size if ties is not None else 0,
                    **{k: ptr.get(k, ffi.NULL) for k in ("dep", "dep_ptr", "dep_idx", "dep_val")}})
                kept = plans[step.bp] = (step.col, col, mp,
                                         np.ascontiguousarray(step.row, dtype=np.float64))
            return kept

        def move(step: _Step, y: np.ndarray, alpha: float, tol: float) -> tuple:
            x0, v0, vdot0, lam0 = step._accepted
            x, v, vdot = np.empty(n_full), np.empty(n_full), np.empty(n_full)
            lam, units = np.empty(n_mult), np.empty(n_free + n_mult)
            below = call(plan_for(step)[2],
                         double("double[]", np.ascontiguousarray(y, dtype=np.float64)),
                         alpha, double("double[]", x0), double("double[]", v0),
                         double("double[]", vdot0), double("double[]", lam0),
                         double("double[]", x), double("double[]", v),
                         double("double[]", vdot), double("double[]", lam),
                         double("double[]", units), tol)
            return x, v, vdot, lam, units, bool(below)

        move.fixed = fixed  # type: ignore[attr-defined]  # kept alive with the pointers
        move.plan_for = plan_for  # type: ignore[attr-defined]
        return move

    def _make_fast_kept(self) -> Callable[..., bool | None] | None:
        """Modified Newton's iterations with a kept factorization as one call into the C
        helpers (``pz_kept_iterations``: the move, the stopping test, the refresh rule, the
        residual, the solve and the line search's test, as ``newton`` does them), for a step
        whose residual and move are the C helpers' (``Problem._fast_residual``,
        ``fast_move``), with the damping and the resistors as the step's affine terms
        (``affine_terms``); None otherwise. The call runs from ``newton``'s loop variables
        (a ``KeptIterations``, updated) and returns whether the step converged, or None when
        it cannot take the factorization (no C solve) or the Problem's residual (the
        general route)."""
        from ..fem.kernels import c_helpers

        p, helpers, move = self.p, c_helpers(), self.fast_move
        residual: Any = p._fast_residual  # with its plan, load and kernel attached
        if helpers is None or move is None or residual is None:
            return None
        ffi, lib = helpers
        n_free, n_mult, n_full = p.free.size, p.n_mult, p.n_full
        call, double = lib.pz_kept_iterations, ffi.from_buffer
        n = n_free + n_mult
        # the residual's plan, copied: its load and the step's terms are this loop's own
        rp = ffi.new("pz_residual_plan *")
        ffi.memmove(rp, residual.plan, ffi.sizeof("pz_residual_plan"))
        # the trial iterate and the work vectors, the C loop's alone (never handed out)
        work = {"x": np.empty(n_full), "v": np.empty(n_full), "vdot": np.empty(n_full),
                "lam": np.empty(n_mult), "d_next": np.empty(n), "trial_units": np.empty(n),
                "r": np.empty(n), "rhs": np.empty(n)}
        state = ffi.new("pz_kept_state *", {k: double("double[]", a) for k, a in work.items()})
        state.window, state.fresh_iterations = MONOTONICITY_WINDOW, FRESH_ITERATIONS
        terms: list = [None, None]  # the last affine terms and their C arrays

        def set_terms(step: _Step) -> None:
            matrix, b = self.affine_terms(step)
            if matrix is None:
                rp.ext_ptr = rp.ext_idx = rp.ext_val = rp.ext_b = ffi.NULL
                return
            if terms[0] is not matrix:
                arrays = (matrix.indptr.astype(np.int32), matrix.indices.astype(np.int32),
                          np.ascontiguousarray(matrix.data, dtype=np.float64))
                terms[:] = [matrix, arrays]
            indptr, indices, data = terms[1]
            rp.ext_ptr, rp.ext_idx = double("int[]", indptr), double("int[]", indices)
            rp.ext_val = double("double[]", data)
            rp.ext_b = ffi.NULL if b is None else double("double[]", b)

        def kept(step: _Step, factorization, loop: KeptIterations, tol: float,
                 costs: NewtonCosts | None, max_iterations: int, dry: bool = False
                 ) -> bool | None:
            plan = getattr(getattr(factorization, "_c_solve", None), "plan", None)
            if plan is None or not factorization.checked or p._fast_residual is not residual:
                return None
            load = residual.load_at(step.scales)
            rp.load = ffi.NULL if load is None else double("double[]", load)
            set_terms(step)
            _, _, mp, row = move.plan_for(step)
            accepted = [np.array(a, dtype=np.float64) for a in step._accepted]  # copies
            for k, a in zip(("x0", "v0", "vdot0", "lam0"), accepted, strict=True):
                setattr(state, k, double("double[]", a))
            d = np.zeros(n) if loop.d is None else np.array(loop.d, dtype=np.float64)
            units = np.empty(n) if loop.units is None else \
                np.array(loop.units, dtype=np.float64)
            sizes = np.empty(len(loop.sizes) + max_iterations + 1)
            sizes[:len(loop.sizes)] = loop.sizes
            full = np.empty(n_full)
            state.d, state.units, state.sizes = (double("double[]", d), double("double[]", units),
                                                 double("double[]", sizes))
            state.full, state.row = double("double[]", full), double("double[]", row)
            state.n_sizes, state.tol = len(loop.sizes), tol
            state.ratio = costs.ratio if costs is not None else 0.0
            state.max_iterations, state.start, state.norm0 = max_iterations, loop.start, \
                loop.norm0
            state.it, state.used, state.q_prev = loop.it, loop.used, loop.q_prev
            state.size, state.size_known = (0.0 if loop.size is None else loop.size,
                                            loop.size is not None)
            state.norm, state.residual_seconds, state.solve_seconds = loop.norm, 0.0, 0.0
            state.residuals = 0
            status = call(rp, plan, mp, state)
            loop.committed, loop.residuals = state.committed, state.residuals
            loop.residual_seconds, loop.solve_seconds = (state.residual_seconds,
                                                         state.solve_seconds)
            if dry:
                return status != lib.PZ_KEPT_HANDBACK
            if state.residuals:
                p.kernel_seconds[residual.kernel_name] += state.residual_seconds
                residual.kernel.calls += state.residuals
                p._last_full_force = full
            if loop.start and not state.start:  # the start was made: its increment, units
                loop.start, loop.d, loop.units = False, d, units
                loop.norm0 = loop.norm = state.norm0
                step._units = units
            if state.committed:
                step.x, step.v, step.vdot, step.lam = accepted
                step._accepted = (accepted[0], accepted[1], accepted[2], accepted[3])
                step._units = units
                loop.d, loop.units, loop.used, loop.q_prev = d, units, state.used, state.q_prev
                loop.size = state.size if state.size_known else None
                loop.sizes.extend(sizes[len(loop.sizes):state.n_sizes].tolist())
                loop.norm = state.norm
            loop.it = state.it
            return status != lib.PZ_KEPT_HANDBACK

        kept.work = work  # type: ignore[attr-defined]  # kept alive with the pointers
        kept.plan = rp  # type: ignore[attr-defined]
        return kept

    def affine_terms(self, step: _Step) -> tuple[sps.csr_matrix | None, np.ndarray | None]:
        """A step's residual terms that are affine in the state, E [x; v] + b over the
        Newton unknowns, for the C loop (``_Step.evaluate`` adds the same ones its own way):
        Rayleigh damping C v and the resistors' charge Tᵀ(Q(0) − A_Rᵀ(base + k ṡ(x))), with
        ṡ = G A_R x (``CircuitStep``). E (n_unknowns × 2 n_full; columns past n_full are v's)
        is kept for the last (k) and b, the step's constant part (None: 0), for the step."""
        p, k = self.p, None if step.circuit is None else step.circuit[2]
        if self.damping is None and (self.circuit is None or step.circuit is None):
            return None, None
        if self._affine is None or self._affine[0] != k:
            n_u, n_full = p.n_unknowns, p.n_full
            blocks = sps.csr_matrix((n_u, 2 * n_full))
            if self.damping is not None:  # C on the free velocities
                c = self.damping[:, :p.free.size].tocoo()
                blocks = blocks + sps.csr_matrix(
                    (c.data, (c.row, n_full + p.free[c.col])), shape=(n_u, 2 * n_full))
            if k is not None and self.circuit is not None and self.circuit.n_r:
                lap = (p.constraints.full_reduction().T @ self.circuit.net.resistor_laplacian
                       ).tocoo()  # Tᵀ A_Rᵀ G A_R over the full coordinates
                blocks = blocks + sps.csr_matrix((-k * lap.data, (lap.row, lap.col)),
                                                 shape=(n_u, 2 * n_full))
            matrix = blocks.tocsr()
            matrix.sort_indices()
            self._affine = (k, matrix)
        b = None
        if self.circuit is not None and step.circuit is not None:
            if step.affine_b is None:
                c_n, base, _ = step.circuit
                step.affine_b = self._charge_terms() @ np.concatenate(
                    [self.circuit.unpack(c_n)[3], base])
            b = step.affine_b
        return self._affine[1], b

    def _charge_terms(self) -> np.ndarray:
        """The circuit force's constant part on the Newton unknowns as a matrix, b = B
        [Q(0); base] (``CircuitStep.force`` at x = 0, reduced): a column per conductor
        charge, then per resistor (made once; a few columns)."""
        if self._charge_matrix is None:
            p, circuit = self.p, self.circuit
            assert circuit is not None
            columns = []
            for dof in circuit.dofs:
                unit = np.zeros(p.n_full)
                unit[dof] = 1.0
                columns.append(p.reduce(unit))
            for j in range(circuit.n_r):
                columns.append(p.reduce(circuit.net.resistor_charge_force(
                    np.eye(circuit.n_r)[j])))
            self._charge_matrix = np.column_stack(columns) if columns else \
                np.zeros((p.n_unknowns, 0))
        return self._charge_matrix

    def step_jacobian_terms(self, gp: float, k: float | None) -> sps.csr_matrix | None:
        """The Newton matrix's terms that are constant over a step, added once per
        evaluation: ∂(C v)/∂q = γ' C through the Newmark relation and the resistors'
        −k Aᵀ A/R (``CircuitStep``); None without damping and resistors. Kept for the last
        (γ', k): every step of the nominal grid has the same (making them was a sixth of a
        step's time on harvester-bimorph)."""
        key = (gp, k)
        if self._step_terms is not None and self._step_terms[0] == key:
            return self._step_terms[1]
        extra = [gp * self.damping] if self.damping is not None else []
        if k is not None and self.circuit is not None and self.circuit.laplacian is not None:
            extra.append(-k * self.circuit.laplacian)
        terms = sum(extra[1:], extra[0]).tocsr() if extra else None
        self._step_terms = (key, terms)
        return terms

    def scaling(self, bp: float) -> tuple[np.ndarray, np.ndarray]:
        """The row and column scalings of a step with β' = ``bp`` (``_scaling``; ones when
        unscaled), kept for the last step size (every step of the nominal grid has it)."""
        kept = self._scalings
        if kept is None or kept[0] != bp:
            n = self.p.n_unknowns
            kept = self._scalings = (bp, *(_scaling(self.p, bp) if self.scaled else
                                           (np.ones(n), np.ones(n))))
        return kept[1], kept[2]

    def entry_scaling(self, jac: sps.csr_matrix, bp: float, row: np.ndarray,
                      col: np.ndarray) -> np.ndarray:
        """The factor of each CSR entry of ``jac`` in S J S (``_scaling`` at β' = ``bp``),
        kept while the step size and the pattern's index arrays stay (the Problem builds
        every Jacobian on the same ones; making it was a quarter of an assembly of K on
        paper-4.4)."""
        kept = self._entry_scaling
        if kept is None or kept[0] != bp or not same_array(jac.indices, kept[1]):
            factor = np.repeat(row, np.diff(jac.indptr)) * col[jac.indices]
            kept = self._entry_scaling = (bp, jac.indices, factor)
        return kept[2]

    def unknowns(self, full: np.ndarray) -> np.ndarray:
        """A full-length vector (a velocity) on the Newton unknowns, 0 on the multipliers."""
        return np.concatenate([full[self.p.free], np.zeros(self.p.n_mult)])

    def options(self, full: bool) -> NewtonOptions:
        return NewtonOptions(self.tol, self.max_iterations, "full" if full else "modified")

    def book(self) -> None:
        """The Newton counters into the result."""
        self.result.newton_iterations = self.stats.iterations
        self.result.assembly_seconds = self.stats.assembly_seconds
        self.result.backtracks = self.stats.backtracks
        self.result.newton_costs = self.reuse.costs

    def solve(self, jac, rhs):
        try:
            return self.linear.solve(jac, rhs)
        except SingularMatrix as exc:
            raise _NewtonFailed(f"singular Newton matrix: {exc}") from exc

    # -- consistent start (§7)
    def start(self, x, v, t0):
        """φ_0 from Gauss's law with q_0 held, then v̇_0 and λ_0 from
        ``[M Φ_qᵀ; Φ_q 0] [v̇_0; λ_0] = [−f; γ]`` with the constraints' acceleration term
        γ = −(Φ_q v)_q v − 2 Φ_qt v − Φ_tt (``Constraints.joint_acceleration``), after
        checking that v_0 satisfies the constraints' velocity equation."""
        p = self.p
        scales = p.load_scales(1.0, t0)
        x = p.prescribed(x.copy(), scales)
        lam = np.zeros(p.n_mult)
        alg_local = np.flatnonzero(~self.differential_local)
        if self.circuit is not None:  # a circuit's conductors start at their given potential
            alg_local = np.setdiff1d(alg_local, p.full_to_free[self.circuit.dofs])
        for _ in range(self.max_iterations if alg_local.size else 0):
            # Gauss's law for φ_0 (linear in φ: 1-2 iterations)
            r, jac = self._assemble(x, lam, scales)
            dphi = self.solve(jac[alg_local][:, alg_local].tocsr(), -r[alg_local])
            d = np.zeros(p.n_unknowns)
            d[alg_local] = dphi
            x = p.constraints.expand(x, d)
            self.stats.iterations += 1
            if p.increment_converged(d, x, self.tol):
                break
        else:
            if alg_local.size:
                raise _NewtonFailed("Gauss's law at t0 did not converge")
        v = v.copy()
        v[~np.isin(np.arange(p.n_full), self.differential)] = 0.0
        c = p.constraints
        violation = c.joint_velocity(v, t0)
        if violation.size and np.max(np.abs(violation)) > 1e-9 * max(np.max(np.abs(v)), 1.0):
            k = int(np.argmax(np.abs(violation)))
            raise _NewtonFailed(f"the initial velocity moves a joint's node (multiplier {k}: "
                                f"Φ_q v + Φ_t = {violation[k]:.3g} m/s); give the joint's "
                                "node zero velocity")
        r, _ = self._assemble(x, lam, scales, want_k=False)
        circuit = (self.circuit.start(x, p._last_full_force) if self.circuit is not None
                   else np.zeros(0))
        diff_local = np.flatnonzero(self.differential_local)
        nm = diff_local.size
        m_ff = self.M[self.differential][:, self.differential]
        if self.damping is not None:
            r = r + self.damping @ self.unknowns(v)
        f_m = r[diff_local]
        if nm == 0 and not p.n_mult:  # nothing moves (every coordinate held)
            mat, rhs = None, np.zeros(0)
        elif p.n_mult:
            phi_q = c.joint_jacobian()[:, self.differential]
            mat = sps.bmat([[m_ff, phi_q.T], [phi_q, None]], format="csr")
            rhs = np.concatenate([-f_m, c.joint_acceleration(x, v, t0)])
        else:
            mat, rhs = m_ff.tocsr(), -f_m
        sol = self.solve(mat, rhs) if mat is not None else rhs
        vdot = np.zeros(p.n_full)
        vdot[self.differential] = sol[:nm]
        lam = sol[nm:].copy()
        self.book()
        return x, v, vdot, vdot.copy(), lam, circuit

    def _assemble(self, x, lam, scales, want_k=True):
        start = time.perf_counter()
        try:
            r, jac = self.p.residual_and_jacobian(x, lam, scales, want_k=want_k)
        except KernelError as exc:
            raise _NewtonFailed(f"kernel error: {exc}") from exc
        finally:
            self.stats.assembly_seconds += time.perf_counter() - start
        if not np.all(np.isfinite(r)):
            raise _NewtonFailed("non-finite residual")
        return r, jac

    # -- one generalized-α step of size h from the state at t_n
    def step(self, state, t_new, h):
        """One step; with modified Newton, a step that fails is first retried with full
        Newton (a stale factorization can stall where fresh ones converge) before the
        caller cuts it."""
        if self.newton == "full":
            return self._step(state, t_new, h, full=True)
        if self.fresh_steps_left > 0:  # no factorization carried into these steps
            self.fresh_steps_left -= 1
            self.reuse.drop()
        try:
            return self._step(state, t_new, h, full=False)
        except NewtonFailed:
            # where a carried factorization stalled once it tends to stall again: start
            # the next steps with fresh ones (measured on 4.4: cheaper than full Newton)
            self.result.full_newton_retries += 1
            self.fresh_steps_left = FRESH_STEPS_AFTER_STALL
            return self._step(state, t_new, h, full=True)

    def _step(self, state, t_new, h, full: bool):
        x_n, v_n, vdot_n, a_n, lam_n, c_n = state
        p = self.p
        am, af, gamma, beta = self.alpha_m, self.alpha_f, self.gamma, self.beta
        mf = self.differential
        bp = (1.0 - am) / (h * h * beta * (1.0 - af))
        gp = gamma / (h * beta)
        # predictor: v̇ = 0, algebraic unknowns and multipliers at their last values (v̇ as
        # at t_n starts closer on smooth motion, but doubles the error of a ringing
        # membrane: on hard-pvdf-pendulum it made full Newton fail and cut a step)
        a = (af * vdot_n - am * a_n) / (1.0 - am)
        v = v_n.copy()
        x = x_n.copy()
        v[mf] = v_n[mf] + h * (1.0 - gamma) * a_n[mf] + h * gamma * a[mf]
        x[mf] = x_n[mf] + h * v_n[mf] + h * h * (0.5 - beta) * a_n[mf] + h * h * beta * a[mf]
        scales = p.load_scales(1.0, t_new)
        x = p.prescribed(x, scales)
        circuit = None
        if self.circuit is not None:
            c_base, c_k, c_a = self.circuit.predict(c_n, h)
            circuit = (c_n, c_base, c_k)
        system = _Step(self, x, v, lam_n.copy(), scales, bp, gp, circuit)
        # modified Newton: a factorization is kept, within the step and into the next ones
        # of the same size; it is dropped at every checkpoint, so a resumed run repeats the
        # original exactly
        same_h = self.kept_h is not None and abs(self.kept_h - h) <= 1e-9 * h
        if not same_h:
            self.reuse.drop()

        def trace(it: int, norm: float, alpha: float) -> None:
            log.debug("t = %.6g s iteration %d: scaled residual %.3e, step %.3g", t_new, it,
                      norm, alpha)

        try:
            outcome = newton(system, self.options(full), self.linear, self.stats, self.reuse,
                             trace if log.isEnabledFor(logging.DEBUG) else None)
        except NewtonFailed:
            self.reuse.drop()
            raise
        finally:
            self.book()
        x, v, vdot, lam = system.x, system.v, system.vdot, system.lam
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(lam))):
            raise _NewtonFailed("non-finite state")
        if not full:
            self.kept_h = h
        a_new = a + (1.0 - af) / (1.0 - am) * vdot
        c_new = c_n if self.circuit is None else self.circuit.finish(x, c_n, c_base, c_k, c_a)
        self.result.max_iterations = max(self.result.max_iterations, outcome.iterations)
        return (x, v, vdot, a_new, lam, c_new), outcome.iterations


def _energies(problem: Problem, parts: dict[str, float],
              dissipated: float | None = None) -> dict[str, float]:
    """The reported energies (FORMULATION §8) from the energy audit's parts of the state:
    kinetic, gravity (measured from the initial position), elastic (membrane + bending),
    electric stored energy (U_e = −H_d, and the capacitors' ½ C v²), their total, and with
    resistors or damping the energy they have taken out (``dissipated``, J)."""
    kinetic = parts["kinetic"]
    grav = 0.0
    for i in problem.load_vectors:
        if problem.scene.loads[i].kind == "gravity":
            grav += parts[f"load.{i}"]
    elastic = sum(parts.get(name, 0.0) for name in ELASTIC_EFFECTS)
    electric = -parts.get("dielectric", 0.0) - parts.get("capacitors", 0.0)
    total = kinetic + grav + elastic + electric
    out = {"kinetic": kinetic, "gravity": grav, "elastic": elastic, "electric": electric,
           "total": total}
    if dissipated is not None:
        out["dissipated"] = dissipated
    return out


def _set_potential(problem: Problem, x: np.ndarray, name: str, value: float) -> None:
    """Give global ``name`` the potential ``value`` at t = 0 in ``x``: itself, or the
    conductor it follows when a source holds it against another (P = P_root + V(0))."""
    root, offsets = problem.held_against.get(name, (name, ()))
    scales = problem.load_scales(1.0, 0.0)
    x[problem.dofs.global_dof(root)] = value - sum(c * scales[k] for k, c in offsets)


def solve_dynamic(problem: Problem, settings: DynamicSettings | None = None,
                  on_step: Callable[[DynamicStep], None] | None = None, progress: bool = True,
                  x0: np.ndarray | None = None, v0: np.ndarray | None = None,
                  tolerance: float | None = None, max_iterations: int = MAX_ITERATIONS,
                  scaled: bool = True, resume: Checkpoint | None = None,
                  on_checkpoint: Callable[[Checkpoint], None] | None = None,
                  checkpoint_every: int = 0, newton: str | None = None,
                  checks: bool = True) -> DynamicResult:
    """Integrate from t = 0 to ``settings.t_end`` with fixed step ``settings.dt``.

    ``newton`` (default: the scene's ``dynamic.newton``): "modified" (keeps a factorization,
    also into the next steps of the same size, or refreshes it, as the measured costs of an
    iteration and of a refresh say: ``newton.Reuse``) or "full" (refactorizes every
    iteration); both converge to the same tolerance.

    ``resume`` continues from a :class:`~piezoancf.solvers.checkpoint.Checkpoint` (its state and
    history; the result is the uninterrupted run's, bit for bit). ``on_checkpoint`` receives
    one after every ``checkpoint_every``-th nominal step (0: every output step).

    ``checks``: after every step, before it is kept, the state must be finite, no element
    inverted (collapsed or folded, ``checks.inverted_element``) and the energy balance
    within its bound (``checks.EnergyAudit``); a violation raises SolveError naming the
    time and the check. Only a study of the integrator itself turns them off.

    ``x0``/``v0`` are full-length initial states (default: the reference configuration at
    rest). The consistent start (index 0) and every finished step of the nominal grid are
    passed to ``on_step``; every
    ``output_every``-th (and the last) is recorded in the result. Raises SolveError when a
    step fails after MAX_CUTS halvings (``error.result`` holds the result so far).
    """
    wall0 = time.perf_counter()
    settings = settings or problem.scene.dynamic
    if settings is None:
        raise SolveError("dynamic set-up", "no [dynamic] settings (t_end, dt)")
    result = DynamicResult(rho_inf=settings.rho_inf, dt=settings.dt)
    integ = _Integrator(problem, settings.rho_inf,
                        settings.tolerance if tolerance is None else tolerance,
                        max_iterations, result, scaled, newton or settings.newton)
    # the in-plane model checks its state for out-of-plane stability at every output step,
    # not every step: the check costs about two assemblies, more than a modified-Newton step
    # that keeps its factorization (paper-4.3 at 12×12, output every step: 2.4× the run
    # time). A frozen-time test: with the out-of-plane motion decoupled at a planar state,
    # M z̈ + K_zz(t) z = 0 diverges where K_zz is not positive definite (a parametric
    # resonance with K_zz positive definite throughout is not detected)
    stability = OutOfPlaneStability(problem) if problem.plan.in_plane else None
    x_ref = problem.reference_state()
    x_init = x_ref.copy() if x0 is None else np.asarray(x0, dtype=float).copy()
    if x0 is None and problem.network is not None:  # a charged element's conductor
        for branch in problem.network.branches:
            if branch.initial_voltage is not None:
                _set_potential(problem, x_init, problem.wiring.conductors[branch.a].unknown,
                               branch.initial_voltage)
    if resume is not None:
        x_init = resume.x_init.copy()
    v_init = np.zeros(problem.n_full) if v0 is None else np.asarray(v0, dtype=float).copy()
    want_energy = problem.scene.output.energy
    dt = settings.dt
    n_steps = settings.n_steps
    audit = EnergyAudit(problem, x_init, settings.rho_inf, damping=integ.damping)
    lossy = integ.damping is not None or (problem.network is not None and
                                          problem.network.has_resistors)

    def fail(where: str, why: str, exc: Exception | None = None):
        integ.book()
        result.message = f"{where}: {why}"
        result.wall_seconds = time.perf_counter() - wall0
        result.solve_seconds = integ.linear.seconds
        result.linear_backends = integ.linear.backend_counts
        err = SolveError(where, why)
        err.result = result  # type: ignore[attr-defined]
        raise err from exc

    def record(t: float, state) -> None:
        x, v, _, _, lam, _ = state
        result.t.append(t)
        result.x.append(x.copy())
        result.v.append(v.copy())
        result.lam.append(lam.copy())
        result.probes.append(problem.probe_values(x))
        if want_energy:
            e = _energies(problem, audit.parts_at(x, v, t), audit.dissipated
                          if lossy else None)
            for k, val in e.items():
                result.energy.setdefault(k, []).append(val)

    every = checkpoint_every or settings.output_every
    k_start = 0
    if resume is not None:  # the state and the history of the interrupted run
        state, k_start = resume.state, int(resume.step)
        hist = resume.history
        result.t = [float(t) for t in hist.get("t", [])]
        result.probes = list(hist.get("probes", []))
        result.energy = {k: list(v) for k, v in hist.get("energy", {}).items()}
        result.steps = int(hist.get("steps", k_start))
        result.newton_iterations = int(hist.get("newton_iterations", 0))
        integ.stats.iterations = result.newton_iterations
        result.max_iterations = int(hist.get("max_iterations", 0))
        result.step_iterations = [int(i) for i in hist.get("step_iterations", [])]
        result.cuts = int(hist.get("cuts", 0))
        if "audit" not in hist:
            raise SolveError("dynamic resume", "the checkpoint has no energy audit state")
        audit.restore(hist["audit"])
        if hist.get("newton_costs") is not None:  # the costs the interrupted run decided by
            integ.reuse.costs = NewtonCosts.from_dict(hist["newton_costs"])
    else:
        try:
            state = integ.start(x_init, v_init, 0.0)
        except NewtonFailed as exc:
            fail("dynamic start (t = 0 s)", f"consistent initial state failed: {exc}", exc)
        audit.start(state[0], state[1], state[4], 0.0)
        record(0.0, state)
        if on_step is not None:  # the consistent start: the first output step (index 0)
            on_step(DynamicStep(0, 0.0, state[0], state[1], state[4], 0, 0, state[2], state[3]))

    def checkpoint(k: int, t: float) -> None:
        x, v, vdot, a, lam, circuit = state
        history = {"t": result.t, "probes": result.probes, "energy": result.energy,
                   "steps": result.steps, "newton_iterations": result.newton_iterations,
                   "max_iterations": result.max_iterations,
                   "step_iterations": result.step_iterations, "cuts": result.cuts,
                   "audit": audit.to_dict(),
                   "newton_costs": None if integ.reuse.costs is None
                   else integ.reuse.costs.to_dict()}
        on_checkpoint(Checkpoint(step=k, t=t, x=x, v=v, vdot=vdot, a=a, lam=lam,
                                 x_init=x_init, circuit=circuit, history=history))

    bar = None
    if progress and n_steps > PROGRESS_MIN_STEPS:
        from tqdm.auto import tqdm  # a widget in Jupyter, text in a terminal
        bar = tqdm(total=n_steps, desc=f"dynamic {problem.scene.name}", unit="step",
                   file=sys.stderr, leave=False,
                   disable=not (sys.stderr.isatty() or "ipykernel" in sys.modules))
    normals = (gauss_normals(problem, state[0]),) * 2 if checks else None
    # the steps' banded solves on one BLAS thread, set once (one_blas_thread)
    held = contextlib.ExitStack()
    held.enter_context(one_blas_thread())
    try:
        t = settings.step_time(k_start)
        for k in range(k_start + 1, n_steps + 1):
            t_target = settings.step_time(k)
            t_prev, x_prev = t, state[0]
            h, fails, sub, its_step = dt, 0, 0, 0
            while t < t_target - 1e-9 * dt:
                h_try = min(h, t_target - t)
                if h - h_try <= 1e-9 * h:
                    # k dt − (k − 1) dt is dt only to the rounding of t: step by h itself,
                    # so that every step of the grid has the same size (its β', γ' and the
                    # matrices made from them are then made once, not per step)
                    h_try = h
                try:
                    new_state, its = integ.step(state, t + h_try, h_try)
                except NewtonFailed as exc:
                    result.cuts += 1
                    fails += 1
                    if fails > MAX_CUTS:
                        fail(f"dynamic step {k}/{n_steps} (t = {t_prev:.6g} s to "
                             f"{t_target:.6g} s; stuck at t = {t:.6g} s with h = {h_try:.3g} s)",
                             f"{exc}; gave up after {MAX_CUTS} halvings of dt = {dt:g} s", exc)
                    h = h_try / 2.0
                    continue
                state = new_state
                t = t + h_try
                sub += 1
                its_step += its
                fails = 0
                h = min(2.0 * h_try, dt)  # recover towards the nominal step
            t = t_target
            # every step is checked before it is kept: a state that is not a result stops
            # the run here, the steps before it stay on disk
            if checks:  # the Gauss normals: this step's are the next one's previous
                normals = (gauss_normals(problem, state[0]), normals[0])
            bad = checks and (
                dynamic_state_problem(problem, state[0], x_prev, state[1], state[4], normals)
                or audit.check(t_prev, x_prev, t, state[0], state[1], state[4],
                               problem._last_full_force))
            if bad:
                fail(f"dynamic step {k}/{n_steps} (t = {t_prev:.6g} s to {t:.6g} s)",
                     f"check failed, {bad}")
            result.steps = k
            result.step_iterations.append(its_step)
            step = DynamicStep(k, t, state[0], state[1], state[4], its_step, sub,
                               state[2], state[3])
            output = k % settings.output_every == 0 or k == n_steps
            if output and stability is not None and not stability.stable(state[0]):
                last = f"the previous output step (t = {result.t[-1]:.6g} s) was stable" \
                    if result.t else "at the first output step"
                fail(f"dynamic step {k}/{n_steps} (t = {t:.6g} s)", buckling_message(last))
            if on_step is not None:
                on_step(step)
            if k % settings.output_every == 0 or k == n_steps:
                record(t, state)
            if on_checkpoint is not None and (k % every == 0 or k == n_steps):
                checkpoint(k, t)
                integ.reuse.drop()  # a resumed run starts here with no factorization either
            if bar is not None:
                bar.update(1)
    finally:
        held.close()
        if bar is not None:
            bar.close()
    result.converged = True
    result.message = f"{n_steps} steps, {result.newton_iterations} Newton iterations, " \
                     f"{result.cuts} cuts"
    integ.book()
    result.solve_seconds = integ.linear.seconds
    result.linear_backends = integ.linear.backend_counts
    result.wall_seconds = time.perf_counter() - wall0
    return result
