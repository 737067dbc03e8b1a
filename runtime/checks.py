"""Checks of a state or a set-up that turn a would-be garbage result into a clear error:
inverted (collapsed or folded) elements, rigid-body motion no bc holds."""

from __future__ import annotations

import numpy as np

from .problem import Problem

#: a converged state whose area stretch sqrt(det a_ab) (= |r_x × r_y|) falls below this at a
#: Gauss point is a collapsed (inverted) element, not a result
MIN_AREA_STRETCH = 1e-3


def gauss_normals(problem: Problem, x: np.ndarray) -> np.ndarray:
    """``n = r_x × r_y`` at every element's Gauss points: shape (elements, points, 3)."""
    e = x[problem.mech_dofs].reshape(-1, 12, 3)
    tab = problem.rule.tab
    rx = tab[:, 1, :] @ e  # (points, 12) @ (elements, 12, 3): batched BLAS, not einsum
    ry = tab[:, 2, :] @ e
    return np.cross(rx, ry)


def inverted_element(problem: Problem, x: np.ndarray, x_prev: np.ndarray,
                     step: str = "load step", remedy: str = "use more steps") -> str | None:
    """What is wrong, naming the element, when the state ``x`` is collapsed or folded.

    Collapsed: |n| = sqrt(det a_ab) ≤ MIN_AREA_STRETCH at a Gauss point (stretch → 0; a
    Green–Lagrange material does not resist that). Folded: n turned against its direction
    in the previous converged state ``x_prev`` (n·n_prev ≤ 0; a load step cannot
    legitimately turn a material element by 90° or more).
    """
    n = gauss_normals(problem, x)
    n_prev = gauss_normals(problem, x_prev)
    area = np.linalg.norm(n, axis=2)
    turn = (n * n_prev).sum(axis=2)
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
    free_mech = np.zeros((p.mesh.n_nodes, p.ndpn), dtype=bool)
    free_mech.reshape(-1)[p.free] = True
    if (~free_mech[:, :9]).all(axis=1).any():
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
    q = x.reshape(p.mesh.n_nodes, p.ndpn)[:, :9].reshape(-1, 3, 3)  # r, r_x, r_y per node
    size = max(p.mesh.length, p.mesh.width)
    columns, basis, norms = [], [], []
    for j in range(6):
        e = np.eye(3)[j % 3]
        mode = np.zeros((p.mesh.n_nodes, p.ndpn))
        mode[:, :9] = (np.concatenate([e, 0 * e, 0 * e]) if j < 3
                       else np.cross(e, q).reshape(-1, 9) / size)
        v = mode.ravel()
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
    mesh, m = problem.mesh, problem.material
    return 0.5 * m.young * problem.scene.plate.thickness * mesh.length * mesh.width * 1e-16


class EnergyAudit:
    """The energy balance of a dynamic run, checked after every step (FORMULATION §8).

    The audited energy is ``E = T + Π``: kinetic energy plus the potential the residual is
    the gradient of (every active kernel's energy: membrane, bending, piezoelectric and
    dielectric enthalpy, edge moments; and every dead load's ``s(t) f·(x − x0)``, gravity
    included). Along the exact motion ``dE/dt = ∂Π/∂φ·φ̇`` at the prescribed (electrode)
    potentials ``+ ∂Π/∂t`` (loads that vary in time): that is the external work ``W``,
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

    def __init__(self, problem: Problem, mass, x0: np.ndarray, rho_inf: float,
                 tol: float = ENERGY_GROWTH_TOLERANCE) -> None:
        self.p, self.M, self.x0 = problem, mass, x0
        self.dissipative = rho_inf < 1.0
        self.tol = tol
        self.floor = energy_floor(problem)
        self.e0: dict[str, float] | None = None
        self.work = 0.0
        self.work_abs = 0.0
        self.scale = self.floor
        self.d_min = 0.0
        self.reaction: np.ndarray | None = None  # ∂Π/∂φ at the electrodes, last state
        self.voltage_dofs = (np.concatenate([d for _, d in problem.voltage_dofs])
                             if problem.voltage_dofs else np.zeros(0, dtype=int))
        self.varying = [i for i, load in enumerate(problem.scene.loads)
                        if load.is_time_varying and i in problem.load_vectors]

    # -- state for checkpoints
    def to_dict(self) -> dict:
        return {"e0": self.e0, "work": self.work, "work_abs": self.work_abs,
                "scale": self.scale, "d_min": self.d_min,
                "reaction": None if self.reaction is None else self.reaction.tolist()}

    def restore(self, data: dict) -> None:
        self.e0 = data.get("e0")
        self.work, self.work_abs = float(data["work"]), float(data["work_abs"])
        self.scale, self.d_min = float(data["scale"]), float(data["d_min"])
        r = data.get("reaction")
        self.reaction = None if r is None else np.asarray(r, dtype=float)

    def parts(self, x: np.ndarray, v: np.ndarray, t: float) -> dict[str, float]:
        """T and each part of Π at (x, v, t)."""
        p = self.p
        parts: dict[str, float] = {"kinetic": 0.5 * float(v @ (self.M @ v))}
        p.element_arrays(x, want_k=False, energies=parts)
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
        return p._last_full_force[self.voltage_dofs].copy()

    def start(self, x: np.ndarray, v: np.ndarray, lam: np.ndarray, t: float) -> None:
        self.e0 = self.parts(x, v, t)
        if self.voltage_dofs.size:
            self.reaction = self._reaction(x, lam, t)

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
            reaction = (forces[self.voltage_dofs].copy() if forces is not None
                        else self._reaction(x, lam, t))
            assert self.reaction is not None
            dphi = x[self.voltage_dofs] - x_prev[self.voltage_dofs]
            dw += 0.5 * float((self.reaction + reaction) @ dphi)
            self.reaction = reaction
        if self.varying:
            s0, s1 = p.load_scales(1.0, t_prev), p.load_scales(1.0, t)
            mid = 0.5 * (x + x_prev) - self.x0
            for i in self.varying:
                dw += (s1[i] - s0[i]) * float(p.load_vectors[i] @ mid)
        self.work += dw
        self.work_abs += abs(dw)
        parts = self.parts(x, v, t)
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
                          v: np.ndarray, lam: np.ndarray) -> str | None:
    """A non-finite state or an inverted (collapsed or folded) element after a time step."""
    for name, arr in (("positions/potentials", x), ("velocities", v), ("multipliers", lam)):
        if not np.all(np.isfinite(arr)):
            return f"non-finite state: the {name} contain NaN or Inf"
    return inverted_element(problem, x, x_prev, "time step", "use a smaller dt")
