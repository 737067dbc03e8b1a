"""Checks of a state or a set-up that turn a would-be garbage result into a clear error:
inverted (collapsed or folded) elements, rigid-body motion no bc holds, an in-plane state
that buckles out of its plane."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from ..fem.assembly import ASSEMBLY_CHUNK, OUT_OF_PLANE, Problem
from ..fem.constraints import Constraints
from ..fem.kernels import EFFECT_INFO, c_helpers
from ..generated import catalog
from ..la.linear import LinearSolver, SingularMatrix

#: a converged state whose area stretch sqrt(det a_ab) (= |r_x × r_y|) falls below this at a
#: Gauss point is a collapsed (inverted) element, not a result
MIN_AREA_STRETCH = 1e-3


def gauss_normals(problem: Problem, x: np.ndarray) -> np.ndarray:
    """``n = r_x × r_y`` at every element's Gauss points: shape (elements, points, 3). One
    call into the C helpers (``pz_gauss_normals``) when they are built."""
    tab = problem.rule.tab
    helpers = c_helpers()
    if helpers is not None:
        ffi, lib = helpers
        out = np.empty((problem.mesh.n_elements, tab.shape[0], 3))
        tab_c = np.ascontiguousarray(tab, dtype=np.float64)
        if not lib.pz_gauss_normals(out.shape[0], tab.shape[0], tab.shape[1], tab.shape[2],
                                    ffi.from_buffer("double[]", tab_c),
                                    ffi.from_buffer("int[]", problem.mech_dofs32),
                                    ffi.from_buffer("double[]", np.ascontiguousarray(
                                        x, dtype=np.float64)),
                                    ffi.from_buffer("double[]", out)):
            return out
    e = x[problem.mech_dofs].reshape(problem.mesh.n_elements, catalog.SHAPE_FUNCTIONS, -1)
    rx = tab[:, 1, :] @ e  # (points, 12) @ (elements, 12, 3): batched BLAS, not einsum
    ry = tab[:, 2, :] @ e
    # the cross product by components (np.cross's axis handling cost more than the
    # products on a 4×4 plate)
    n = np.empty_like(rx)
    n[..., 0] = rx[..., 1] * ry[..., 2] - rx[..., 2] * ry[..., 1]
    n[..., 1] = rx[..., 2] * ry[..., 0] - rx[..., 0] * ry[..., 2]
    n[..., 2] = rx[..., 0] * ry[..., 1] - rx[..., 1] * ry[..., 0]
    return n


def inverted_element(problem: Problem, x: np.ndarray, x_prev: np.ndarray,
                     step: str = "load step", remedy: str = "use more steps",
                     normals: tuple[np.ndarray, np.ndarray] | None = None) -> str | None:
    """What is wrong, naming the element, when the state ``x`` is collapsed or folded.

    Collapsed: |n| = sqrt(det a_ab) ≤ MIN_AREA_STRETCH at a Gauss point (stretch → 0; a
    Green–Lagrange material does not resist that). Folded: n turned against its direction
    in the previous converged state ``x_prev`` (n·n_prev ≤ 0; a load step cannot
    legitimately turn a material element by 90° or more). ``normals``: ``gauss_normals``
    of ``x`` and ``x_prev`` when the caller has them (a time loop: each step's are the
    next one's previous).
    """
    n, n_prev = normals if normals is not None else (gauss_normals(problem, x),
                                                     gauss_normals(problem, x_prev))
    helpers = c_helpers()
    if helpers is not None and n.flags.c_contiguous and n_prev.flags.c_contiguous and \
            n.shape == n_prev.shape:  # the common case in one pass: none inverted
        ffi, lib = helpers
        if lib.pz_inverted_points(n.size // 3, ffi.from_buffer("double[]", n),
                                  ffi.from_buffer("double[]", n_prev), MIN_AREA_STRETCH) == 0:
            return None
    area = np.sqrt(np.einsum("epi,epi->ep", n, n))
    turn = np.einsum("epi,epi->ep", n, n_prev)
    bad = ~np.isfinite(area) | (area <= MIN_AREA_STRETCH) | (turn <= 0.0)
    if not bad.any():
        return None
    elem = int(np.flatnonzero(bad.any(axis=1))[0])
    count = int(bad.any(axis=1).sum())
    cx, cy = problem.mesh.nodes[problem.mesh.elements[elem]].mean(axis=0)
    collapsed = bool((area[elem] <= MIN_AREA_STRETCH).any()) or not np.isfinite(area[elem]).all()
    why = (f"collapsed: area stretch sqrt(det a) = {np.nanmin(area[elem]):.3g} at a Gauss point "
           "(stretch → 0: the Green–Lagrange material does not resist it)" if collapsed else
           f"folded: its normal turned against the previous {step}'s (if the plate really "
           f"turns that far in one {step}, {remedy})")
    return (f"element {elem} (centre x = {cx:.4g} m, y = {cy:.4g} m; {count} element(s) in "
            f"all) inverted, {why}; not a result")



def rigid_body_modes(problem: Problem, tol: float = 1e-8) -> list[str]:
    """The rigid-body motions no bc or joint holds (a plate that is not held), by name.

    The six infinitesimal rigid motions (δr = t; δr = ω×r, δr_α = ω×r_α), restricted to the
    free unknowns, are applied to the tangent at the reference state in the symmetrically
    scaled unknowns (‖D K v‖∞ / ‖v/D‖∞) and to the joints (‖Φ_q v‖∞ / ‖v‖∞); the
    combinations with a zero singular value are free. Measured: ≤ 1e-13 for a free motion,
    ≥ 1e-4 for a held one (clamped h/L = 1e-4 strips and 40×40 meshes included). A
    combination (a rotation about a pinned point) is found too.
    """
    p = problem
    free = np.zeros(p.n_full, dtype=bool)
    free[p.free] = True
    if (~free[p.dofs.node_dofs("mechanical")]).all(axis=1).any():
        # a node whose position and both slopes are all prescribed holds every rigid motion
        # (ω × r_x = ω × r_y = 0 gives ω = 0): no need for the assembly below
        return []
    scales = p.load_scales(0.0, 0.0)
    x = p.prescribed(p.reference_state(), scales)
    _, jac = p.residual_and_jacobian(x, np.zeros(p.n_mult), scales)
    n_free = p.free.size
    k = jac[:n_free, :n_free].tocsr()
    d = np.abs(k.diagonal())
    s = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
    q = p.dofs.nodal(x, "mechanical")
    q = q.reshape(p.mesh.n_nodes, len(catalog.NODAL_SLOTS), -1)  # r, r_x, r_y per node
    size = max(p.mesh.length, p.mesh.width)
    columns, basis, norms = [], [], []
    for j in range(6):
        e = np.eye(3)[j % 3]
        v = np.zeros(p.n_full)
        v[p.dofs.node_dofs("mechanical")] = (
            np.concatenate([e, 0 * e, 0 * e]) if j < 3
            else np.cross(e, q).reshape(p.mesh.n_nodes, -1) / size)
        vf = v[p.free]
        if np.abs(vf).max() <= 1e-12 * np.abs(v).max():
            continue  # every coordinate it moves is fixed (or dropped by the model)
        held = v[p.joint_dofs] / np.abs(v).max() if p.n_mult else np.zeros(0)
        norms.append(np.abs(vf / s).max())
        columns.append(np.concatenate([s * (k @ vf) / norms[-1], held]))
        basis.append(j)
    if not columns:
        return []
    _, sv, vt = np.linalg.svd(np.array(columns).T, full_matrices=False)
    null = vt[sv <= tol].T / np.array(norms)[:, None]  # back to the motions' coefficients
    if not null.size:
        return []
    null, _ = np.linalg.qr(null)  # orthonormal basis of the free combinations
    names = ("translation along x", "translation along y", "translation along z",
             "rotation about x", "rotation about y", "rotation about z")
    free = [names[j] for i, j in enumerate(basis)
            if np.linalg.norm(null @ (null.T @ np.eye(len(basis))[i]) - np.eye(len(basis))[i])
            <= 1e-6]
    if len(free) < null.shape[1]:
        extra = null.shape[1] - len(free)
        free.append(f"{extra} {'more ' if free else ''}rotation{'s' if extra > 1 else ''} "
                    "about a held point")
    return free



def load_value(problem: Problem, i: int, factor: float) -> str:
    """The i-th load's magnitude at a load factor, for messages (``q = 2.3 C/m^2``)."""
    load = problem.scene.loads[i]
    for name, unit in (("value", ""), ("moment", " N m"), ("force", " N"),
                       ("traction", " Pa"), ("g", " m/s^2")):
        v = getattr(load, name, None)
        if v is not None:
            v = np.asarray(v, dtype=float) * factor
            shown = f"{float(v):.6g}" if v.ndim == 0 else "[" + ", ".join(f"{c:.6g}" for c in v) + "]"
            return f"{load.kind} {name} = {shown}{unit}"
    return f"{load.kind} × {factor:.6g}"


# ---------------------------------------------------------------- out-of-plane stability
#: the out-of-plane rigid motions (translation along z, rotation about x, about y) in a
#: node's (uz, rx_z, ry_z) at reference position (X, Y): z = 1, z = Y, z = −X
def _rigid_out_of_plane(nodes: np.ndarray) -> np.ndarray:
    """(n_nodes, 3 coordinates, 3 motions)."""
    one, zero = np.ones(len(nodes)), np.zeros(len(nodes))
    return np.stack([np.stack([one, zero, zero], 1),
                     np.stack([nodes[:, 1], zero, one], 1),
                     np.stack([-nodes[:, 0], -one, zero], 1)], axis=2)


class OutOfPlaneStability:
    """The in-plane model's self-check: is its planar state stable out of its plane?

    The in-plane model drops ``bending`` and the out-of-plane coordinates (uz, rx_z, ry_z),
    which is exact only while the planar state is stable. At a planar state the energy is
    even in the out-of-plane coordinates (membrane strain ½(r_α·r_β − δ) and the piezo
    coupling through it are quadratic in them, the curvature changes sign with them), so
    the Hessian of the full energy has no coupling between them and the in-plane or electric
    unknowns: its out-of-plane block, the membrane (and piezo) geometric stiffness of the
    in-plane stress plus the bending stiffness, decides the stability alone. The same
    decoupling settles the electric unknowns: the stability of a coupled equilibrium is
    that of the mechanical block with φ condensed out (open circuit: φ follows Gauss's law
    for every δq, K_qq − K_qφ K_φφ⁻¹ K_φq) or held (electrodes, ground: K_qq), and with
    K_zφ = 0 both are K_zz, evaluated at the solved φ (whose effect, the piezo stress,
    is in K_zz's geometric part).

    The block is assembled from the generated kernels (the scene's mechanical ones plus
    bending, fused when a fused kernel has exactly those effects) on the out-of-plane
    coordinates the supports leave free, and tested by a banded Cholesky attempt (the
    project's LinearSolver): it is definite or not, with no iteration count to tune, and
    with 3 unknowns per node its band is cheap. A Lanczos estimate of the smallest
    eigenvalue (eigsh without shift-invert) converges slowly on a bending spectrum
    (condition ∝ mesh⁴), and with shift-invert needs the factorization anyway.

    Cost, paper-4.1 (C kernels, one BLAS thread, best of 7–9 on a shared 2-core machine):
    24×24 25–35 ms (the kernel ~90 %, the Cholesky 3–5 ms) against 250–360 ms a Newton
    iteration (SuperLU); 40×40 85–100 ms against 0.9–1.3 s: 0.10–0.15 of an iteration. The
    kernel with bending costs about twice the in-plane one (README: 16.0 against 8.85 µs an
    element), so the check is about two assemblies: with PARDISO (40×40: 68 ms a
    factorization) it would be about 0.4 of an iteration.
    """

    def __init__(self, problem: Problem) -> None:
        p = self.problem = problem
        self.kernels = _full_energy_kernels(problem)
        held = _held_out_of_plane(problem)
        self.free_z = np.flatnonzero(~held.ravel())  # index node * 3 + (0: uz, 1: rx_z, 2: ry_z)
        z_to_free = np.full(held.size, -1)
        z_to_free[self.free_z] = np.arange(self.free_z.size)
        n = self.n = self.free_z.size
        # an element's out-of-plane coordinates among its mechanical ones (node by node)
        nz, width = len(OUT_OF_PLANE), len(catalog.FIELDS["mechanical"])
        nodes = catalog.NODES_PER_ELEMENT
        self.m = m = nodes * nz
        self.local = (width * np.arange(nodes)[:, None] + np.array(OUT_OF_PLANE)).ravel()
        loc = z_to_free[(nz * p.mesh.elements[:, :, None] + np.arange(nz)).reshape(-1, m)]
        gi, gj = loc[:, :, None], loc[:, None, :]
        keep = ((gi >= 0) & (gj >= 0)).reshape(-1, m * m)
        keys = (gi * n + gj).reshape(-1, m * m)[keep]
        unique, self.position = np.unique(keys, return_inverse=True)
        self.keep = keep
        self.indices = (unique % n).astype(np.int32)
        self.indptr = np.searchsorted(unique // n, np.arange(n + 1)).astype(np.int32)
        self._buffers: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}

    def matrix(self, x: np.ndarray) -> sps.csr_matrix:
        """The out-of-plane block of the full energy's Hessian at ``x`` (free coordinates)."""
        p = self.problem
        ne = p.mesh.n_elements
        blocks = np.empty((ne, self.m, self.m))
        tab, wq = p.rule.tab, p.rule.wq
        for first in range(0, ne, ASSEMBLY_CHUNK):
            chunk = slice(first, min(first + ASSEMBLY_CHUNK, ne))
            ep = x[p.mech_dofs[chunk]]
            ee = x[p.elec_dofs[chunk]] if p.electric else None
            blocks[chunk] = 0.0
            for name in self.kernels:
                _, _, k = p.backend[name].element(tab, wq, p.params[name], ep, ee, False, True,
                                                  out=self._out(name, ep.shape[0]))
                blocks[chunk] += k[:, self.local][:, :, self.local]
        blocks = 0.5 * (blocks + blocks.transpose(0, 2, 1))  # exactly symmetric for Cholesky
        data = np.bincount(self.position, weights=blocks.reshape(ne, -1)[self.keep],
                           minlength=self.indices.size)
        return sps.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def stable(self, x: np.ndarray) -> bool:
        """Whether the block at the planar state ``x`` is positive definite."""
        if self.n == 0:
            return True
        k = self.matrix(x)
        if np.any(k.diagonal() <= 0.0):
            return False  # (and a zero would be taken for a multiplier row by the solver)
        try:
            # a fresh solver: one that rejected a matrix skips its Cholesky for a while
            return LinearSolver(choice="banded").factorize(k).backend == "banded"
        except SingularMatrix:
            return False

    def _out(self, name: str, ne: int) -> tuple[np.ndarray, None, np.ndarray]:
        key = (name, ne)
        if key not in self._buffers:
            ndof = EFFECT_INFO[name].ndof
            self._buffers[key] = (np.empty(ne), np.empty((ne, ndof, ndof)))
        w, k = self._buffers[key]
        return w, None, k


def _full_energy_kernels(problem: Problem) -> tuple[str, ...]:
    """The kernels of the full energy's mechanical part: the scene's plus bending (fused
    when one kernel has exactly those effects; dielectric has no mechanical unknowns)."""
    wanted = set(problem.plan.kernels()) | {"bending"}
    for name, info in EFFECT_INFO.items():
        if info.fused and set(info.components) == wanted:
            return (name,)
    return tuple(k for k in sorted(wanted) if EFFECT_INFO[k].mech)


def _held_out_of_plane(problem: Problem) -> np.ndarray:
    """(n_nodes, 3) mask of the out-of-plane coordinates (uz, rx_z, ry_z) held for the check.

    What the supports hold as the plate model (bending on) holds it: the scene's own
    constraints built with the out-of-plane coordinates kept, so the check follows
    whatever a preset holds. Joints hold uz. Out-of-plane rigid motions the supports leave
    free (an in-plane support: e.g. only ux, uy held) are neutral, not buckling: they are
    removed by holding uz at as few corners as make them held (statically determinate,
    so no deformation is stiffened). A free plate's rotation under compressive dead loads
    is then not reported.
    """
    p = problem
    plate = Constraints(p.scene, p.mesh, p.dofs, in_plane=False, reference=p.reference_state())
    held = plate.fixed[:p.dofs.nodal_size].reshape(p.mesh.n_nodes, p.ndpn)[:, list(OUT_OF_PLANE)].copy()
    for i, joint in enumerate(p.scene.joints):
        held[p.mesh.select_nodes(joint.at, f"joint.{i}.at"), 0] = True
    rigid = _rigid_out_of_plane(p.mesh.nodes)
    rows = rigid[held]  # (held coordinates, 3 motions)
    rank = np.linalg.matrix_rank(rows) if rows.size else 0
    nx, ny = p.mesh.nx, p.mesh.ny
    for i, j in ((0, 0), (nx, 0), (0, ny), (nx, ny)):  # the corners
        if rank == 3:
            break
        node = int(p.mesh.node_id(i, j))
        trial = np.vstack([rows, rigid[node, 0]])
        if np.linalg.matrix_rank(trial) > rank:
            held[node, 0], rows, rank = True, trial, rank + 1
    return held


def buckling_message(stable_until: str) -> str:
    """Why an in-plane solve stops when its state is unstable out of its plane."""
    return ("the plate buckles out of its plane: the in-plane state is unstable (its "
            "out-of-plane stiffness, the geometric stiffness of the in-plane stress plus the "
            "bending stiffness, with the supports, is not positive definite), so the in-plane "
            f"model (bending off, out-of-plane unknowns dropped) has no result here; "
            f"{stable_until}. To follow the buckled plate, put the out-of-plane unknowns on: "
            "add 'bending' to effects = [...] and a small out-of-plane imperfection (e.g. a "
            "tiny out-of-plane component of the load)")


# ---------------------------------------------------------------------- dynamics
#: Energy audit of a dynamic run: the largest allowed rise of the audited energy, as a
#: share of the run's energy scale (see EnergyAudit).
#:
#: Why 1 %: generalized-α with ρ∞ = 1 conserves the energy of a linear system exactly and
#: with ρ∞ < 1 only removes energy (Arnold & Brüls); on a nonlinear system the energy error
#: of a resolved run is the O(dt²) truncation error plus the Newton tolerance (1e-10 of the
#: plate size on increments). Measured on the packaged pendulums: 8e-6 (cloth, 0.3 s) and
#: 7e-5 (PVDF, 10 s) of m g L. 1 % therefore tolerates runs a hundred times less resolved
#: than those, and still flags the unresolved ones, whose energy grows by orders of
#: magnitude (paper-4.4 at dt = 0.5 s: from 0 to 1e9 J, a billion times m g L).
ENERGY_GROWTH_TOLERANCE = 1e-2


def energy_floor(problem: Problem) -> float:
    """An absolute floor of the energy scale: the strain energy E h A ε²/2 of a uniform
    strain ε = 1e-8 over the plate (a run at rest has no other scale; Newton converges the
    positions to 1e-10 of the plate size, so energies below this are at its level)."""
    mesh = problem.mesh
    return 0.5 * problem.section.membrane_stiffness * mesh.length * mesh.width * 1e-16


class EnergyAudit:
    """The energy balance of a dynamic run, checked after every step (FORMULATION §8).

    The audited energy is ``E = T + Π``: kinetic energy plus the potential the residual is
    the gradient of (every active kernel's energy: membrane, bending, piezoelectric and
    dielectric enthalpy, edge moments; and every dead load's ``s(t) f·(x − x0)``, gravity
    included). Along the exact motion ``dE/dt = ∂Π/∂φ·φ̇`` at the prescribed (electrode)
    potentials and the free ones a circuit branch reaches, ``+ ∂Π/∂V·V̇`` for each source
    between two electrodes (its offset, ``Constraints.offset_forces``) ``+ ∂Π/∂t`` (loads
    that vary in time): that is the external work ``W``,
    booked by the trapezoidal rule. ``D = E − E0 − W`` is then the energy the integrator
    made or lost:

    - ρ∞ = 1 (no numerical dissipation): ``D`` must stay below ``tol · scale``;
    - ρ∞ < 1 (dissipative): energy lost is never regained, so ``D`` must stay below its own
      running minimum plus ``tol · scale``.

    ``scale`` is the largest energy the run has had so far: the peak kinetic energy, the
    largest value or change of any one part of Π (the kernels' energies are zero in the
    reference state, the loads' are measured from the initial one), the external work
    booked in absolute value, and ``energy_floor``. ``tol`` is ENERGY_GROWTH_TOLERANCE.
    """

    def __init__(self, problem: Problem, x0: np.ndarray, rho_inf: float,
                 tol: float = ENERGY_GROWTH_TOLERANCE, damping=None) -> None:
        """``damping``: Rayleigh's C over the Newton unknowns; its dissipation is booked as
        negative work, h v̄ᵀ C v̄ with the step's mean velocity v̄ (the balance of the
        trapezoidal rule, generalized-α at ρ∞ = 1; with ρ∞ < 1 the scheme only removes
        more)."""
        self.p, self.x0 = problem, x0
        self.damping = damping
        self._v_prev: np.ndarray | None = None  # the velocity of the last booked state
        self.dissipative = rho_inf < 1.0
        self.tol = tol
        self.floor = energy_floor(problem)
        self.e0: dict[str, float] | None = None
        self.work = 0.0
        self.work_abs = 0.0
        self.scale = self.floor
        self.d_min = 0.0
        self.reaction: np.ndarray | None = None  # ∂Π/∂φ at the electrodes, last state
        # the potentials whose force ∂Π/∂φ does work: the electrodes a load or a source
        # holds, and the free conductors a circuit branch reaches (their charge moves)
        booked = [d for _, d, _ in problem.voltage_dofs]
        booked.append(np.fromiter(problem.constraints.global_sources, dtype=int))
        booked.append(problem.circuit_dofs)
        self.voltage_dofs = np.unique(np.concatenate(booked)) if booked else \
            np.zeros(0, dtype=int)
        # and the sources between electrodes: ∂Π/∂V_j (the charge the source moves,
        # ``Constraints.offset_forces``) times the change of V_j
        self.offset_keys = problem.constraints.offset_keys
        self.offset_reaction: np.ndarray | None = None
        #: the energy the resistors and the damping have taken out (J), booked per step
        self.dissipated = 0.0
        self.varying = [i for i, load in enumerate(problem.scene.loads)
                        if load.is_time_varying and i in problem.load_vectors]
        self._last: tuple[float, dict[str, float]] | None = None  # (t, parts) last evaluated

    # -- state for checkpoints
    def to_dict(self) -> dict:
        return {"e0": self.e0, "work": self.work, "work_abs": self.work_abs,
                "scale": self.scale, "d_min": self.d_min, "dissipated": self.dissipated,
                "v_prev": None if self._v_prev is None else self._v_prev.tolist(),
                "reaction": None if self.reaction is None else self.reaction.tolist(),
                "offset_reaction": None if self.offset_reaction is None
                else self.offset_reaction.tolist()}

    def restore(self, data: dict) -> None:
        self.e0 = data.get("e0")
        self.work, self.work_abs = float(data["work"]), float(data["work_abs"])
        self.scale, self.d_min = float(data["scale"]), float(data["d_min"])
        self.dissipated = float(data.get("dissipated", 0.0))
        v_prev = data.get("v_prev")
        self._v_prev = None if v_prev is None else np.asarray(v_prev, dtype=float)
        r = data.get("reaction")
        self.reaction = None if r is None else np.asarray(r, dtype=float)
        r = data.get("offset_reaction")
        self.offset_reaction = None if r is None else np.asarray(r, dtype=float)

    def parts_at(self, x: np.ndarray, v: np.ndarray, t: float) -> dict[str, float]:
        """``parts`` of the state at ``t``, reused when the audit has just evaluated them
        (a dynamic run's energy output at a step the audit checked)."""
        if self._last is not None and self._last[0] == t:
            return self._last[1]
        return self.parts(x, v, t)

    def parts(self, x: np.ndarray, v: np.ndarray, t: float) -> dict[str, float]:
        """T and each part of Π at (x, v, t)."""
        p = self.p
        parts: dict[str, float] = {"kinetic": p.kinetic_energy(v)}
        p.element_arrays(x, want_k=False, energies=parts)
        if p.network is not None and p.network.has_capacitors:
            parts["capacitors"] = p.network.capacitor_enthalpy(x)
        scales = p.load_scales(1.0, t)
        for em in p.edge_moments:
            kernel = p.backend["edge_moment"]
            w, _, _ = kernel.element(em.rule_tab, em.rule_wq,
                                     em.params * np.r_[scales[em.load_index], np.ones(8)],
                                     x[p.mech_dofs[em.elements]], None, False, False)
            parts[f"load.{em.load_index}"] = float(np.sum(w))
        for i, vec in p.load_vectors.items():
            parts[f"load.{i}"] = scales[i] * float(vec @ (x - self.x0))
        return parts

    def _reaction(self, x: np.ndarray, lam: np.ndarray, t: float) -> np.ndarray:
        p = self.p
        p.residual_and_jacobian(x, lam, p.load_scales(1.0, t), want_k=False)
        return p.constraints.reduced_force(p._last_full_force, self.voltage_dofs)

    def start(self, x: np.ndarray, v: np.ndarray, lam: np.ndarray, t: float) -> None:
        self.e0 = self.parts(x, v, t)
        self._last = (t, self.e0)
        self._v_prev = v.copy()
        if self.voltage_dofs.size:
            self.reaction = self._reaction(x, lam, t)
        if self.offset_keys:
            self.p.residual_and_jacobian(x, lam, self.p.load_scales(1.0, t), want_k=False)
            self.offset_reaction = self.p.constraints.offset_forces(self.p._last_full_force)

    def _rate(self, v: np.ndarray) -> float:
        """The damping's dissipation rate vᵀ C v (W)."""
        if self.damping is None:
            return 0.0
        u = np.concatenate([v[self.p.free], np.zeros(self.p.n_mult)])
        return float(u @ (self.damping @ u))

    def check(self, t_prev: float, x_prev: np.ndarray, t: float, x: np.ndarray,
              v: np.ndarray, lam: np.ndarray, forces: np.ndarray | None = None) -> str | None:
        """Book the step from (t_prev, x_prev) to (t, x); what is wrong, or None.

        ``forces``: the full force vector ∂Π/∂x of the step's last Newton iteration (within
        the Newton tolerance of the converged state), which saves a residual evaluation for
        the electrodes' reactions; else it is evaluated here."""
        assert self.e0 is not None, "start() first"
        p = self.p
        dw = 0.0
        if self.voltage_dofs.size:
            reaction = (p.constraints.reduced_force(forces, self.voltage_dofs)
                        if forces is not None else self._reaction(x, lam, t))
            assert self.reaction is not None
            dphi = x[self.voltage_dofs] - x_prev[self.voltage_dofs]
            dw += 0.5 * float((self.reaction + reaction) @ dphi)
            self.reaction = reaction
        if self.offset_keys:
            if forces is None:
                p.residual_and_jacobian(x, lam, p.load_scales(1.0, t), want_k=False)
                forces = p._last_full_force
            reaction = p.constraints.offset_forces(forces)
            assert self.offset_reaction is not None
            s0, s1 = p.load_scales(1.0, t_prev), p.load_scales(1.0, t)
            dv = np.array([s1[k] - s0[k] for k in self.offset_keys])
            dw += 0.5 * float((self.offset_reaction + reaction) @ dv)
            self.offset_reaction = reaction
        if self.damping is not None:
            v_prev = self._v_prev if self._v_prev is not None else v
            loss = self._rate(0.5 * (v + v_prev)) * (t - t_prev)
            self.dissipated += loss
            dw -= loss
            self._v_prev = v.copy()
        net = p.network
        if net is not None and net.has_resistors:  # h v̄²/R: what the trapezoidal rule books
            v_mean = net.resistor_incidence @ (0.5 * (x + x_prev))
            self.dissipated += float(net.conductance @ (v_mean * v_mean)) * (t - t_prev)
        if self.varying:
            s0, s1 = p.load_scales(1.0, t_prev), p.load_scales(1.0, t)
            mid = 0.5 * (x + x_prev) - self.x0
            for i in self.varying:
                dw += (s1[i] - s0[i]) * float(p.load_vectors[i] @ mid)
        self.work += dw
        self.work_abs += abs(dw)
        parts = self.parts(x, v, t)
        self._last = (t, parts)
        energy = sum(parts.values())
        if not np.isfinite(energy):
            return "energy audit: the energy is not finite"
        change = max(max(abs(val), abs(val - self.e0.get(k, 0.0))) for k, val in parts.items())
        self.scale = max(self.scale, parts["kinetic"], change, self.work_abs + self.floor)
        d = energy - sum(self.e0.values()) - self.work
        base = self.d_min if self.dissipative else 0.0
        self.d_min = min(self.d_min, d)
        if d - base > self.tol * self.scale:
            kind = ("rho_inf < 1: energy once lost may not come back" if self.dissipative
                    else "rho_inf = 1: energy is conserved")
            return (f"energy audit: the energy grew by {d - base:.3g} J beyond the external "
                    f"work booked ({self.work:.3g} J), more than {self.tol:g} of the run's "
                    f"energy scale {self.scale:.3g} J ({kind}); the time step does not resolve "
                    "the motion (try a smaller dt)")
        return None


def dynamic_state_problem(problem: Problem, x: np.ndarray, x_prev: np.ndarray,
                          v: np.ndarray, lam: np.ndarray,
                          normals: tuple[np.ndarray, np.ndarray] | None = None) -> str | None:
    """A non-finite state or an inverted (collapsed or folded) element after a time step
    (``normals``: as ``inverted_element``'s)."""
    for name, arr in (("positions/potentials", x), ("velocities", v), ("multipliers", lam)):
        if not np.all(np.isfinite(arr)):
            return f"non-finite state: the {name} contain NaN or Inf"
    return inverted_element(problem, x, x_prev, "time step", "use a smaller dt", normals)
