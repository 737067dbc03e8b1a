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

One complex sparse factorization per frequency (SuperLU on the problem's fill-reducing
ordering): the union pattern of K, M and C, its permutation and the matrices' positions in
it are made once, so each frequency only combines three data arrays and factorizes.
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
from ..la.linear import SingularMatrix, _Pardiso, pardiso_available
from ..scene.schema import DampingSettings, HarmonicSettings
from .linearised import Linearisation, linearise

__all__ = ["HarmonicResult", "harmonic_matrices", "solve_harmonic"]

#: relative residual a complex solve must reach (scaled system), else the frequency fails
RESIDUAL_TOL = 1e-8
PARDISO_COMPLEX_SYMMETRIC = 6  # PARDISO's mtype for a complex symmetric matrix


@dataclass
class HarmonicResult:
    """The complex response per frequency: ``response`` (frequencies, n_full) increments
    of every coordinate, ``probes[name][quantity]`` complex amplitudes (m, V)."""

    problem: Problem
    linearisation: Linearisation
    frequencies: np.ndarray
    excite: tuple[int, ...]
    response: np.ndarray
    probes: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    #: each conductor's complex potential amplitude (V), by its first electrode's name
    terminals: dict[str, np.ndarray] = field(default_factory=dict)
    #: per conductor with resistors from it: the mean power into them, Σ |v|²/(2R) (W)
    power: dict[str, np.ndarray] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    backend: str = "superlu"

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
    """``A(ω) = K + iωC − ω²M`` on one pattern, scaled once; ``solve(ω, F)``.

    With PARDISO (pypardiso installed) its complex symmetric mode on the upper triangle:
    the analysis (ordering, symbolic factorization) on the first frequency, a numeric
    factorization per frequency (32×32 coupled plate: about 0.15 s against 1.9 s for
    SuperLU). Without it, SuperLU on the problem's nested-dissection ordering."""

    def __init__(self, stiffness: sps.csr_matrix, mass: sps.csr_matrix,
                 damping: sps.csr_matrix, ordering: np.ndarray | None,
                 conductance: sps.csr_matrix | None = None) -> None:
        """``conductance``: the resistors' Aᵀ A/R over the unknowns, whose admittance
        enters as ``−Aᵀ A/(iωR) = (i/ω) Aᵀ A/R`` (circuits.py)."""
        n = stiffness.shape[0]
        g = conductance if conductance is not None else sps.csr_matrix((n, n))
        # every diagonal entry in the pattern (PARDISO needs them, the multipliers' are 0)
        pattern, (self.k, self.m, self.c, self.g, _) = _union(
            stiffness, mass, damping, g, sps.identity(n, format="csr"))
        self.n = n
        self.perm = np.arange(n) if ordering is None else np.asarray(ordering)
        # the symmetric scaling of the Newton solves (1/sqrt|K_ii|; a multiplier row by its
        # partner column): mechanical ≈ E h and electric ≈ χ/h entries to one size, so the
        # pivots SuperLU compares are comparable
        diag = np.abs(stiffness.diagonal())
        scale = np.ones(n)
        scale[diag > 0] = 1.0 / np.sqrt(diag[diag > 0])
        rows = np.repeat(np.arange(n), np.diff(pattern.indptr))
        for i in np.flatnonzero(diag == 0):
            lo, hi = pattern.indptr[i], pattern.indptr[i + 1]
            partner = np.max(np.abs(self.k[lo:hi]) * scale[pattern.indices[lo:hi]], initial=0.0)
            if partner > 0:
                scale[i] = 1.0 / partner
        self.scale = scale
        weight = scale[rows] * scale[pattern.indices]
        self.k, self.m, self.c = self.k * weight, self.m * weight, self.c * weight
        self.g = self.g * weight
        # the permuted CSC matrix's data positions in the pattern, once
        tagged = sps.csr_matrix((np.arange(1, pattern.nnz + 1, dtype=float), pattern.indices,
                                 pattern.indptr), shape=(n, n))
        permuted = tagged[self.perm][:, self.perm].tocsc()
        self.source = permuted.data.astype(np.int64) - 1
        self.indices, self.indptr = permuted.indices, permuted.indptr
        self.pattern = pattern
        self.backend = "pardiso_complex" if pardiso_available() else "superlu"
        if self.backend == "pardiso_complex":
            upper = np.flatnonzero(pattern.indices >= rows)
            self.upper = upper
            counts = np.bincount(rows[upper], minlength=n)
            self.upper_indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
            self.upper_indices = pattern.indices[upper].astype(np.int32)
            self._pardiso = _Pardiso(PARDISO_COMPLEX_SYMMETRIC, n)

    def matrix(self, omega: float) -> sps.csr_matrix:
        """A(ω), unscaled, on the union pattern (for checks)."""
        data = self._data(omega) / \
            (self.scale[np.repeat(np.arange(self.n), np.diff(self.pattern.indptr))] *
             self.scale[self.pattern.indices])
        return sps.csr_matrix((data, self.pattern.indices, self.pattern.indptr),
                              shape=(self.n, self.n))

    def _data(self, omega: float) -> np.ndarray:
        data = self.k + 1j * omega * self.c - omega**2 * self.m
        if omega > 0.0:
            data = data + (1j / omega) * self.g
        return data

    def solve(self, omega: float, rhs: np.ndarray) -> np.ndarray:
        data = self._data(omega)
        if self.backend == "pardiso_complex":
            return self._pardiso_solve(omega, data, rhs)
        a = sps.csc_matrix((data[self.source], self.indices, self.indptr), shape=(self.n,) * 2)
        b = (self.scale * rhs)[self.perm]
        try:
            # complex symmetric (not Hermitian): diagonal pivots unless tiny keep the ordering
            lu = spla.splu(a, permc_spec="NATURAL", diag_pivot_thresh=0.01,
                           options={"SymmetricMode": True})
        except RuntimeError as exc:
            raise SolveError(f"harmonic response at {omega / (2 * np.pi):.6g} Hz",
                             f"the dynamic stiffness is singular ({exc}): an undamped "
                             "resonance; add [damping] or move the frequency") from exc
        y = lu.solve(b.astype(complex))
        err = np.linalg.norm(a @ y - b)
        if not np.all(np.isfinite(y)) or err > RESIDUAL_TOL * max(np.linalg.norm(b), 1e-300):
            raise SolveError(f"harmonic response at {omega / (2 * np.pi):.6g} Hz",
                             "the complex solve is inaccurate (an undamped resonance?); add "
                             "[damping] or move the frequency")
        x = np.empty(self.n, dtype=complex)
        x[self.perm] = y
        return self.scale * x


    def _pardiso_solve(self, omega: float, data: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        where = f"harmonic response at {omega / (2 * np.pi):.6g} Hz"
        upper = sps.csr_matrix((data[self.upper], self.upper_indices, self.upper_indptr),
                               shape=(self.n,) * 2)
        b = (self.scale * rhs).astype(complex)
        try:
            self._pardiso.factorize(upper)
            y = self._pardiso.solve(upper, b)
        except SingularMatrix as exc:
            raise SolveError(where, f"the dynamic stiffness is singular ({exc}): an undamped "
                             "resonance; add [damping] or move the frequency") from exc
        a = sps.csr_matrix((data, self.pattern.indices, self.pattern.indptr),
                           shape=(self.n,) * 2)
        err = np.linalg.norm(a @ y - b)
        if not np.all(np.isfinite(y)) or err > RESIDUAL_TOL * max(np.linalg.norm(b), 1e-300):
            raise SolveError(where, "the complex solve is inaccurate (an undamped resonance?); "
                             "add [damping] or move the frequency")
        return self.scale * y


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


def excitation(problem: Problem, lin: Linearisation, excite: tuple[int, ...]
               ) -> tuple[np.ndarray, np.ndarray]:
    """(F over the Newton unknowns, X_p over the full coordinates): the right-hand side of
    the exciting loads, and the potentials their electrodes prescribe, as complex
    amplitudes of ``Re(F e^{iωt})``: a load's ``value`` with phase 0, a sine
    ``amplitude · sin(ωt + phase)`` as ``amplitude · e^{i(phase − π/2)}``. Each load's part
    is the residual's change when it alone is switched on at x*."""
    r0, _ = problem.residual_and_jacobian(lin.x, lin.lam, lin.scales, want_k=False)
    rhs = np.zeros(r0.size, dtype=complex)
    prescribed = np.zeros(problem.n_full, dtype=complex)
    for i in excite:
        load = problem.scene.loads[i]
        on = dict(lin.scales)
        if load.amplitude is not None:
            on[i] = load.amplitude
            phasor = np.exp(1j * ((load.phase or 0.0) - 0.5 * np.pi))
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
    excite = settings.excite if settings.excite is not None else loads
    static = tuple(i for i in loads if i not in excite)
    lin = linearise(problem, settings.about, static)
    start = time.perf_counter()
    matrices = harmonic_matrices(problem, lin, damping)
    rhs, prescribed = excitation(problem, lin, excite)
    seconds = {"linearise": lin.seconds, "set_up": time.perf_counter() - start}
    start = time.perf_counter()
    freqs = np.asarray(settings.frequencies, dtype=float)
    response = np.empty((freqs.size, problem.n_full), dtype=complex)
    for i, f in enumerate(freqs):
        x = matrices.solve(2.0 * np.pi * f, rhs)
        response[i] = lin.full(x) + prescribed
        if on_frequency is not None:
            on_frequency(i, float(f), response[i])
    seconds["solve"] = time.perf_counter() - start
    seconds["per_frequency"] = seconds["solve"] / max(freqs.size, 1)
    result = HarmonicResult(problem, lin, freqs, tuple(excite), response, seconds=seconds,
                            backend=matrices.backend)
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
