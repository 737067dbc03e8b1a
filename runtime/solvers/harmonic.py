"""Harmonic (frequency) response about a state (FORMULATION §16).

Loads that vary as Re(F e^{iωt}) about the state x* give the steady response
Re(X e^{iωt}) with ``(−ω² M + iω C + K) X = F``: K the generated exact Jacobian at x*
(:mod:`.linearised`), M the mass matrix, C Rayleigh damping ``α M + β K0`` with K0 the
mechanical tangent at the reference, potentials grounded (FORMULATION §15; zero on the
electric and multiplier rows: Gauss's law and the joints carry no damping).

The excitation F is what the exciting loads add to the residual at x*, with their values
as amplitudes (phase 0): the residual's change when they are switched on there. That change
is exact, not a difference quotient: the residual is affine in every load's value (dead
forces, charges; a conservative edge moment's force is proportional to it) and in the
potentials (the energy is at most quadratic in them, with a constant φφ block), so a
voltage load, which prescribes potentials X_p, adds exactly ``−K_free,p X_p``.

The union pattern of K, M, C and the resistors' G, its permutation and the matrices'
positions in it are made once, so a frequency combines four data arrays. ``method =
"direct"`` factorizes each frequency; ``"reduced"`` (:class:`ReducedSweep`) first tries the
span of the solutions found so far and factorizes only where that answer's backward error
is too large.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from ..errors import SolveError
from ..fem.assembly import Problem
from ..la.linear import SingularMatrix, _Pardiso, one_blas_thread, pardiso_available
from ..scene.schema import DampingSettings, HarmonicSettings
from .linearised import Linearisation, linearise

__all__ = ["HarmonicResult", "harmonic_matrices", "solve_harmonic"]

#: backward error a direct complex solve must reach, ‖r‖ ≤ tol (‖A‖ ‖X‖ + ‖F‖) in the
#: scaled system and max-norms, else the frequency fails. Normwise, not relative to ‖F‖
#: alone: near a resonance ‖X‖ is large and round-off in A X is of size eps ‖A‖ ‖X‖
RESIDUAL_TOL = 1e-8
#: iterative refinement steps a direct solve may take to reach RESIDUAL_TOL
REFINEMENTS = 3
#: the backward error a projected solution (the reduced sweep) must reach to be accepted:
#: stricter than a direct solve's bound, a direct solve reaches about 1e-16
PROJECTED_TOL = 1e-12
PARDISO_COMPLEX_SYMMETRIC = 6  # PARDISO's mtype for a complex symmetric matrix


@dataclass
class HarmonicResult:
    """The complex response per frequency: ``response`` (frequencies, n_full) increments
    of every coordinate, ``probes[name][quantity]`` complex amplitudes (m, V)."""

    problem: Problem
    linearisation: Linearisation
    frequencies: np.ndarray
    excite: tuple[int | str, ...]
    response: np.ndarray
    probes: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    #: each conductor's complex potential amplitude (V), by its first electrode's name
    terminals: dict[str, np.ndarray] = field(default_factory=dict)
    #: per conductor with resistors from it: the mean power into them, Σ |v|²/(2R) (W)
    power: dict[str, np.ndarray] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    backend: str = "superlu"
    #: "reduced" or "direct" (``[harmonic] method``) and how many frequencies were
    #: factorized and how many projected onto the basis of earlier solutions
    method: str = "reduced"
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def about(self) -> str:
        return self.linearisation.about

    def __repr__(self) -> str:
        f = self.frequencies
        return (f"HarmonicResult(about {self.about}; {f.size} frequencies, {f[0]:.5g} to "
                f"{f[-1]:.5g} Hz; probes {', '.join(self.probes) or 'none'})")

    def summary(self) -> dict[str, object]:
        """summary.json's ``"frequency_response"``: amplitude and phase (rad) per probe."""
        def polar(v: np.ndarray) -> dict[str, list[float]]:
            return {"abs": [float(a) for a in np.abs(v)],
                    "phase": [float(a) for a in np.angle(v)]}

        out: dict[str, object] = {
            "f": [float(f) for f in self.frequencies],
            "probes": {name: {q: polar(v) for q, v in values.items()}
                       for name, values in self.probes.items()}}
        if self.terminals:
            out["terminals"] = {name: {"V": polar(v), **(
                {"power": [float(p) for p in self.power[name]]} if name in self.power else {})}
                for name, v in self.terminals.items()}
        return out


