"""What holds the unknowns: supports, prescribed values and joints, in one place.

- **Eliminated** coordinates: what the ``[[bc]]`` supports hold (``supports.held_coordinates``),
  the in-plane model's coordinates along the normal, and the potentials a voltage load
  prescribes (φ = V, φ_x = φ_y = 0 on the electrode's nodes). They leave the unknowns; the
  rest are numbered by ``full_to_free`` (-1 for an eliminated coordinate).
- **Ties** (master–slave maps) make coordinates follow global unknowns with weights,
  ``x[c] = Σ w_k x[m_k]``: e.g. a layer's potential difference on an electrode's nodes is
  the difference of two conductors' potentials (weights +1, −1) and its slopes are held
  at 0. A tied coordinate is no unknown; a master is one (or is prescribed: a grounded
  conductor). The reduced system is ``Tᵀ R`` and ``Tᵀ K T`` (``reduction``), and the
  reaction of a prescribed master (a conductor's charge) is its row of ``Tᵀ R``.
- **Held against** another global unknown: ``x[g] = x[m] + Σ c_k s_k(t)`` (a conductor a
  voltage source holds against another, s_k the sources' current values). The tie layer
  has no chains, so every tie term on g is substituted: ``(g, w)`` becomes ``(m, w)`` and
  an offset ``w Σ c_k s_k``. T keeps its form (an offset is constant for increments). The
  charge of g and m stays that of the ties as given (``master_forces``).
- **Joints** hold a node's position by Lagrange multipliers (rows after the free unknowns).

Every coordinate of the state is one of: prescribed (fixed), tied (dependent) or free.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps

from ..errors import SceneError
from ..generated import catalog
from ..scene.schema import Scene
from .dofs import DofMap, field_components
from .mesh import PlateMesh
from .supports import COORDINATES, held_coordinates

#: a node's position coordinates (what a joint holds)
POSITION = ("ux", "uy", "uz")
#: a held global's offset: ((load-scale key, coefficient), ...)
Offsets = tuple[tuple[str, float], ...]


def _matrix(entries: list[tuple[np.ndarray, np.ndarray, np.ndarray]], n_rows: int,
            n_cols: int) -> sps.csr_matrix:
    """A CSR matrix from (rows, columns, values) blocks."""
    if entries:
        r, c, w = (np.concatenate(a) for a in zip(*entries, strict=True))
    else:
        r = c = np.zeros(0, dtype=int)
        w = np.zeros(0)
    return sps.csr_matrix((w, (r, c)), shape=(n_rows, n_cols))


@dataclass(frozen=True)
class Tie:
    """``x[c] = Σ weight · x[master]`` for every coordinate c in ``coordinates`` (full
    indices), over ``terms`` = ((master global name, weight), ...); ``zero``: coordinates
    held at 0 with the tie (e.g. the tied potential's slopes)."""

    coordinates: np.ndarray
    terms: tuple[tuple[str, float], ...]
    zero: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


class Constraints:
    """The eliminated coordinates and the joints of a scene on its unknowns ``dofs``."""

    def __init__(self, scene: Scene, mesh: PlateMesh, dofs: DofMap, in_plane: bool,
                 reference: np.ndarray, ties: tuple[Tie, ...] = (),
                 prescribed_globals: dict[str, float] | None = None,
                 global_sources: dict[str, str] | None = None,
                 held_against: dict[str, tuple[str, Offsets]] | None = None) -> None:
        """``global_sources``: global unknowns prescribed by a source, global name -> the
        key of its current value in the load scales (e.g. "circuit.1"). ``held_against``:
        global unknowns that follow another, name -> (the other's name, offsets ((scale
        key, coefficient), ...)): ``x[name] = x[other] + Σ coefficient · scales[key]``."""
        self.scene, self.mesh, self.dofs = scene, mesh, dofs
        self.fixed = self._supports(in_plane)
        #: per voltage load: its index, the φ it prescribes and their slopes (held at 0)
        self.voltage_dofs: list[tuple[int, np.ndarray, np.ndarray]] = self._electrodes()
        self._check_electrodes()
        #: prescribed global unknowns (full index -> value), e.g. a grounded conductor
        self.global_values = {dofs.global_dof(n): v for n, v in (prescribed_globals or {}).items()}
        self.global_sources = {dofs.global_dof(n): k for n, k in (global_sources or {}).items()}
        self.fixed[list(self.global_values)] = True
        self.fixed[list(self.global_sources)] = True
        self.dependent, self._tie_matrix, self._charge_matrix_t, self._offsets = \
            self._ties(ties, held_against or {})
        self._tie_matrix_t = self._tie_matrix.T.tocsr()
        #: the offsets' scale keys, in the order of ``offset_forces``
        self.offset_keys = tuple(self._offsets)
        self.free = np.flatnonzero(~self.fixed & ~self.is_dependent)
        self._tie_free = self._tie_matrix[:, self.free].tocsr()  # the masters that are unknowns
        self.full_to_free = np.full(dofs.size, -1)
        self.full_to_free[self.free] = np.arange(self.free.size)
        self.joint_dofs, self.joint_targets = self._joints(in_plane, reference)

    @property
    def n_mult(self) -> int:
        return int(self.joint_dofs.size)

    @property
    def has_ties(self) -> bool:
        return self.dependent.size > 0

    def apply(self, x: np.ndarray, scales: dict[int, float]) -> np.ndarray:
        """Set the prescribed values for the loads' current values and the tied
        coordinates from their masters (in place)."""
        for i, values, slopes in self.voltage_dofs:
            x[values] = scales.get(i, 0.0)
            x[slopes] = 0.0
        for dof, value in self.global_values.items():
            x[dof] = value
        for dof, key in self.global_sources.items():
            x[dof] = scales.get(key, 0.0)
        if self.has_ties:
            x[self.dependent] = self._tie_matrix @ x
            for key, offset in self._offsets.items():
                x[self.dependent] += scales.get(key, 0.0) * offset
        return x

    def reduction(self) -> sps.csr_matrix:
        """T: the increments of the free unknowns -> those of [free, tied] coordinates (in
        that order), so the reduced system is Tᵀ R and Tᵀ K T."""
        n_free = self.free.size
        return sps.vstack([sps.identity(n_free, format="csr"), self._tie_free], format="csr")

    def full_reduction(self) -> sps.csr_matrix:
        """T over the full coordinates (n_full × n_free): the increment of every coordinate
        (0 where prescribed) for increments of the free unknowns."""
        n_free = self.free.size
        pick = sps.csr_matrix((np.ones(n_free), (self.free, np.arange(n_free))),
                              shape=(self.dofs.size, n_free))
        if not self.has_ties:
            return pick
        tied = self._tie_free.tocoo()
        return (pick + sps.csr_matrix((tied.data, (self.dependent[tied.row], tied.col)),
                                      shape=pick.shape)).tocsr()

    def master_forces(self, full_force: np.ndarray) -> np.ndarray:
        """Generalized force on every global unknown, in the DofMap's order: its own entry
        plus the weighted entries of the coordinates tied to it by the ties as given (a
        conductor held against another keeps its own: its charge is −∂Π/∂P of its own
        potential, not of its master's)."""
        out = full_force[self.dofs.nodal_size:].copy()
        if self._charge_matrix_t is not None:
            rows, matrix_t = self._charge_matrix_t
            out += (matrix_t @ full_force[rows])[self.dofs.nodal_size:]
        return out

    def offset_forces(self, full_force: np.ndarray) -> np.ndarray:
        """Per offset key (``offset_keys``): ∂Π/∂s_k, the force that does work when the
        source's value s_k changes (−the charge of the conductors it holds, weighted)."""
        if not self._offsets:
            return np.zeros(0)
        f = full_force[self.dependent]
        return np.array([float(offset @ f) for offset in self._offsets.values()])

    def reduced_force(self, full_force: np.ndarray, dofs: np.ndarray) -> np.ndarray:
        """The generalized force on coordinates ``dofs`` that no tie depends on: their own
        entries plus those of the coordinates tied to them (rows of Tᵀ R)."""
        out = full_force[dofs].copy()
        if self.has_ties:
            out += (self._tie_matrix_t @ full_force[self.dependent])[dofs]
        return out

    # joints Φ(q, t) = q[joint_dofs] − targets: linear in q with constant targets, so
    # Φ_q is constant (ones), Φ_qq = 0, Φ_t = Φ_qt = Φ_tt = 0
    def joint_jacobian(self) -> sps.csr_matrix:
        """Φ_q over the full coordinates (n_mult × n_full)."""
        n = self.n_mult
        return sps.csr_matrix((np.ones(n), (np.arange(n), self.joint_dofs)),
                              shape=(n, self.dofs.size))

    def joint_velocity(self, v: np.ndarray, t: float) -> np.ndarray:
        """Φ_q v + Φ_t: zero for a velocity the joints allow."""
        return v[self.joint_dofs]

    def joint_acceleration(self, x: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """γ = −(Φ_q v)_q v − 2 Φ_qt v − Φ_tt, the right side of the acceleration-level
        constraint Φ_q v̇ = γ (FORMULATION §7's consistent start): every term vanishes for
        joints linear in q with fixed targets."""
        return np.zeros(self.n_mult)

    def expand(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``x`` (a state whose prescribed and tied coordinates are applied, or zeros: an
        increment) moved by the increment ``d`` of the unknowns (free unknowns first; the
        multipliers' part of ``d`` is ignored), tied coordinates following: a new state."""
        x = x.copy()
        if self._offsets:  # keep x's offsets (``apply``): move the tied ones by W d
            x[self.dependent] += self._tie_free @ d[:self.free.size]
        x[self.free] += d[:self.free.size]
        if self.has_ties and not self._offsets:
            x[self.dependent] = self._tie_matrix @ x
        return x

    # ------------------------------------------------------------------ set-up
    def potential_fields(self) -> dict[str, str]:
        """Each piezoelectric layer's potential field, by layer name ("" for a plate of one
        [material]; a stack's only piezoelectric layer has the catalog's "electric")."""
        fields = self.dofs.of_base("electric")
        if fields == ("electric",):
            names = self.scene.piezo_layers
            return {names[0] if names else "": "electric"}
        return {f.partition(":")[2]: f for f in fields}

    def field_of(self, layer: str | None) -> str:
        """The potential field of ``layer`` (None: the only one)."""
        fields = self.potential_fields()
        return next(iter(fields.values())) if layer is None else fields[layer]

    def _supports(self, in_plane: bool) -> np.ndarray:
        dofs, mesh = self.dofs, self.mesh
        fixed = np.zeros(dofs.size, dtype=bool)
        electric = set(catalog.FIELDS["electric"])
        for i, bc in enumerate(self.scene.bcs):
            nodes = mesh.select_nodes(bc.at, f"bc.{i}.at")
            held = held_coordinates(mesh, nodes, bc.mechanical_fix)
            for k, component in enumerate(COORDINATES):
                if component in dofs.components and component not in electric:
                    fixed[dofs.dofs(nodes[held[:, k]], component)] = True
            # the potentials it holds (φ, and its derivative along a held line): per layer
            grounded = held_coordinates(mesh, nodes, ("phi",))
            for layer, potential in self.potential_fields().items():
                if not bc.holds_potential(layer):
                    continue
                for base, component in zip(catalog.FIELDS["electric"],
                                           field_components(potential),
                                           strict=True):
                    k = COORDINATES.index(base)
                    fixed[dofs.dofs(nodes[grounded[:, k]], component)] = True
        if in_plane:
            for component in catalog.OUT_OF_PLANE["mechanical"]:
                fixed[dofs.dofs(np.arange(mesh.n_nodes), component)] = True
        return fixed

    @property
    def is_dependent(self) -> np.ndarray:
        mask = np.zeros(self.dofs.size, dtype=bool)
        mask[self.dependent] = True
        return mask

    def _ties(self, ties: tuple[Tie, ...], held_against: dict[str, tuple[str, Offsets]]
              ) -> tuple[np.ndarray, sps.csr_matrix, tuple[np.ndarray, sps.csr_matrix] | None,
                         dict[str, np.ndarray]]:
        """The tied coordinates, the matrix W (n_tied × n_full) and the offsets (scale key
        -> vector over the tied coordinates) with ``x[tied] = W x + Σ s_k offset_k``; and
        the ties as given (their coordinates and transposed matrix) for the charges.

        The ties as given name any global unknown; a global held against another is a
        tied row ``x[g] = x[m]`` of its own, and every column on g is moved onto m
        (W = W_given P, P the identity with column g moved to m), its weight times g's
        offsets becoming the row's offset."""
        rows: list[np.ndarray] = []
        entries: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        seen = np.zeros(self.dofs.size, dtype=bool)
        n = 0
        for k, tie in enumerate(ties):
            coords = np.asarray(tie.coordinates, dtype=int)
            if np.any(seen[coords]) or np.any(self.fixed[coords]):
                raise SceneError(f"tie {k}", "a coordinate is tied twice or tied and held",
                                 "each coordinate prescribed, tied or free, once")
            seen[coords] = True
            self.fixed[np.asarray(tie.zero, dtype=int)] = True
            local = n + np.arange(coords.size)
            for name, weight in tie.terms:
                master = self.dofs.global_dof(name)
                entries.append((local, np.full(coords.size, master), np.full(coords.size, weight)))
            rows.append(coords)
            n += coords.size
        given = _matrix(entries, n, self.dofs.size)
        charges = (np.concatenate(rows), given.T.tocsr()) if rows else None
        if not held_against:
            dependent = np.concatenate(rows) if rows else np.zeros(0, dtype=int)
            return dependent, given, charges, {}
        held = {self.dofs.global_dof(g): (self.dofs.global_dof(m), offsets)
                for g, (m, offsets) in held_against.items()}
        if any(m in held for m, _ in held.values()) or np.any(self.fixed[list(held)]):
            raise SceneError("tie", "a global unknown held against one that is held against "
                             "another, or prescribed too", "one level of holding")
        own = np.fromiter(held, dtype=int)
        rows.append(own)
        entries = [(np.arange(own.size), own, np.ones(own.size))]
        w_given = sps.vstack([given, _matrix(entries, own.size, self.dofs.size)], format="csr")
        columns = np.arange(self.dofs.size)
        columns[own] = [held[g][0] for g in own]
        move = sps.csr_matrix((np.ones(columns.size), (np.arange(columns.size), columns)),
                              shape=(self.dofs.size,) * 2)
        offsets: dict[str, np.ndarray] = {}
        on_held = w_given[:, own].toarray()  # (n_tied, n_held): each row's weight on g
        for i, g in enumerate(own):
            for key, coefficient in held[g][1]:
                offsets[key] = offsets.get(key, 0.0) + coefficient * on_held[:, i]
        moved = (w_given @ move).tocsr()
        moved.eliminate_zeros()  # a layer between a and b: its weights on b cancel
        return np.concatenate(rows), moved, charges, offsets

    def _electrodes(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """A voltage load prescribes φ = V and φ_x = φ_y = 0 on its elements' nodes."""
        out = []
        for i, load in enumerate(self.scene.loads):
            if load.kind != "voltage":
                continue
            elems = self.mesh.select_elements(load.region, f"load.{i}.region")
            nodes = np.unique(self.mesh.elements[elems])
            value, *derivatives = field_components(self.field_of(load.layer))
            values = self.dofs.dofs(nodes, value)
            slopes = np.concatenate([self.dofs.dofs(nodes, c) for c in derivatives])
            self.fixed[values] = self.fixed[slopes] = True
            out.append((i, values, slopes))
        return out

    def _check_electrodes(self) -> None:
        """A node's potential is prescribed once: a ground (``fix`` with phi) and a voltage
        load, or two voltage loads, on the same node contradict each other."""
        owner: dict[tuple[str, int], str] = {}  # (layer, node) -> who prescribes it
        fields = self.potential_fields()
        for i, bc in enumerate(self.scene.bcs):
            for layer in fields:
                if bc.holds_potential(layer):
                    for node in self.mesh.select_nodes(bc.at, f"bc.{i}.at"):
                        owner.setdefault((layer, int(node)), f"bc.{i} (fix = {bc.fix!r})")
        for i, values, _ in self.voltage_dofs:
            load = self.scene.loads[i]
            layer = load.layer if load.layer is not None else next(iter(fields))
            nodes = values // self.dofs.per_node
            for node in nodes:
                other = owner.get((layer, int(node)))
                if other is not None:
                    x, y = self.mesh.nodes[int(node)]
                    raise SceneError(f"load.{i}.region", f"the voltage load prescribes the "
                                     f"potential of node (x = {x:.4g}, y = {y:.4g}), which "
                                     f"{other} prescribes too", "electrodes and grounds on "
                                     "disjoint nodes (one prescribed potential per node)")
            for node in nodes:
                owner.setdefault((layer, int(node)), f"load.{i} (voltage)")

    def _joints(self, in_plane: bool, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Spherical joints: Φ = r_node − p = 0, a multiplier per position coordinate that
        is an unknown (Φ_q constant): three, or ux, uy in the in-plane model, which holds uz
        at its reference already (a joint off the plane makes the scene a plate)."""
        cols, targets = [], []
        for i, joint in enumerate(self.scene.joints):
            nodes = self.mesh.select_nodes(joint.at, f"joint.{i}.at")
            if nodes.size != 1:
                raise SceneError(f"joint.{i}.at", f"a spherical joint needs one node, the "
                                 f"selection matches {nodes.size}", "{ x = ..., y = ... }")
            for c, value in enumerate(POSITION):
                dof = int(self.dofs.dofs(nodes[0], value))
                if in_plane and value in catalog.OUT_OF_PLANE["mechanical"]:
                    continue  # uz: no unknown of the in-plane model
                if self.fixed[dof]:
                    raise SceneError(f"joint.{i}.at", f"the joint's node has {value} "
                                     "already fixed by a bc", "a joint or a pin, not both")
                cols.append(dof)
                targets.append(reference[dof] if joint.position is None else joint.position[c])
        return np.array(cols, dtype=int), np.array(targets, dtype=float)

