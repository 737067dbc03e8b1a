"""A scene turned into numbers: mesh, unknowns, loads, and assembly of residual and Jacobian.

Unknowns per node: the coordinates of the fields the scene has (``dofs.DofMap``, from the
generated catalog: the position field's r, r_x, r_y and, where the electric field is
simulated, φ, φ_x, φ_y), interleaved node by node so the matrix stays banded. Fixed
coordinates (clamps, pins, the in-plane model's out-of-plane coordinates, electrode
potentials) are eliminated; joints held by Lagrange multipliers add rows.

What holds the unknowns (supports, prescribed potentials, joints) is ``constraints.py``.
Every force and Jacobian entry comes from a generated kernel or a constant generated
integral (mass matrix, load vectors); this module only gathers, scales and scatters.
"""

from __future__ import annotations

import os
import time
from collections import defaultdict
from collections.abc import Callable, Collection
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sps

from ..errors import SceneError
from ..generated import catalog, shape
from ..physics.effects import EFFECTS as PLANNER_EFFECTS
from ..physics.effects import LAMINATE_KERNELS, EffectPlan, plan_effects
from ..physics.section import Section
from ..scene.schema import Load, Scene
from .circuits import Network
from .constraints import Constraints, Tie
from .dofs import DofMap
from .kernels import (
    EFFECT_INFO,
    LAMINATE_INFO,
    Backend,
    CKernel,
    EffectInfo,
    KernelError,
    ScatterPlan,
    load_backend,
)
from .mesh import PlateMesh
from .quadrature import area_rule, edge_rule

#: a node's mechanical coordinates along the normal (uz, rx_z, ry_z): the in-plane model's
#: eliminated unknowns
OUT_OF_PLANE = tuple(catalog.FIELDS["mechanical"].index(c)
                     for c in catalog.OUT_OF_PLANE["mechanical"])


# elements per kernel call when K is assembled, so that a chunk's K (64 × 48² doubles for 4.1,
# 1.2 MB) is still in the cache when it is scattered. Residual + Jacobian of 4.1 at 40×40,
# ms (kernels + the rest): all 1600 elements at once 21.7 (16.2 + 5.5); chunks of 16: 19.4;
# 32: 17.8; 64: 18.0 (13.8 + 4.3); 128: 18.4; 256: 18.3
ASSEMBLY_CHUNK = 64


#: every kernel's description, the single-layer and the laminate ones
KERNEL_INFO: dict[str, EffectInfo] = {**EFFECT_INFO, **LAMINATE_INFO}
#: an effect's share of the stored energy (FORMULATION §8): elastic, and the dielectric
#: enthalpy whose negative is the electric energy
ELASTIC_EFFECTS = ("membrane", "bending", "membrane_bending")


@dataclass(frozen=True)
class KernelCall:
    """One generated kernel evaluated on the elements: for ``effect`` (of the plan), with
    ``params``, reading the potential fields ``fields`` as its e_E (in that order), its
    unknowns at ``index`` among an element's (mechanical, then each potential field's)."""

    kernel: str
    effect: str
    params: np.ndarray
    fields: tuple[str, ...]
    index: slice | np.ndarray
    layer: str = ""  # the piezoelectric layer of a per-layer call

    @property
    def info(self) -> EffectInfo:
        return KERNEL_INFO[self.kernel]


@dataclass
class EdgeMomentLoad:
    load_index: int
    elements: np.ndarray
    rule_tab: np.ndarray
    rule_wq: np.ndarray
    params: np.ndarray  # with m = 1 N (per unit length); scaled by the load's value


def sine(load: Load, t: float) -> float:
    return load.amplitude * np.sin(2 * np.pi * load.frequency * t + (load.phase or 0.0))


#: bytes of set-up memory per upper-triangle pair of an element matrix: the scatter plan
#: builds about eight int64 arrays of that length (the pairs, their keys, the sort) before it
#: keeps one; the CSR matrix and the kernels' output arrays come on top
SETUP_BYTES_PER_PAIR = 80