def _union(*matrices: sps.csr_matrix) -> tuple[sps.csr_matrix, list[np.ndarray]]:
    """The union pattern of square matrices and each one's data laid out on it."""
    n = matrices[0].shape[0]
    pattern = sum((abs(m) for m in matrices[1:]), abs(matrices[0])).tocsr()
    pattern.sum_duplicates()
    pattern.sort_indices()
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(pattern.indptr))
    keys = rows * n + pattern.indices
    laid_out = []
    for m in matrices:
        m = sps.csr_matrix(m, copy=True)
        m.sum_duplicates()
        m.sort_indices()
        r = np.repeat(np.arange(n, dtype=np.int64), np.diff(m.indptr))
        data = np.zeros(pattern.nnz)
        data[np.searchsorted(keys, r * n + m.indices)] = m.data
        laid_out.append(data)
    return pattern, laid_out


class HarmonicMatrices:
    """``A(ω) = K + iωC − ω²M + (i/ω)G`` on one pattern, scaled once; ``solve(ω, F)``
    factorizes A(ω) (direct), ``sweep(F)`` solves many frequencies from a reduced basis.

    With PARDISO (pypardiso installed) its complex symmetric mode on the upper triangle:
    the analysis (ordering, symbolic factorization) on the first frequency, a numeric
    factorization per frequency. Without it, SuperLU on the problem's nested-dissection
    ordering."""

    def __init__(self, stiffness: sps.csr_matrix, mass: sps.csr_matrix,
                 damping: sps.csr_matrix, ordering: np.ndarray | None,
                 conductance: sps.csr_matrix | None = None) -> None:
        """``conductance``: the resistors' Aᵀ A/R over the unknowns, whose admittance
        enters as ``−Aᵀ A/(iωR) = (i/ω) Aᵀ A/R`` (circuits.py)."""
        n = stiffness.shape[0]
        g = conductance if conductance is not None else sps.csr_matrix((n, n))
        # every diagonal entry in the pattern (PARDISO needs them, the multipliers' are 0)
        pattern, (k, m, c, g_, _) = _union(
            stiffness, mass, damping, g, sps.identity(n, format="csr"))
        self.n = n
        self.perm = np.arange(n) if ordering is None else np.asarray(ordering)
        # the symmetric scaling of the Newton solves (1/sqrt|K_ii|; a multiplier row by its
        # partner column): mechanical ≈ E h and electric ≈ χ/h entries to one size, so the
        # pivots compared and the residual measured are comparable
        diag = np.abs(stiffness.diagonal())
        scale = np.ones(n)
        scale[diag > 0] = 1.0 / np.sqrt(diag[diag > 0])
        rows = np.repeat(np.arange(n), np.diff(pattern.indptr))
        for i in np.flatnonzero(diag == 0):
            lo, hi = pattern.indptr[i], pattern.indptr[i + 1]
            partner = np.max(np.abs(k[lo:hi]) * scale[pattern.indices[lo:hi]], initial=0.0)
            if partner > 0:
                scale[i] = 1.0 / partner
        self.scale = scale
        weight = scale[rows] * scale[pattern.indices]
        self.k, self.m, self.c, self.g = k * weight, m * weight, c * weight, g_ * weight
        self.pattern = pattern
        # the real scaled matrices that are not zero, for products with vectors
        self.parts = {name: sps.csr_matrix((data, pattern.indices, pattern.indptr),
                                           shape=(n, n))
                      for name, data in (("k", self.k), ("m", self.m), ("c", self.c),
                                         ("g", self.g)) if np.any(data)}
        #: each part's max-norm (largest absolute row sum)
        self.norms = {name: float(np.max(abs(a) @ np.ones(n), initial=0.0))
                      for name, a in self.parts.items()}
        self.backend = "pardiso_complex" if pardiso_available() else "superlu"
        if self.backend == "pardiso_complex":
            upper = np.flatnonzero(pattern.indices >= rows)
            counts = np.bincount(rows[upper], minlength=n)
            self.upper_indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
            self.upper_indices = pattern.indices[upper].astype(np.int32)
            self.upper_parts = [a[upper] for a in (self.k, self.m, self.c, self.g)]
            self._diagonal = np.flatnonzero(pattern.indices[upper] == rows[upper])
            self._pardiso = _Pardiso(PARDISO_COMPLEX_SYMMETRIC, n)
        else:  # the permuted CSC matrix's data positions in the pattern, once
            tagged = sps.csr_matrix((np.arange(1, pattern.nnz + 1, dtype=float),
                                     pattern.indices, pattern.indptr), shape=(n, n))
            permuted = tagged[self.perm][:, self.perm].tocsc()
            self.source = permuted.data.astype(np.int64) - 1
            self.indices, self.indptr = permuted.indices, permuted.indptr

    def matrix(self, omega: float) -> sps.csr_matrix:
        """A(ω), unscaled, on the union pattern (for checks)."""
        data = _combine((self.k, self.m, self.c, self.g), omega) / \
            (self.scale[np.repeat(np.arange(self.n), np.diff(self.pattern.indptr))] *
             self.scale[self.pattern.indices])
        return sps.csr_matrix((data, self.pattern.indices, self.pattern.indptr),
                              shape=(self.n, self.n))

    def solve(self, omega: float, rhs: np.ndarray) -> np.ndarray:
        """X with A(ω) X = rhs (unscaled), by one factorization of A(ω)."""
        return self.scale * self.direct(omega, (self.scale * rhs).astype(complex))[0]

    def sweep(self, rhs: np.ndarray, method: str = "reduced") -> ReducedSweep:
        """Solutions of A(ω) X = rhs at many frequencies (see :class:`ReducedSweep`);
        ``method = "direct"``: a factorization at every frequency."""
        return ReducedSweep(self, rhs, reduce=method == "reduced")

    def direct(self, omega: float, b: np.ndarray
               ) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
        """The scaled solution of A(ω) y = b and a solver ``(v) -> A(ω)⁻¹ v`` with the same
        factorization (valid until the next one)."""
        where = f"harmonic response at {omega / (2 * np.pi):.6g} Hz"
        singular = ("the dynamic stiffness is singular ({}): an undamped resonance; add "
                    "[damping] or move the frequency")
        if self.backend == "pardiso_complex":
            upper = sps.csr_matrix((_combine(self.upper_parts, omega), self.upper_indices,
                                    self.upper_indptr), shape=(self.n,) * 2)
            try:
                self._pardiso.factorize(upper)
            except SingularMatrix as exc:
                raise SolveError(where, singular.format(exc)) from exc
            diagonal = upper.data[self._diagonal]

            def inverse(v: np.ndarray) -> np.ndarray:
                return self._pardiso.solve(upper, v)

            def apply(v: np.ndarray) -> np.ndarray:  # A v from the upper triangle
                return upper @ v + upper.T @ v - diagonal * v
        else:
            data = _combine((self.k, self.m, self.c, self.g), omega)
            a = sps.csc_matrix((data[self.source], self.indices, self.indptr),
                               shape=(self.n,) * 2)
            try:
                # complex symmetric (not Hermitian): diagonal pivots unless tiny keep the
                # ordering
                lu = spla.splu(a, permc_spec="NATURAL", diag_pivot_thresh=0.01,
                               options={"SymmetricMode": True})
            except RuntimeError as exc:
                raise SolveError(where, singular.format(exc)) from exc

            def inverse(v: np.ndarray) -> np.ndarray:
                out = np.empty(self.n, dtype=complex)
                out[self.perm] = lu.solve(v[self.perm])
                return out

            def apply(v: np.ndarray) -> np.ndarray:
                return self.apply(omega, v)
        y = inverse(b)
        residual = apply(y) - b
        # a perturbed or unlucky pivot shows in the residual: refine, one solve a step
        for _ in range(REFINEMENTS):
            if self.backward_error(omega, y, residual, b) <= RESIDUAL_TOL:
                break
            y = y - inverse(residual)
            residual = apply(y) - b
        if not self.backward_error(omega, y, residual, b) <= RESIDUAL_TOL:
            raise SolveError(where, "the complex solve is inaccurate (an undamped "
                             "resonance?); add [damping] or move the frequency")
        return y, inverse

    def backward_error(self, omega: float, y: np.ndarray, residual: np.ndarray,
                       b: np.ndarray) -> float:
        """‖r‖ / (‖A(ω)‖ ‖y‖ + ‖b‖) in max-norms (‖A(ω)‖ bounded by its parts' norms):
        how far A and b would have to move for y to be exact; inf when y is not finite."""
        if not np.all(np.isfinite(y)):
            return np.inf
        norm_a = sum(abs(w) * self.norms[name] for name, w in self.weights(omega).items())
        scale = norm_a * np.max(np.abs(y), initial=0.0) + np.max(np.abs(b), initial=0.0)
        return float(np.max(np.abs(residual), initial=0.0) / max(scale, 1e-300))

    def weights(self, omega: float) -> dict[str, complex]:
        """A(ω) = Σ weight · part over the parts K, M, C, G that are not zero."""
        w = {"k": 1.0, "m": -omega**2, "c": 1j * omega,
             "g": 1j / omega if omega > 0.0 else 0.0}
        return {name: w[name] for name in self.parts}

    def apply(self, omega: float, y: np.ndarray) -> np.ndarray:
        """A(ω) y in the scaled system."""
        return sum(w * _times(self.parts[name], y) for name, w in self.weights(omega).items())

    def taylor_terms(self, omega: float, y: np.ndarray,
                     inverse: Callable[[np.ndarray], np.ndarray], count: int
                     ) -> list[np.ndarray]:
        """The first ``count`` Taylor coefficients y_j of the solution y(ω + δ) = Σ y_j δʲ,
        from y_0 = y: Σ_{l≤j} A_l y_{j−l} = 0 gives y_j = −A⁻¹ Σ_{l=1..j} A_l y_{j−l}
        (``inverse``: A(ω)⁻¹ with the factorization at ω)."""
        terms = [y]
        for j in range(1, count):
            rhs = sum(self.taylor_product(l, omega, terms[j - l]) for l in range(1, j + 1))
            terms.append(-inverse(np.asarray(rhs)))
        return terms[:count]

    def taylor_product(self, order: int, omega: float, y: np.ndarray) -> np.ndarray:
        """A_l y with A_l = (1/l!) dˡA/dωˡ at ω (scaled): A_1 = iC − 2ωM − (i/ω²)G,
        A_2 = −M + (i/ω³)G, A_l = i(−1)ˡ ω^−(l+1) G for l ≥ 3."""
        weights = {"c": 1j if order == 1 else 0.0,
                   "m": -2.0 * omega if order == 1 else -1.0 if order == 2 else 0.0,
                   "g": 1j * (-1.0) ** order / omega ** (order + 1)}
        out = np.zeros(self.n, dtype=complex)
        for name, w in weights.items():
            if w and name in self.parts:
                out += w * _times(self.parts[name], y)
        return out


