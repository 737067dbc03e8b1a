"""Modal analysis about a state: natural frequencies, mode shapes, coupling (FORMULATION §16).

``K v = ω² M v`` with K the generated exact Jacobian at the state and M the mass matrix
(:mod:`.linearised`), in two electric conditions:

- **short circuit** (resonance): every potential held at 0, i.e. the mechanical block
  ``K_uu`` alone (with the joints' multiplier rows);
- **open circuit** (antiresonance): the potentials free as the scene has them, which
  condenses them out: ``K_oc = K_uu − K_uφ K_φφ⁻¹ K_φu``. K_oc is never formed (it is
  dense): shift-invert Lanczos only needs ``(K_oc − σM)⁻¹ M b``, which is the mechanical
  part of the solution of the whole coupled system ``[K − σM] y = [M b; 0]`` (electric and
  multiplier rows included), one sparse factorization for all iterations.

The coupling factor per mode is ``k_eff² = (f_oc² − f_sc²) / f_oc²``, the open- and
short-circuit modes matched by their order (mode i with mode i: the coupling shifts each
frequency by a few per cent, less than the spacing of the modes in the plates we check;
where two modes of one condition lie closer than that shift, the pairing can cross).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from ..errors import SceneError, SolveError
from ..fem.assembly import Problem
from ..la.linear import LinearSolver, SingularMatrix
from ..scene.schema import ModalSettings
from .linearised import Linearisation, linearise, restrict, restrict_ordering

__all__ = ["CIRCUITS", "ModalResult", "eigenmodes", "solve_modal"]

#: the electric conditions of ``[modal] circuit``, solved in this order
CIRCUITS = {"short": ("short",), "open": ("open",), "both": ("short", "open"),
            "as-wired": ("as-wired",)}
# the default shift below the spectrum, relative to the largest diagonal ratio K_ii/M_ii (≈
# the mesh's highest frequency squared): K + cM is regular also for a free plate (its
# rigid-body modes give ω² = 0) and every ω² ≥ 0 is ordered by its distance from −c. c stays
# above PARDISO's pivot perturbation (1e-8 of the scaled matrix): at 1e-10 a plate on a
# spherical joint had one open-circuit rigid mode at 0.05 Hz instead of 1e-4 Hz. It may lie
# above the first ω² (32×32 PVDF plate: c ≈ 3e4 against ω1² ≈ 1.2e4); the ordering holds,
# and the bench's 10 modes took as many Lanczos solves as at 1e-10 (35 short, 41 open)
SHIFT_FRACTION = 1e-7
# ω² below this fraction of the largest diagonal ratio is a rigid-body mode (its computed
# ω² is round-off, about 1e-16 of the ratio: 3e-17 on the plate on a joint, whose first
# elastic ω² is 4e-6 of it); k_eff is 0 there, not a ratio of two round-offs
RIGID_FRACTION = 1e-12


@dataclass
class ModalResult:
    """Frequencies (Hz, ascending) and mass-normalised shapes per electric condition.

    ``shapes[c]`` is (modes, n_full): each mode as an increment of the full coordinates (the
    open-circuit modes carry their potentials; the short-circuit ones have none).
    Frequencies of unstable directions (ω² < 0, a buckled prestressed state) are negative.
    """

    problem: Problem
    linearisation: Linearisation
    frequencies: dict[str, np.ndarray] = field(default_factory=dict)
    shapes: dict[str, np.ndarray] = field(default_factory=dict)
    eigenvalues: dict[str, np.ndarray] = field(default_factory=dict)  # ω², rad²/s²
    shift: float = 0.0  # σ, rad²/s²
    rigid_below: float = 0.0  # ω² (rad²/s²) below which a mode is rigid (RIGID_FRACTION)
    seconds: dict[str, float] = field(default_factory=dict)
    backends: dict[str, str] = field(default_factory=dict)  # the factorization per condition

    @property
    def about(self) -> str:
        return self.linearisation.about

    @property
    def k_eff(self) -> np.ndarray | None:
        """The effective coupling factor of each mode (order-matched), when both conditions
        were solved; 0 where the open-circuit frequency is not above the short one."""
        if "short" not in self.frequencies or "open" not in self.frequencies:
            return None
        lam_sc, lam_oc = self.eigenvalues["short"], self.eigenvalues["open"]
        with np.errstate(divide="ignore", invalid="ignore"):
            k2 = np.where(lam_oc > 0, (lam_oc - lam_sc) / lam_oc, 0.0)
        k2[np.abs(lam_sc) <= self.rigid_below] = 0.0
        return np.sqrt(np.clip(k2, 0.0, None))

    def __repr__(self) -> str:
        parts = [f"{c} " + ", ".join(f"{f:.5g}" for f in v) + " Hz"
                 for c, v in self.frequencies.items()]
        return f"ModalResult(about {self.about}; " + "; ".join(parts) + ")"

    def summary(self) -> dict[str, list[float]]:
        """summary.json's ``"modes"``: frequencies in Hz per condition, and k_eff."""
        out: dict[str, list[float]] = {c: [float(f) for f in v]
                                       for c, v in self.frequencies.items()}
        k = self.k_eff
        if k is not None:
            out["k_eff"] = [float(v) for v in k]
        return out