def available_memory() -> int | None:
    """Bytes of memory available to this process (Linux MemAvailable), or None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def setup_memory(n_elements: int, nd: int) -> int:
    """Estimated bytes the set-up of a mesh of ``n_elements`` with ``nd`` element unknowns
    needs at its peak (the scatter plan; see SETUP_BYTES_PER_PAIR)."""
    return n_elements * (nd * (nd + 1) // 2) * SETUP_BYTES_PER_PAIR


def check_memory(n_elements: int, nd: int) -> None:
    """Refuse, with the estimate, a mesh whose set-up would not fit in memory."""
    need, have = setup_memory(n_elements, nd), available_memory()
    if have is not None and need > have:
        fit = max(1, int(n_elements * have / need))
        raise SceneError("plate.mesh", f"{n_elements} elements with {nd} unknowns each need "
                         f"about {need / 1e9:.3g} GB of memory to set up; "
                         f"{have / 1e9:.3g} GB are available",
                         f"a coarser mesh (about {fit} elements fit)")


class Problem:
    """Everything a solver needs about one scene, computed once."""

    def __init__(self, scene: Scene, backend: str | None = None, fused: bool = True,
                 globals_: tuple[tuple[str, str], ...] = (), ties: tuple[Tie, ...] = (),
                 prescribed_globals: dict[str, float] | None = None) -> None:
        """``globals_`` (name, field), ``ties`` and ``prescribed_globals``: global unknowns
        and the coordinates tied to them (``constraints.Tie``), e.g. conductors."""
        self.scene = scene
        self.plan: EffectPlan = plan_effects(scene)
        self.backend: Backend = load_backend(backend)
        self.mesh = PlateMesh.from_plate(scene.plate)
        assert self.plan.section is not None
        self.section: Section = self.plan.section
        #: the material of a single-layer section (None for a laminate)
        self.material = self.section.single
        mesh = self.mesh
        self.electric = self.plan.electric
        #: the potential fields, bottom to top: "electric", or one per piezoelectric layer
        self.elec_fields = self.section.fields if self.electric else ()
        #: the conductors of the scene's electrodes (None without [[electrode]]): one global
        #: unknown each, the layers' potentials between them tied (electrodes.py)
        self.wiring = None
        if scene.electrodes and self.electric:
            from .electrodes import conductors

            self.wiring = conductors(scene, mesh)
            globals_ = (*globals_, *self.wiring.globals_(self.elec_fields[0]))
        self.dofs = DofMap(mesh.n_nodes, mesh.elements, ("mechanical", *self.elec_fields),
                           globals_)
        self.global_sources: dict[str, str] = {}
        self.held_against: dict = {}
        if self.wiring is not None:
            from .electrodes import wire

            self.wiring = wire(scene, mesh, self.dofs, self.section, self.wiring)
            ties = (*ties, *self.wiring.ties)
            prescribed_globals = {**self.wiring.prescribed, **(prescribed_globals or {})}
            self.global_sources = dict(self.wiring.sources)
            self.held_against = dict(self.wiring.against)
        self.ndpn = self.dofs.per_node
        # before any big array: the element unknowns are the nodes' per-node coordinates
        check_memory(mesh.n_elements, catalog.NODES_PER_ELEMENT * self.ndpn)
        self.n_full = self.dofs.size
        self.kernel_seconds: dict[str, float] = defaultdict(float)
        self._kernel_buffers: dict[tuple[str, bool, int], tuple[np.ndarray, ...]] = {}

        self.mech_dofs = self.dofs.element_dofs("mechanical")
        self.mech_dofs32 = np.ascontiguousarray(self.mech_dofs, dtype=np.int32)  # C helpers
        #: each potential field's element coordinates (n_elem, 12)
        self.layer_dofs = {f: self.dofs.element_dofs(f) for f in self.elec_fields}
        self.elec_dofs = np.concatenate([self.layer_dofs[f] for f in self.elec_fields], axis=1) \
            if self.electric else None
        self.n_mech = self.mech_dofs.shape[1]  # e_P, per element
        self.elem_dofs = self.mech_dofs if not self.electric else \
            np.concatenate([self.mech_dofs, self.elec_dofs], axis=1)
        self.nd = self.elem_dofs.shape[1]
        self._elem_dofs32 = np.ascontiguousarray(self.elem_dofs, dtype=np.int32)

        self.rule = area_rule(scene.plate.quadrature, mesh.dx, mesh.dy)
        self.params = self._kernel_params()
        #: the kernels effect by effect (energies are reported per effect), and what one
        #: assembly calls (fused where a fused kernel covers exactly the same energy)
        self.calls = self._laminate_calls() if self.plan.laminate else self._single_calls()
        self.assembly_calls = self._fused_calls(fused)
        self.element_kernels = tuple(dict.fromkeys(c.kernel for c in self.assembly_calls))
        self._setup_constraints(ties, prescribed_globals)
        self._setup_circuit()
        self._setup_loads()
        self._setup_pattern()
        self.mass_full = self._mass_matrix() if "inertia" in self.plan.effects else None
        self._reference_nodal = self.mesh.reference_coordinates()
        self._fast_residual = self._make_fast_residual()

    # ------------------------------------------------------------------ set-up
    def _kernel_params(self) -> dict[str, np.ndarray]:
        """Each single-layer kernel's parameter vector, in the order its catalogue entry
        names them (a laminate's: empty; its calls carry their own)."""
        m, h = self.material, self.scene.plate.thickness
        if m is None:
            return {}
        values = {"h": h, "young": m.young, "poisson": m.poisson, "d31": m.d31, "d32": m.d32,
                  "rel_permittivity": m.rel_permittivity}
        return {name: np.array([values[p] for p in info.params], dtype=float)
                for name, info in EFFECT_INFO.items()
                if name != "edge_moment" and all(values.get(p) is not None for p in info.params)}

    def _index(self, info: EffectInfo, fields: tuple[str, ...]) -> slice | np.ndarray:
        """Where a kernel's unknowns (e_P if it reads them, then ``fields``' e_E) sit
        among an element's: a slice when they are contiguous."""
        width = catalog.NODES_PER_ELEMENT * len(catalog.FIELDS["electric"])  # per field
        parts = [np.arange(self.n_mech)] if info.mech else []
        for f in fields:
            start = self.n_mech + self.elec_fields.index(f) * width
            parts.append(np.arange(start, start + width))
        index = np.concatenate(parts)
        if np.all(np.diff(index) == 1):
            return slice(int(index[0]), int(index[-1]) + 1)
        return index

    def _single_calls(self) -> tuple[KernelCall, ...]:
        calls = []
        for effect in self.plan.effects:
            for kernel in PLANNER_EFFECTS[effect].kernels:
                info = EFFECT_INFO[kernel]
                fields = ("electric",) if info.elec else ()
                calls.append(KernelCall(kernel, effect, self.params[kernel], fields,
                                        self._index(info, fields)))
        return tuple(calls)

    def _laminate_calls(self) -> tuple[KernelCall, ...]:
        """The laminate kernels of the plan's effects: the section's A, B, D once, the
        coupling and dielectric once per piezoelectric layer (piezo_bending only for a
        layer off the reference surface)."""
        section, calls = self.section, []
        for effect in self.plan.effects:
            for kernel in LAMINATE_KERNELS.get(effect, ()):
                info = LAMINATE_INFO[kernel]
                if not info.elec:
                    params = np.array([section.constants[p] for p in info.params])
                    calls.append(KernelCall(kernel, effect, params, (), self._index(info, ())))
                    continue
                for layer in section.piezo:
                    if kernel == "piezo_bending" and not section.off_reference(layer):
                        continue
                    params = np.array([layer.constants[p] for p in info.params])
                    fields = (layer.field,)
                    calls.append(KernelCall(kernel, effect, params, fields,
                                            self._index(info, fields), layer.name))
        return tuple(calls)

    def _fused_calls(self, fused: bool) -> tuple[KernelCall, ...]:
        """What one assembly calls: a fused kernel when it computes exactly the energy of
        the calls it replaces (same force and Jacobian, one contraction instead of
        several), else the calls one by one."""
        if not fused:
            return self.calls
        if not self.plan.laminate:
            active = tuple(c.kernel for c in self.calls)
            for name, info in EFFECT_INFO.items():
                if info.fused and set(info.components) == set(active):
                    return (KernelCall(name, "+".join(info.components), self.params[name],
                                       ("electric",) if info.elec else (),
                                       self._index(info, ("electric",) if info.elec else ())),)
            return self.calls
        return self._fused_laminate_calls()

    def _fused_laminate_calls(self) -> tuple[KernelCall, ...]:
        """laminate_coupled (one piezoelectric layer) or laminate_coupled2 (the bottom two)
        in place of the section's and those layers' calls, when membrane, bending, piezo
        and dielectric are all on. An inactive part inside the fused kernel gets zero
        parameters (B when membrane_bending is off, z̄ when the layer's piezo_bending is),
        so the fused energy is exactly the sum of the calls it replaces."""
        section = self.section
        needed = {"membrane", "bending", "piezo", "dielectric"}
        if not needed <= set(self.plan.effects) or not section.piezo:
            return self.calls
        fused_layers = section.piezo[:2]
        name = "laminate_coupled" if len(fused_layers) == 1 else "laminate_coupled2"
        info = LAMINATE_INFO[name]
        values = dict(section.constants)
        if "membrane_bending" not in self.plan.effects:
            values.update({k: 0.0 for k in values if k.startswith("B")})
        for k, layer in enumerate(fused_layers):
            suffix = "" if k == 0 else f"_{k + 1}"
            for p, v in layer.constants.items():
                values[p + suffix] = 0.0 if (p == "zbar" and not section.off_reference(layer)) \
                    else v
        params = np.array([values[p] for p in info.params])
        fields = tuple(layer.field for layer in fused_layers)
        replaced = {layer.name for layer in fused_layers}
        rest = tuple(c for c in self.calls if c.effect not in needed | {"membrane_bending"}
                     or (c.layer and c.layer not in replaced))
        return (KernelCall(name, "+".join(info.components), params, fields,
                           self._index(info, fields)), *rest)

    def reference_state(self) -> np.ndarray:
        x = np.zeros(self.n_full)
        x[self.dofs.node_dofs("mechanical")] = self.mesh.reference_coordinates()
        return x

    def _setup_constraints(self, ties: tuple[Tie, ...],
                           prescribed_globals: dict[str, float] | None) -> None:
        """Supports, prescribed potentials, ties and joints (``constraints.Constraints``),
        and which free unknowns are potentials and which slopes (for Newton's per-field
        test)."""
        c = self.constraints = Constraints(self.scene, self.mesh, self.dofs, self.plan.in_plane,
                                           self.reference_state(), ties, prescribed_globals,
                                           self.global_sources, self.held_against)
        self.fixed, self.free, self.full_to_free = c.fixed, c.free, c.full_to_free
        self.voltage_dofs = c.voltage_dofs
        self.joint_dofs, self.joint_targets, self.n_mult = c.joint_dofs, c.joint_targets, c.n_mult
        is_elec = np.zeros(self.n_full, dtype=bool)
        for f in self.elec_fields:
            is_elec |= self.dofs.mask(f)
        self.is_electric_dof = is_elec
        self.free_is_electric = is_elec[self.free]
        # each free unknown's time order (its field's, from the catalog): 2 with inertia,
        # 0 algebraic; the integrator splits the unknowns by it
        self.free_time_order = self.dofs.time_order()[self.free]
        # the position's slope vectors r_x, r_y: dimensionless, judged against 1 by Newton
        slopes = np.zeros(self.n_full, dtype=bool)
        for direction in ("x", "y"):
            for value in ("ux", "uy", "uz"):
                slopes[self.dofs.dofs(np.arange(self.mesh.n_nodes),
                                      catalog.ALONG[direction][value])] = True
        self.free_is_slope = slopes[self.free]
        self._increment_scale: np.ndarray | None = None  # increment_scales', made once

    def _setup_circuit(self) -> None:
        """The resistors and capacitors (``circuits.Network``; None without them), the
        capacitors' constant matrix over the Newton unknowns, and the free unknowns the
        branches reach (``circuit_dofs``)."""
        self.network: Network | None = None
        self._capacitor_k: sps.csr_matrix | None = None
        self._last_circuit_force = np.zeros(self.n_full)
        #: the full coordinates of the free unknowns whose rows the branches touch: the
        #: conductors they connect or, for a conductor a source holds against another,
        #: the one it follows (its charge moves through them)
        self.circuit_dofs = np.zeros(0, dtype=int)
        if self.wiring is None or not self.wiring.branches:
            return
        self.network = Network(self.wiring, self.dofs, self.n_full)
        reached = (self.network.incidence @ self.constraints.full_reduction()).tocsr()
        self.circuit_dofs = self.free[np.unique(reached.indices)]
        if self.network.has_capacitors:
            self._capacitor_k = self.to_unknowns(self.network.capacitor_matrix)

    def to_unknowns(self, matrix: sps.spmatrix) -> sps.csr_matrix:
        """A matrix over the full coordinates on the Newton unknowns (the free coordinates,
        then the multipliers): Tᵀ A T with T the full reduction (``Constraints``), so
        terms on a tied coordinate (a conductor a source holds against another) reach its
        master."""
        t = self.constraints.full_reduction()
        out = (t.T @ matrix @ t).tocsr()
        if self.n_mult:
            out = sps.block_diag([out, sps.csr_matrix((self.n_mult, self.n_mult))],
                                 format="csr")
        out.sort_indices()
        return out

    def reduce(self, full: np.ndarray) -> np.ndarray:
        """A force over the full coordinates on the Newton unknowns, Tᵀ f (0 on the
        multipliers): the tied coordinates' entries onto their masters."""
        out = np.concatenate([full[self.free], np.zeros(self.n_mult)])
        if self._n_tied:
            out[:self.free.size] += self._tied_to_free @ full[self.constraints.dependent]
        return out

    @cached_property
    def potential_per_strain(self) -> float:
        """h |ē31| / χ̄33: the potential (V) a unit membrane strain induces (open circuit);
        1 V for a material without coupling (d31 = d32 = 0: no strain induces any)."""
        return self.section.potential_per_strain()

    def increment_scales(self, x: np.ndarray, lam: np.ndarray | None = None) -> np.ndarray:
        """The size below which an increment of each unknown (the free ones, then the
        multipliers) does not matter, per field: positions (m) the plate size, slopes
        (dimensionless) 1, potentials (V) the larger of |φ| and the potential a unit membrane
        strain induces (h ē31/χ̄33), multipliers (N) the larger of |λ| and ``force_scale``.
        Newton's convergence test and its line search measure increments in these units."""
        if self._increment_scale is None:  # once: the size on positions, 1 on slopes
            size = max(self.mesh.length, self.mesh.width)
            self._increment_scale = np.concatenate(
                [np.where(self.free_is_slope, 1.0, size), np.ones(self.n_mult)])
            self._free_electric = np.flatnonzero(self.free_is_electric)
        scale = self._increment_scale.copy()
        if self._free_electric.size:
            phi = x[self.free[self._free_electric]]
            scale[self._free_electric] = max(np.max(np.abs(phi), initial=0.0),
                                             self.potential_per_strain)
        if self.n_mult:
            scale[self.free.size:] = max(np.max(np.abs(lam), initial=0.0)
                                         if lam is not None else 0.0, self.force_scale)
        return scale

    def increment_converged(self, d: np.ndarray, x: np.ndarray, tol: float,
                            lam: np.ndarray | None = None) -> bool:
        """Newton increments ``d`` (the free unknowns, then the multipliers; a shorter
        ``d`` covers the free unknowns only) below ``tol`` per field
        (``increment_scales``): a strain error of about tol in every field."""
        scale = self.increment_scales(x, lam)[:d.size]
        # NaN compares False: a non-finite increment is never converged
        return bool(np.all(np.abs(d) <= tol * scale))

    @cached_property
    def force_scale(self) -> float:
        """A force (N) below which a multiplier's change does not matter: E h L · 1e-6, the
        membrane force of a micro-strain across the plate."""
        size = max(self.mesh.length, self.mesh.width)
        return self.section.membrane_stiffness * size * 1e-6

    @property
    def n_unknowns(self) -> int:
        return self.free.size + self.n_mult

    def unknown_counts(self) -> dict[str, int]:
        return {"mechanical": int((~self.free_is_electric).sum()),
                "electrical": int(self.free_is_electric.sum()), "multipliers": self.n_mult}

    def _setup_loads(self) -> None:
        """Per load: a constant generalized-force vector for unit value, or an edge moment."""
        mesh = self.mesh
        self.load_vectors: dict[int, np.ndarray] = {}
        self.edge_moments: list[EdgeMomentLoad] = []
        area = shape.area_vector(mesh.dx, mesh.dy)
        for i, load in enumerate(self.scene.loads):
            vec = np.zeros(self.n_full)
            key = f"load.{i}"
            if load.kind == "surface_charge":
                elems = mesh.select_elements(load.region, f"{key}.region")
                # Π contains +W_q = +∫ q φ dA: its gradient enters the residual with + sign
                dofs = self.layer_dofs[self.constraints.field_of(load.layer)][elems]
                np.add.at(vec, dofs, np.broadcast_to(area, (elems.size, area.size)))
            elif load.kind == "base_acceleration":
                # relative coordinates q = q_rel + r u_b: M q̈_rel + f = −M r a_b exactly
                # (FORMULATION §15), a dead inertial force −ρh a_b per unit value
                e = np.asarray(load.direction, dtype=float)
                per_elem = self._mass_per_area() * np.kron(area, e)
                np.add.at(vec, self.mech_dofs, np.broadcast_to(per_elem, self.mech_dofs.shape))
            elif load.kind == "gravity":
                g = np.asarray(load.g, dtype=float)
                per_elem = -self._mass_per_area() * np.kron(area, g)  # V_g = −e_Pᵀ Q_g
                np.add.at(vec, self.mech_dofs, np.broadcast_to(per_elem, self.mech_dofs.shape))
            elif load.kind in ("edge_traction", "edge_force"):
                elems, edge = mesh.edge_elements(load.at, f"{key}.at")
                edge_len = mesh.length if edge in ("eta0", "eta1") else mesh.width
                if load.kind == "edge_traction":
                    line = np.asarray(load.traction, dtype=float) * self.section.thickness
                else:
                    line = np.asarray(load.force, dtype=float) / edge_len
                ev = shape.edge_vector(edge, mesh.dx, mesh.dy)
                np.add.at(vec, self.mech_dofs[elems],
                          np.broadcast_to(-np.kron(ev, line), (elems.size, self.n_mech)))
            elif load.kind == "point_force":
                nodes = mesh.select_nodes(load.at, f"{key}.at")
                for c, value in enumerate(("ux", "uy", "uz")):
                    vec[self.dofs.dofs(nodes, value)] -= load.force[c]
            elif load.kind == "edge_moment":
                self.edge_moments.append(self._edge_moment(i, load))
                continue
            elif load.kind == "voltage":
                continue  # prescribed potentials, see constraints.py
            else:  # pragma: no cover - the scene loader rejects unknown kinds
                raise SceneError(f"{key}.kind", f"unknown load kind {load.kind!r}")
            self.load_vectors[i] = vec

    def _mass_per_area(self) -> float:
        if self.section.mass_per_area is None:
            key = "material.density" if not self.scene.layers else "layer"
            raise SceneError(key, "inertia and gravity need the density of every material",
                             "density > 0 kg/m^3")
        return self.section.mass_per_area

    def _edge_moment(self, i: int, load: Load) -> EdgeMomentLoad:
        mesh = self.mesh
        elems, edge = mesh.edge_elements(load.at, f"load.{i}.at")
        edge_len = mesh.length if edge in ("eta0", "eta1") else mesh.width
        # the slope perpendicular to the edge in the reference: r_x for x-edges, r_y for y-edges
        cx, cy = (1.0, 0.0) if edge in ("xi0", "xi1") else (0.0, 1.0)
        t0 = np.array([cx, cy, 0.0])
        axis = np.asarray(load.axis, dtype=float)
        if abs(axis @ t0) > 1e-9:
            raise SceneError(f"load.{i}.axis", "a bending moment's axis must be perpendicular "
                             f"to the edge's normal slope {tuple(t0)}",
                             "an axis along the edge or the plate normal")
        b0 = np.cross(axis, t0)
        rule = edge_rule(edge, max(self.scene.plate.quadrature, 2), mesh.dx, mesh.dy)
        params = np.array([1.0 / edge_len, cx, cy, *t0, *b0])
        return EdgeMomentLoad(i, elems, shape.edge_slope_table(edge, rule.xi, rule.eta), rule.wq,
                              params)

    def _setup_pattern(self) -> None:
        """CSR pattern of the free unknowns (+ multipliers) and the scatter plan, once.

        The element matrices are symmetric: only their upper triangles are scattered, into
        the upper entry (i <= j) of each global pair, and the lower entries are mirrored.
        """
        # assembly numbering: the free unknowns, then the tied coordinates (reduced by
        # T after the scatter); without ties that is the free unknowns alone
        n_free, tied = self.free.size, self.constraints.dependent
        self._assembly_index = self.full_to_free.copy()
        self._assembly_index[tied] = n_free + np.arange(tied.size)
        self._n_tied = tied.size
        loc = self._assembly_index[self.elem_dofs]  # (n_elem, nd)
        n, nd = n_free + tied.size + self.n_mult, self.nd
        a, b = np.triu_indices(nd)
        gi, gj = loc[:, a], loc[:, b]
        keep = (gi >= 0) & (gj >= 0)
        lo = np.minimum(gi, gj)[keep].astype(np.int64)
        hi = np.maximum(gi, gj)[keep].astype(np.int64)
        # joint rows: Φ_q has a 1 at (multiplier, dof) and its transpose; multipliers come
        # after the free unknowns, so (dof, multiplier) is the upper entry
        jr = n_free + tied.size + np.arange(self.n_mult)
        jc = self._assembly_index[self.joint_dofs]
        upper_keys, inverse = np.unique(np.concatenate([lo * n + hi, jc * n + jr]),
                                        return_inverse=True)
        ui, uj = upper_keys // n, upper_keys % n
        off = ui != uj
        keys = np.concatenate([upper_keys, uj[off] * n + ui[off]])  # + the lower mirrors
        if keys.size >= 2**31:
            raise SceneError("plate.mesh", f"{keys.size} Newton-matrix entries (the CSR "
                             "indices are 32-bit)", "a coarser mesh")
        order = np.argsort(keys)
        position = np.empty(keys.size, dtype=np.int64)  # CSR data position of each key
        position[order] = np.arange(keys.size)
        upper_pos = position[:upper_keys.size]
        mirror_of = np.full(upper_keys.size, -1, dtype=np.int64)
        mirror_of[off] = position[upper_keys.size:]
        n_kept = lo.size
        k_map = np.full(keep.shape, -1, dtype=np.int32)
        k_map[keep] = upper_pos[inverse[:n_kept]]
        # local pairs no element keeps (the z rows of the in-plane model: 44 % on 4.1) are
        # left out of the scatter loop altogether
        used = keep.any(axis=0)
        self._scatter = ScatterPlan(local=(a * nd + b)[used].astype(np.int32),
                                    map=np.ascontiguousarray(k_map[:, used]))
        # the strictly lower entries and the upper ones they mirror, in CSR order
        lower, mirrored = mirror_of[off], upper_pos[off]
        by_row = np.argsort(lower)
        self._mirror = (lower[by_row].astype(np.int32), mirrored[by_row].astype(np.int32))
        # an edge moment's K (e_P only) on its elements
        nm = self.n_mech
        mech = used & (b < nm)
        self._edge_plans = [ScatterPlan(local=(a[mech] * nm + b[mech]).astype(np.int32),
                                        map=np.ascontiguousarray(k_map[em.elements][:, mech]))
                            for em in self.edge_moments]
        joints = inverse[n_kept:]
        self._joint_positions = np.concatenate([upper_pos[joints], mirror_of[joints]])
        self._joint_values = np.ones(2 * self.n_mult)
        sorted_keys = keys[order]
        self._nnz = keys.size
        self._indices = (sorted_keys % n).astype(np.int32)
        self._indptr = np.searchsorted(sorted_keys // n, np.arange(n + 1)).astype(np.int32)
        # fill-reducing order of the unknowns: nodes by nested dissection, multipliers last
        # (also on small meshes: on 4.4 at 6×6 it beat SuperLU's minimum degree by 20 %)
        nodes = self.mesh.nested_dissection()
        full = (nodes[:, None] * self.ndpn + np.arange(self.ndpn)).ravel()  # node by node
        full = np.concatenate([full, self.dofs.nodal_size + np.arange(len(self.dofs.globals))])
        order = self.full_to_free[full]  # global unknowns (coupling many nodes) near the end
        self.ordering: np.ndarray | None = np.concatenate(
            [order[order >= 0], self.free.size + np.arange(self.n_mult)])
        self._n_assembled = n
        if tied.size:  # T with the multipliers: [free, tied, multipliers] <- [free, mult]
            t = self.constraints.reduction()
            self._reduction = sps.block_diag([t, sps.identity(self.n_mult)], format="csr") \
                if self.n_mult else t
            self._reduction_t = self._reduction.T.tocsr()
            # Tᵀ's block that carries the tied coordinates' forces onto the free masters
            self._tied_to_free = self._reduction_t[:self.free.size, self.free.size:
                                                   self.free.size + self._n_tied].tocsr()

    def _mass_matrix(self) -> np.ndarray:
        """Element mass matrix ρ h ∫ S_Pᵀ S_P dA (on e_P), exact, constant."""
        m12 = self._mass_per_area() * shape.mass_pattern(self.mesh.dx, self.mesh.dy)
        return np.kron(m12, np.eye(3))

    # ------------------------------------------------------------------ evaluation
    def prescribed(self, x: np.ndarray, scales: dict[int, float]) -> np.ndarray:
        """Set electrode potentials for the loads' current values (in place, and return)."""
        return self.constraints.apply(x, scales)

    def load_scales(self, factor: float, t: float | None = None,
                    only: set[int] | None = None, quiet: Collection[str] = ()) -> dict:
        """Each load's current value: factor × value (statics), or its sine at time t; the
        circuits' sources under "circuit.j". ``only``: the loads applied (the others at 0);
        ``quiet``: the sources held at 0 V (the others always apply)."""
        scales: dict = {}
        for i, load in enumerate(self.scene.loads):
            if only is not None and i not in only:
                scales[i] = 0.0
                continue
            if load.kind in ("voltage", "surface_charge", "base_acceleration"):
                base = load.value if load.amplitude is None else (
                    sine(load, t) if t is not None else 0.0)
            elif load.kind == "edge_moment":
                base = load.moment
            else:
                base = 1.0
            scales[i] = factor * base
        for j, element in enumerate(self.scene.circuits):  # voltage sources: like loads
            if element.kind == "voltage":
                key = f"circuit.{j}"
                scales[key] = 0.0 if key in quiet else factor * element.voltage(t)
        return scales

    def element_arrays(self, x: np.ndarray, want_k: bool = True,
                       energies: dict[str, float] | None = None,
                       elements: slice = slice(None)):
        """Element forces (n, nd) and Jacobians (n, nd, nd) of the active kernels on
        ``elements`` (all by default). The arrays are the Problem's own, overwritten by
        the next call.

        With ``energies``, only energies are evaluated, effect by effect (never fused, so
        each effect's share is known; on all elements in one C call, ``_energy_plan``,
        where every kernel is a C one), and written into the dict.
        """
        if energies is not None and elements == slice(None) and self._energy_plan is not None:
            for effect, value in zip(self._energy_effects, self._energy_plan(x), strict=True):
                energies[effect] = energies.get(effect, 0.0) + value
            return None, None
        ep = x[self.mech_dofs[elements]]
        ne = ep.shape[0]
        tab, wq = self.rule.tab, self.rule.wq
        if energies is not None:
            for call in self.calls:
                w, _, _ = self.backend[call.kernel].element(
                    tab, wq, call.params, ep, self._element_potentials(x, call, elements),
                    False, False)
                energies[call.effect] = energies.get(call.effect, 0.0) + float(w.sum())
            return None, None
        f = k = None
        for call in self.assembly_calls:
            name = call.kernel
            ee = self._element_potentials(x, call, elements)
            start = time.perf_counter()
            _, fe, ke = self.backend[name].element(tab, wq, call.params, ep, ee, True, want_k,
                                                   out=self._kernel_out(name, want_k, ne))
            self.kernel_seconds[name] += time.perf_counter() - start
            if call.info.ndof == self.nd and f is None:  # one kernel covers every unknown
                f, k = fe, ke
                continue
            if f is None:
                f = np.zeros((ne, self.nd))
                k = np.zeros((ne, self.nd, self.nd)) if want_k else None
            index = call.index
            if isinstance(index, slice):
                f[:, index] += fe
                if want_k:
                    k[:, index, index] += ke
            else:  # a layer's potential after another's: scattered by index
                f[:, index] += fe
                if want_k:
                    k[:, index[:, None], index[None, :]] += ke
        return f, k

    @cached_property
    def _energy_effects(self) -> tuple[str, ...]:
        return tuple(call.effect for call in self.calls)

    @cached_property
    def _energy_plan(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """Every call's energy over all elements in one call into the C helpers
        (``pz_energies``: e_P gathered once, then each kernel's energies alone), the energy
        audit's parts after every step; None unless every call is a C kernel. Returns the
        energies in ``self.calls``' order."""
        from . import kernels  # looked up here: a benchmark may switch the helpers off

        helpers = kernels.c_helpers() if self.backend._c is not None else None
        if helpers is None or not self.calls or not all(
                isinstance(self.backend[call.kernel], CKernel) for call in self.calls):
            return None
        ffi, lib = helpers
        ne = self.mesh.n_elements
        keep: list = []  # the arrays the plan points into, kept alive with it

        def buffer(a: np.ndarray, kind: str = "double[]") -> Any:
            keep.append(a)
            return ffi.from_buffer(kind, a)

        calls = ffi.new("pz_energy_call[]", len(self.calls))
        widest = 1
        for c, call in zip(calls, self.calls, strict=True):
            edofs = self._potential_dofs(call)
            edofs = np.ascontiguousarray(np.zeros((ne, 0)) if edofs is None else edofs,
                                         dtype=np.int32)
            widest = max(widest, edofs.shape[1])
            c.kernel = ffi.addressof(lib, f"pz_{call.kernel}_element")
            c.param = buffer(np.ascontiguousarray(call.params, dtype=np.float64))
            c.mech, c.n_e = int(bool(call.info.mech)), edofs.shape[1]
            c.edofs = buffer(edofs, "int[]")
        mech = np.ascontiguousarray(self.mech_dofs, dtype=np.int32)
        plan = ffi.new("pz_energy_plan *", {
            "n_elem": ne, "n_qp": self.rule.tab.shape[0],
            "tab": buffer(np.ascontiguousarray(self.rule.tab, dtype=np.float64)),
            "wq": buffer(np.ascontiguousarray(self.rule.wq, dtype=np.float64)),
            "n_p": mech.shape[1], "mech_dofs": buffer(mech, "int[]"),
            "eP": buffer(np.empty(mech.shape)), "eE": buffer(np.empty((ne, widest))),
            "W": buffer(np.empty(ne)), "n_calls": len(self.calls), "calls": calls})
        bad = ffi.new("int *")
        names = [call.kernel for call in self.calls]
        counted = [self.backend[name] for name in names]

        def energies(x: np.ndarray) -> np.ndarray:
            out = np.empty(len(names))
            status = lib.pz_energies(plan, ffi.from_buffer(
                "double[]", np.ascontiguousarray(x, dtype=np.float64)),
                ffi.from_buffer("double[]", out), bad)
            for kernel in counted:  # each kernel's calls, as the one-by-one route counts them
                kernel.calls += 1
            if status:
                raise KernelError(names[bad[0]], status - 1)
            return out

        energies.keep = (keep, calls)  # type: ignore[attr-defined]
        return energies

    def _potential_dofs(self, call: KernelCall) -> np.ndarray | None:
        """The element coordinates of a call's e_E: its potential fields', side by side
        (None: it reads none)."""
        if not call.fields:
            return None
        if len(call.fields) == 1:
            return self.layer_dofs[call.fields[0]]
        return np.concatenate([self.layer_dofs[f] for f in call.fields], axis=1)

    def _element_potentials(self, x: np.ndarray, call: KernelCall,
                            elements: slice) -> np.ndarray | None:
        """The e_E a call reads: its potential fields' element coordinates, side by side."""
        dofs = self._potential_dofs(call)
        return None if dofs is None else x[dofs[elements]]

    def _kernel_out(self, name: str, want_k: bool, ne: int) -> tuple[np.ndarray, ...]:
        """Output arrays of kernel ``name`` for ``ne`` elements, kept between calls (a fresh
        10 MB K array per call, 32×32 plate, cost page faults: 10–30 % of the kernel
        time). The results are consumed before the next call overwrites them."""
        key = (name, want_k, ne)
        out = self._kernel_buffers.get(key)
        if out is None:
            ndof = KERNEL_INFO[name].ndof
            out = (np.empty(ne), np.empty((ne, ndof)),
                   np.empty((ne, ndof, ndof)) if want_k else None)
            self._kernel_buffers[key] = out
        return out

    def _make_fast_residual(self) -> Callable[..., np.ndarray | None] | None:
        """The residual without the Jacobian as one call into the C helpers
        (``pz_residual``: the gather, the kernel, the forces with the inertia, the loads,
        the multipliers and the ties' Tᵀ), for a Problem whose assembly is one C kernel over
        every element unknown and nothing else element by element (edge moments,
        capacitors); None otherwise. The call returns R, or None when the helper cannot
        take the state (an element mass it is not built for: the general route then)."""
        from . import kernels  # looked up here: a benchmark may switch the helpers off

        helpers = kernels.c_helpers() if self.backend._c is not None else None
        if helpers is None or len(self.assembly_calls) != 1 or self.edge_moments or \
                self._capacitor_k is not None:
            return None
        call = self.assembly_calls[0]
        kernel = self.backend[call.kernel]
        if not isinstance(kernel, CKernel) or not call.info.mech or \
                call.info.ndof != self.nd or tuple(call.fields) != tuple(self.elec_fields):
            return None
        ffi, lib = helpers
        ne, nd, n_p = self.mesh.n_elements, self.nd, self.n_mech
        work = {"tab": np.ascontiguousarray(self.rule.tab, dtype=np.float64),
                "wq": np.ascontiguousarray(self.rule.wq, dtype=np.float64),
                "param": np.ascontiguousarray(call.params, dtype=np.float64),
                "eP": np.empty((ne, n_p)), "eE": np.empty((ne, max(nd - n_p, 1))),
                "W": np.empty(ne), "f": np.empty((ne, nd)),
                "dofs": self._elem_dofs32, "free": self.free.astype(np.int32),
                "joint_dofs": np.asarray(self.joint_dofs, dtype=np.int32),
                "joint_targets": np.ascontiguousarray(self.joint_targets, dtype=np.float64)}
        mass = None if self.mass_full is None else np.ascontiguousarray(self.mass_full)
        if mass is not None:
            work["mass"] = mass
        if self._n_tied:  # Tᵀ's rows: each free unknown's tied coordinates (full indices)
            tied = self._tied_to_free
            work["tie_ptr"] = tied.indptr.astype(np.int32)
            work["tie_idx"] = self.constraints.dependent[tied.indices].astype(np.int32)
            work["tie_val"] = np.ascontiguousarray(tied.data, dtype=np.float64)
        ptr = {k: ffi.from_buffer("int[]" if a.dtype == np.int32 else "double[]", a)
               for k, a in work.items()}
        function = ffi.addressof(lib, f"pz_{call.kernel}_element")
        double, n_free, n_mult = ffi.from_buffer, self.free.size, self.n_mult
        n_mass = 0 if mass is None else mass.shape[0]
        seconds, name = self.kernel_seconds, call.kernel
        loads: list = [None, None]  # the last load scales and their summed vector

        def load_at(scales: dict[int, float]) -> np.ndarray | None:
            """The loads' summed vector at ``scales`` (None without loads), kept for the
            last scales."""
            key = tuple(scales[i] for i in self.load_vectors)
            if key != loads[0]:
                total = None
                for i, vec in self.load_vectors.items():
                    total = scales[i] * vec if total is None else total + scales[i] * vec
                loads[:] = [key, total]
            return loads[1]

        plan = ffi.new("pz_residual_plan *", {
            "kernel": function, "n_elem": ne, "n_qp": work["tab"].shape[0], "tab": ptr["tab"],
            "wq": ptr["wq"], "param": ptr["param"], "nd": nd, "n_p": n_p, "dofs": ptr["dofs"],
            "eP": ptr["eP"], "eE": ptr["eE"], "W": ptr["W"], "f": ptr["f"], "n_mass": n_mass,
            "mass": ptr["mass"] if n_mass else ffi.NULL, "load": ffi.NULL,
            "n_full": self.n_full, "n_free": n_free, "n_mult": n_mult, "free": ptr["free"],
            "joint_dofs": ptr["joint_dofs"], "joint_targets": ptr["joint_targets"],
            **{k: ptr.get(k, ffi.NULL) for k in ("tie_ptr", "tie_idx", "tie_val")},
            "ext_ptr": ffi.NULL, "ext_idx": ffi.NULL, "ext_val": ffi.NULL, "ext_b": ffi.NULL})

        def residual(x: np.ndarray, lam: np.ndarray, scales: dict[int, float],
                     inertia: np.ndarray | None) -> np.ndarray | None:
            load = load_at(scales)
            plan.load = ffi.NULL if load is None else double("double[]", load)
            x = np.ascontiguousarray(x, dtype=np.float64)
            lam = np.ascontiguousarray(lam, dtype=np.float64)
            full, r = np.empty(self.n_full), np.empty(n_free + n_mult)
            with_mass = inertia is not None and n_mass > 0
            start = time.perf_counter()
            status = lib.pz_residual(
                plan, double("double[]", x), ffi.NULL,
                double("double[]", np.ascontiguousarray(inertia, dtype=np.float64))
                if with_mass else ffi.NULL,
                double("double[]", lam), double("double[]", full), double("double[]", r))
            seconds[name] += time.perf_counter() - start  # the gather and the sums included
            kernel.calls += 1
            if status > 0:
                raise KernelError(name, status - 1)
            if status < 0:
                return None
            self._last_full_force = full
            return r

        # pz_kept_iterations copies this plan (its load and the step's terms are its own)
        residual.work = work  # type: ignore[attr-defined]  # kept alive with the pointers
        residual.plan = plan  # type: ignore[attr-defined]
        residual.load_at = load_at  # type: ignore[attr-defined]
        residual.kernel = kernel  # type: ignore[attr-defined]
        residual.kernel_name = name  # type: ignore[attr-defined]
        return residual

    def residual_and_jacobian(self, x: np.ndarray, lam: np.ndarray, scales: dict[int, float],
                              want_k: bool = True, extra_k: np.ndarray | None = None,
                              inertia: np.ndarray | None = None):
        """R over the free unknowns and multiplier rows; K as CSR (None if not wanted).

        ``extra_k`` (on every element's e_P, e.g. β' M) and ``inertia`` (a full-length
        v̇: adds M v̇ element by element, the element mass on e_P) let the dynamic solver add
        inertia through the same scatter. Without K, one call into the C helpers where the
        Problem allows it (``_make_fast_residual``).
        """
        if not want_k and self._fast_residual is not None:
            r = self._fast_residual(x, lam, scales, inertia)
            if r is not None:
                return r, None
            self._fast_residual = None  # the helper cannot take this Problem: not again
        data = None
        if want_k:
            # kernel and scatter in chunks of elements: each chunk's K stays in the cache
            # between the two (the whole K of 4.1 at 40×40 is 29 MB)
            data = np.zeros(self._nnz)
            ne = self.mesh.n_elements
            f_el = np.empty((ne, self.nd))
            for first in range(0, ne, ASSEMBLY_CHUNK):
                chunk = slice(first, min(first + ASSEMBLY_CHUNK, ne))
                f_c, k_c = self.element_arrays(x, True, elements=chunk)
                if extra_k is not None:
                    k_c[:, :self.n_mech, :self.n_mech] += extra_k
                f_el[chunk] = f_c
                self.backend.scatter_upper(self._scatter, k_c, data, elements=chunk)
        else:
            f_el, _ = self.element_arrays(x, False)
        for em, plan in zip(self.edge_moments, self._edge_plans, strict=True):
            scale = scales[em.load_index]
            kernel = self.backend["edge_moment"]
            start = time.perf_counter()
            _, fe, ke = kernel.element(em.rule_tab, em.rule_wq, em.params * np.r_[scale, np.ones(8)],
                                       x[self.mech_dofs[em.elements]], None, True, want_k)
            self.kernel_seconds["edge_moment"] += time.perf_counter() - start
            f_el[em.elements, :self.n_mech] += fe  # f_el may be a kernel's buffer: consumed here
            if want_k:
                self.backend.scatter_upper(plan, ke, data)
        full = self.backend.element_forces(self._elem_dofs32, f_el, self.n_full,
                                           self.mass_full, inertia)
        for i, vec in self.load_vectors.items():
            full += scales[i] * vec
        if self._capacitor_k is not None:  # the circuit's capacitors (circuits.py)
            assert self.network is not None
            self._last_circuit_force = self.network.capacitor_force(x)
            full += self._last_circuit_force
        if self.n_mult:
            full[self.joint_dofs] += lam
        r = np.concatenate([full[self.free], x[self.joint_dofs] - self.joint_targets])
        if self._n_tied:  # Tᵀ R: the tied coordinates' forces onto their masters
            r[:self.free.size] += self._tied_to_free @ full[self.constraints.dependent]
        jac = None
        if want_k:
            self.backend.copy_entries(*self._mirror, data)
            data[self._joint_positions] += self._joint_values
            n = self._n_assembled
            jac = sps.csr_matrix((data, self._indices, self._indptr), shape=(n, n))
            if self._n_tied:  # Tᵀ K T (scenes with ties only)
                jac = (self._reduction_t @ jac @ self._reduction).tocsr()
                jac.sort_indices()
            if self._capacitor_k is not None:
                jac = (jac + self._capacitor_k).tocsr()
                jac.sort_indices()
        self._last_full_force = full
        return r, jac

    def terminals(self, x: np.ndarray, scales: dict | None = None) -> dict[str, dict[str, float]]:
        """Each conductor's potential V and charge Q = −∂Π/∂P at the state ``x`` (by its
        first electrode's name; {} without electrodes). Evaluates the residual there."""
        if self.wiring is None:
            return {}
        from .electrodes import terminals

        self.residual_and_jacobian(x, np.zeros(self.n_mult),
                                   scales if scales is not None else self.load_scales(1.0),
                                   want_k=False)
        return terminals(self.scene, self.wiring, x, self.dofs,
                         self.global_forces(device=True))

    def reactions(self) -> np.ndarray:
        """Generalized forces at the fixed coordinates from the last residual evaluation."""
        return self._last_full_force[self.fixed]

    def global_forces(self, device: bool = False) -> dict[str, float]:
        """Generalized force on each global unknown from the last residual evaluation (for
        a prescribed conductor potential, its reaction: Q = −∂Π/∂P is minus this).
        ``device``: the plate's own, without the circuit's capacitors."""
        full = self._last_full_force
        if device and self._capacitor_k is not None:
            full = full - self._last_circuit_force
        forces = self.constraints.master_forces(full)
        return {name: float(f) for (name, _), f in zip(self.dofs.globals, forces, strict=True)}

    # ------------------------------------------------------------------ results
    def nodal(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The nodal coordinates of the position and of the (bottom) potential field."""
        return (self.dofs.nodal(x, "mechanical"),
                self.dofs.nodal(x, self.elec_fields[0]) if self.electric else None)

    def layer_potentials(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Each piezoelectric layer's nodal potential coordinates (n_nodes, 3), by layer
        name ("" for a plate of one [material])."""
        if not self.electric:
            return {}
        return {p.name: self.dofs.nodal(x, p.field) for p in self.section.piezo}

    @cached_property
    def _probe_sites(self) -> list[tuple[int, float, float]]:
        """Each probe's element and local coordinates (located once: a dynamic run reads
        its probes at every output step)."""
        return [self.mesh.locate(*probe.at, key=f"probe {probe.name}")
                for probe in self.scene.probes]

    @cached_property
    def _probe_references(self) -> list[np.ndarray]:
        """Each probe's reference position (the displacements are measured from it)."""
        return [self.mesh.evaluate(self._reference_nodal, elem, xi, eta)
                for elem, xi, eta in self._probe_sites]

    @cached_property
    def _probe_plan(self) -> list[tuple[np.ndarray, np.ndarray, list[tuple[str, Any]]]]:
        """Each probe's shape-function row at its point, the state's coordinates its
        position interpolates (12 shape functions × 3), and per quantity what it reads: a
        component of the position (an int) or a layer's potential coordinates (12). The
        gathers of ``Problem.nodal`` and ``Mesh.evaluate``, made once on the state's indices
        (a dynamic run reads its probes at every output step)."""
        index = np.arange(self.n_full, dtype=float)  # the gathers applied to the indices
        q, _ = self.nodal(index)
        potentials = self.layer_potentials(index)
        plan = []
        for i, (probe, (elem, xi, eta)) in enumerate(zip(self.scene.probes, self._probe_sites,
                                                         strict=True)):
            nodes = self.mesh.elements[elem]
            position = q[nodes].reshape(catalog.SHAPE_FUNCTIONS, -1).astype(np.intp)
            reads: list[tuple[str, Any]] = []
            for quantity in probe.quantities:
                if quantity.startswith("phi"):
                    if not potentials:  # the scene loader and plan_effects reject such a probe
                        raise SceneError(f"probe.{i}.quantities", "phi without electric "
                                         "unknowns", "add 'piezo' and 'dielectric' to effects")
                    layer = quantity.partition(":")[2]
                    phi = potentials[layer] if layer else next(iter(potentials.values()))
                    reads.append((quantity, phi[nodes].reshape(catalog.SHAPE_FUNCTIONS, -1)
                                  .astype(np.intp)))
                else:
                    reads.append((quantity, "xyz".index(quantity[1])))
            plan.append((self.mesh._point_table(xi, eta)[0], position, reads))
        return plan

    def probe_values(self, x: np.ndarray) -> dict[str, dict[str, float]]:
        out = {}
        for probe, (tab, position, reads), r0 in zip(self.scene.probes, self._probe_plan,
                                                     self._probe_references, strict=True):
            r = tab @ x[position]
            values = {}
            for quantity, what in reads:
                if isinstance(what, int):
                    values[quantity] = float(r[what] - r0[what])
                else:
                    values[quantity] = float((tab @ x[what])[0])
            out[probe.name] = values
        return out

    def kinetic_energy(self, v: np.ndarray) -> float:
        """½ vᵀ M v of the full-length velocity ``v``, element by element (the element mass
        on each element's mechanical coordinates: a tenth of the global sparse product's
        time at 8×8, where the energy audit evaluates it every step)."""
        if self.mass_full is None:
            return 0.0
        ve = v[self.mech_dofs]
        return 0.5 * float(np.sum((ve @ self.mass_full) * ve))

    def energies(self, x: np.ndarray) -> dict[str, float]:
        """Elastic (membrane + bending) and electric stored energy (FORMULATION §8)."""
        e: dict[str, float] = {}
        self.element_arrays(x, want_k=False, energies=e)
        elastic = sum(e.get(name, 0.0) for name in ELASTIC_EFFECTS)
        electric = -e.get("dielectric", 0.0)  # U_e = −H_d
        if self.network is not None:  # and the capacitors' ½ C v²
            electric -= self.network.capacitor_enthalpy(x)
        return {"elastic": elastic, "electric": electric}