def _times(matrix: sps.csr_matrix, v: np.ndarray) -> np.ndarray:
    """A real sparse matrix times a complex vector, part by part (scipy would convert the
    matrix to complex at every product)."""
    return matrix @ v.real + 1j * (matrix @ v.imag)


def _combine(parts: list[np.ndarray] | tuple[np.ndarray, ...], omega: float) -> np.ndarray:
    """The data of K + iωC − ω²M + (i/ω)G from the four data arrays (real and imaginary
    parts written directly: no complex temporaries)."""
    k, m, c, g = parts
    out = np.empty(k.size, dtype=complex)
    out.real = k - omega**2 * m
    imag = omega * c
    if omega > 0.0:
        imag += g / omega
    out.imag = imag
    return out


class ReducedSweep:
    """Solutions of ``A(ω) y = b`` (scaled) at the frequencies of one sweep.

    Where the solutions found so far span the answer, a frequency costs a small dense solve:
    the Galerkin projection onto the orthonormal basis V of earlier solutions, ``(Vᴴ A(ω) V)
    c = Vᴴ b``, ``y = V c``, accepted when its residual ``A(ω) V c − b`` (from the kept
    products K V, C V, M V, G V, so exact, not estimated) gives a backward error within
    PROJECTED_TOL. Elsewhere the frequency is factorized (the direct solution) and the
    basis grows by that solution and its first ``MOMENTS − 1`` Taylor coefficients in ω
    (each one more solve with the same factorization): the response near that frequency.
    A sweep through a band needs about one basis vector per mode in it, so the
    factorizations stop once the band's modes are in the basis."""

    #: the solution and its derivatives in ω added per factorization
    MOMENTS = 4
    #: at most this many complex numbers in the basis and its products (16 bytes each)
    MEMORY = 6e6

    def __init__(self, matrices: HarmonicMatrices, rhs: np.ndarray, reduce: bool = True) -> None:
        self.a = matrices
        self.b = (matrices.scale * rhs).astype(complex)
        self.reduce = reduce
        n = matrices.n
        self.capacity = int(min(self.MEMORY // ((1 + len(matrices.parts)) * n), n))
        self.size = 0
        self.basis = np.zeros((n, 0), dtype=complex, order="F")
        self.products = {name: np.zeros((n, 0), dtype=complex, order="F")
                         for name in matrices.parts}
        self.projected = {name: np.zeros((0, 0), dtype=complex) for name in matrices.parts}
        self.projected_b = np.zeros(0, dtype=complex)
        #: how each frequency was solved: factorized or projected (counts)
        self.counts = {"factorized": 0, "projected": 0}

    def solve(self, omega: float) -> np.ndarray:
        """X at ω (unscaled)."""
        with one_blas_thread("numpy"):
            return self._solve(omega)

    def _solve(self, omega: float) -> np.ndarray:
        if self.reduce and self.size:
            y = self._projected(omega)
            if y is not None:
                self.counts["projected"] += 1
                return self.a.scale * y
        y, inverse = self.a.direct(omega, self.b)
        self.counts["factorized"] += 1
        if self.reduce:
            self._grow(omega, y, inverse)
        return self.a.scale * y

    def _projected(self, omega: float) -> np.ndarray | None:
        k = self.size
        weights = self.a.weights(omega)
        reduced = sum(w * self.projected[name] for name, w in weights.items())
        try:
            c = np.linalg.solve(reduced, self.projected_b)
        except np.linalg.LinAlgError:
            return None
        residual = sum(w * (self.products[name][:, :k] @ c)
                       for name, w in weights.items()) - self.b
        y = self.basis[:, :k] @ c
        if not self.a.backward_error(omega, y, residual, self.b) <= PROJECTED_TOL:
            return None
        return y

    def _grow(self, omega: float, y: np.ndarray,
              inverse: Callable[[np.ndarray], np.ndarray]) -> None:
        room = self.capacity - self.size
        for v in self.a.taylor_terms(omega, y, inverse, min(self.MOMENTS, room)):
            if self.size >= self.capacity:
                return
            self._add(v)

    def _add(self, v: np.ndarray) -> None:
        """Orthonormalise v against the basis (classical Gram–Schmidt, twice) and append it
        with its products and the projected matrices' new row and column; a v already in
        the span (to 1e-12) is dropped."""
        k = self.size
        basis = self.basis[:, :k]  # columns contiguous (Fortran order): no copies
        before = np.linalg.norm(v)
        for _ in range(2):
            v = v - basis @ _adjoint_times(basis, v)
        after = np.linalg.norm(v)
        if not after > 1e-12 * before:
            return
        v = v / after
        if k == self.basis.shape[1]:  # room for more columns: double, up to the capacity
            grow = min(max(2 * k, 8), self.capacity)
            self.basis = _widen(self.basis, grow)
            self.products = {name: _widen(a, grow) for name, a in self.products.items()}
        self.basis[:, k] = v
        for name, matrix in self.a.parts.items():
            product = _times(matrix, v)
            self.products[name][:, k] = product
            # Vᴴ P V is Hermitian (P real symmetric): the new row is the column's conjugate
            column = _adjoint_times(self.basis[:, :k + 1], product)
            new = np.empty((k + 1, k + 1), dtype=complex)
            new[:k, :k] = self.projected[name]
            new[:, k] = column
            new[k, :k] = column[:k].conj()
            self.projected[name] = new
        self.projected_b = np.append(self.projected_b, np.vdot(v, self.b))
        self.size = k + 1


def _adjoint_times(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """aᴴ v without forming aᴴ."""
    return (a.T @ v.conj()).conj()


def _widen(a: np.ndarray, columns: int) -> np.ndarray:
    out = np.zeros((a.shape[0], columns), dtype=a.dtype, order="F")
    out[:, :a.shape[1]] = a
    return out


def reference_stiffness(problem: Problem, lin: Linearisation) -> sps.csr_matrix:
    """K0 of Rayleigh damping: the mechanical block of the tangent at the reference, the
    potentials grounded and the multiplier rows left out (zero rows and columns there)."""
    k = lin.stiffness
    if lin.about != "reference":  # about the reference, K is that tangent already
        scales = {i: 0.0 for i in range(len(problem.scene.loads))}
        x = problem.prescribed(problem.reference_state(), scales)
        _, k = problem.residual_and_jacobian(x, np.zeros(problem.n_mult), scales)
    mech = np.concatenate([~problem.free_is_electric, np.zeros(problem.n_mult, bool)])
    d = sps.diags(mech.astype(float))
    return (d @ k @ d).tocsr()


def harmonic_matrices(problem: Problem, lin: Linearisation,
                      damping: DampingSettings | None) -> HarmonicMatrices:
    """A(ω) of the linearisation with Rayleigh damping C = α M + β K0."""
    alpha, beta = (damping.alpha, damping.beta) if damping is not None else (0.0, 0.0)
    c = alpha * lin.mass
    if beta:
        c = c + beta * reference_stiffness(problem, lin)
    net = problem.network
    conductance = problem.to_unknowns(net.resistor_laplacian) \
        if net is not None and net.has_resistors else None
    return HarmonicMatrices(lin.stiffness, lin.mass, sps.csr_matrix(c), problem.ordering,
                            conductance)


def excitation(problem: Problem, lin: Linearisation, excite: tuple[int | str, ...]
               ) -> tuple[np.ndarray, np.ndarray]:
    """(F over the Newton unknowns, X_p over the full coordinates): the right-hand side of
    the exciting loads (indices) and voltage sources ("circuit.j"), and the potentials they
    prescribe, as complex amplitudes of ``Re(F e^{iωt})``: a load's or source's ``value``
    with phase 0, a sine ``amplitude · sin(ωt + phase)`` as ``amplitude ·
    e^{i(phase − π/2)}``. Each one's part is the residual's change when it alone is switched
    on at x* (a source: its conductor, or the difference it holds, moves by its voltage)."""
    r0, _ = problem.residual_and_jacobian(lin.x, lin.lam, lin.scales, want_k=False)
    rhs = np.zeros(r0.size, dtype=complex)
    prescribed = np.zeros(problem.n_full, dtype=complex)
    for i in excite:
        item = problem.scene.loads[i] if isinstance(i, int) else \
            problem.scene.circuits[int(i.partition(".")[2])]
        on = dict(lin.scales)
        if item.amplitude is not None:
            on[i] = item.amplitude
            phasor = np.exp(1j * ((item.phase or 0.0) - 0.5 * np.pi))
        else:
            on[i] = problem.load_scales(1.0)[i]
            phasor = 1.0
        x1 = problem.prescribed(lin.x.copy(), on)
        r1, _ = problem.residual_and_jacobian(x1, lin.lam, on, want_k=False)
        rhs -= phasor * (r1 - r0)
        prescribed += phasor * (x1 - lin.x)
    return rhs, prescribed


def probe_amplitudes(problem: Problem, response: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """Complex amplitudes of the probe quantities, one per frequency (rows of ``response``,
    increments of the full coordinates): the shape functions are linear in them."""
    mesh = problem.mesh
    out: dict[str, dict[str, np.ndarray]] = {}
    for probe in problem.scene.probes:
        elem, xi, eta = mesh.locate(*probe.at, key=f"probe {probe.name}")
        values: dict[str, list[complex]] = {q: [] for q in probe.quantities}
        for x in response:
            r = mesh.evaluate(problem.dofs.nodal(x, "mechanical"), elem, xi, eta)
            potentials = problem.layer_potentials(x)  # by layer name ("": the only one)
            for q in probe.quantities:
                if q.startswith("phi"):
                    layer = q.partition(":")[2]
                    nodal = potentials[layer] if layer else next(iter(potentials.values()))
                    values[q].append(mesh.evaluate(nodal, elem, xi, eta)[0])
                else:
                    values[q].append(r["xyz".index(q[1])])
        out[probe.name] = {q: np.array(v, dtype=complex) for q, v in values.items()}
    return out


def solve_harmonic(problem: Problem, settings: HarmonicSettings | None = None,
                   damping: DampingSettings | None = None,
                   on_frequency: Callable[[int, float, np.ndarray], None] | None = None
                   ) -> HarmonicResult:
    """The steady response at each frequency of ``settings`` (default the scene's
    ``[harmonic]``, ``[damping]``); ``on_frequency(i, f, X)`` after each one."""
    settings = settings or problem.scene.harmonic
    if settings is None:
        raise SolveError("harmonic set-up", "the scene has no [harmonic] section")
    damping = damping if damping is not None else problem.scene.damping
    loads = tuple(range(len(problem.scene.loads)))
    sources = problem.scene.voltage_sources
    excite = settings.excite if settings.excite is not None else loads + sources
    static = tuple(i for i in loads if i not in excite)
    lin = linearise(problem, settings.about, static,
                    quiet_sources=[s for s in sources if s in excite])
    start = time.perf_counter()
    matrices = harmonic_matrices(problem, lin, damping)
    rhs, prescribed = excitation(problem, lin, excite)
    seconds = {"linearise": lin.seconds, "set_up": time.perf_counter() - start}
    start = time.perf_counter()
    freqs = np.asarray(settings.frequencies, dtype=float)
    response = np.empty((freqs.size, problem.n_full), dtype=complex)
    sweep = matrices.sweep(rhs, settings.method)
    for i, f in enumerate(freqs):
        x = sweep.solve(2.0 * np.pi * f)
        response[i] = lin.full(x) + prescribed
        if on_frequency is not None:
            on_frequency(i, float(f), response[i])
    seconds["solve"] = time.perf_counter() - start
    seconds["per_frequency"] = seconds["solve"] / max(freqs.size, 1)
    result = HarmonicResult(problem, lin, freqs, tuple(excite), response, seconds=seconds,
                            backend=matrices.backend, method=settings.method,
                            counts=dict(sweep.counts))
    result.probes = probe_amplitudes(problem, response)
    if problem.wiring is not None:  # a floating electrode's voltage: a sensor's output
        result.terminals = {c.name: response[:, problem.dofs.global_dof(c.unknown)].copy()
                            for c in problem.wiring.conductors}
        result.power = resistor_power(problem, response)
    return result


def resistor_power(problem: Problem, response: np.ndarray) -> dict[str, np.ndarray]:
    """Per conductor, the mean power Σ |v|²/(2R) into the resistors that run from it (v the
    complex branch voltage amplitude), one value per row of ``response``."""
    net = problem.network
    if net is None or not net.has_resistors or problem.wiring is None:
        return {}
    v = np.asarray(net.resistor_incidence @ response.T)  # (n_resistors, frequencies)
    out: dict[str, np.ndarray] = {}
    for i, j in enumerate(net.resistors):
        name = problem.wiring.conductors[net.branches[int(j)].a].name
        out[name] = out.get(name, 0.0) + 0.5 * net.conductance[i] * np.abs(v[i]) ** 2
    return out