def diagonal_ratio(lin: Linearisation) -> float:
    """max K_ii / M_ii over the unknowns with mass: about the mesh's highest ω²."""
    k = lin.stiffness.diagonal()
    m = lin.mass.diagonal()
    massive = m > 0
    if not np.any(massive):
        raise SolveError("modal set-up", "the mass matrix is zero")
    return float(np.max(np.abs(k[massive]) / m[massive]))


def default_shift(lin: Linearisation) -> float:
    """σ = −c below the spectrum (see SHIFT_FRACTION)."""
    return -SHIFT_FRACTION * diagonal_ratio(lin)


def eigenmodes(stiffness: sps.csr_matrix, mass: sps.csr_matrix, count: int, sigma: float,
               ordering: np.ndarray | None = None,
               solver: LinearSolver | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """The ``count`` eigenpairs of ``K v = λ M v`` nearest ``sigma``, λ ascending; vectors
    M-normalised (columns). M may be singular (potentials, multipliers): shift-invert
    Lanczos needs only ``(K − σM)⁻¹ M``, one sparse factorization of ``K − σM``."""
    n = stiffness.shape[0]
    massive = int(np.count_nonzero(mass.diagonal()))
    if count >= massive - 1:
        raise SceneError("modal.modes", f"modes = {count} is more than this mesh has "
                         f"({massive} unknowns with mass; ARPACK finds at most {massive - 2})",
                         f"modes <= {max(massive - 2, 1)}, or a finer mesh")
    solver = solver or LinearSolver()
    shifted = (stiffness - sigma * mass).tocsr()
    shifted.sort_indices()
    try:
        factor = solver.factorize(shifted, ordering)
        factor.solve(mass @ np.ones(n))  # the first solve checks the factorization's residual
    except SingularMatrix as exc:
        raise SolveError("modal (shift-invert)", f"K − σM is singular at σ = {sigma:.6g} "
                         f"rad²/s² ({exc}): σ is an eigenvalue; move modal.shift") from exc
    op = spla.LinearOperator((n, n), matvec=factor.solve, dtype=float)
    # a fixed start vector: the same modes (and signs) on every run
    v0 = np.random.default_rng(0).standard_normal(n)
    try:
        values, vectors = spla.eigsh(stiffness, k=count, M=mass, sigma=sigma, which="LM",
                                     OPinv=op, v0=v0)
    except spla.ArpackNoConvergence as exc:
        raise SolveError("modal (Lanczos)", f"ARPACK did not converge ({exc})") from exc
    order = np.argsort(values)
    values, vectors = values[order], vectors[:, order]
    norms = np.sqrt(np.abs(np.einsum("ij,ij->j", vectors, mass @ vectors)))
    vectors = vectors / np.where(norms > 0, norms, 1.0)
    return values, vectors, solver.backend


def solve_modal(problem: Problem, settings: ModalSettings | None = None,
                lin: Linearisation | None = None) -> ModalResult:
    """The modes of ``settings`` (default: the scene's ``[modal]``) of the problem's scene.
    ``lin``: a linearisation already made (else made here, about ``settings.about``)."""
    settings = settings or problem.scene.modal or ModalSettings()
    if settings.circuit not in CIRCUITS:
        raise SceneError("modal.circuit", f"{settings.circuit!r} is not available",
                         ", ".join(repr(c) for c in CIRCUITS))
    if problem.mass_full is None:
        raise SceneError("effects", "a modal analysis needs inertia", "add 'inertia'")
    net = problem.network
    if settings.circuit == "as-wired" and net is not None and net.has_resistors:
        j = net.branches[int(net.resistors[0])].index
        raise SceneError(f"circuit.{j}", "modes as wired with a resistor are complex (the "
                         "resistor damps them), which a modal analysis does not solve",
                         "circuit = \"short\", \"open\" or \"both\", or the harmonic "
                         "analysis for the response with the resistor")
    lin = lin or linearise(problem, settings.about)
    result = ModalResult(problem, lin, seconds={"linearise": lin.seconds})
    sigma = (2.0 * np.pi * settings.shift) ** 2 if settings.shift is not None \
        else default_shift(lin)
    result.shift = sigma
    result.rigid_below = RIGID_FRACTION * diagonal_ratio(lin)
    solved: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for circuit in CIRCUITS[settings.circuit]:
        start = time.perf_counter()
        # as wired without a resistor: the open system (its grounds, sources, capacitors)
        if circuit != "short" and not np.any(lin.electric) and "short" in solved:
            solved[circuit] = solved["short"]  # no potentials: open is short
            result.backends[circuit] = result.backends["short"]
        else:
            keep = ~lin.electric if circuit == "short" else np.ones(lin.size, bool)
            k = restrict(lin.stiffness, keep) if circuit == "short" else lin.stiffness
            m = restrict(lin.mass, keep) if circuit == "short" else lin.mass
            values, vectors, backend = eigenmodes(
                k, m, settings.modes, sigma, restrict_ordering(problem.ordering, keep))
            full = np.zeros((lin.size, values.size))
            full[keep] = vectors
            solved[circuit] = (values, full)
            result.backends[circuit] = backend
        values, full = solved[circuit]
        result.eigenvalues[circuit] = values
        result.frequencies[circuit] = np.sign(values) * np.sqrt(np.abs(values)) / (2 * np.pi)
        result.shapes[circuit] = np.array([lin.full(full[:, j]) for j in range(values.size)])
        result.seconds[circuit] = time.perf_counter() - start
    return result
