"""What holds the unknowns: supports, prescribed values and joints, in one place.

- **Eliminated** coordinates: what the ``[[bc]]`` supports hold (``supports.held_coordinates``),
  the in-plane model's coordinates along the normal, and the potentials a voltage load
  prescribes (φ = V, φ_x = φ_y = 0 on the electrode's nodes). They leave the unknowns; the
  rest are numbered by ``full_to_free`` (-1 for an eliminated coordinate).
- **Joints** hold a node's position by Lagrange multipliers (rows after the free unknowns).

The scatter into the Newton matrix sums every element entry whose two coordinates map to
free unknowns, so a map with several coordinates on one unknown (a master-slave tie with
unit weight) would fit the same mechanism.
"""

from __future__ import annotations

import numpy as np

from .dofs import DofMap
from .errors import SceneError
from .generated import catalog
from .mesh import PlateMesh
from .scene import Scene
from .supports import COORDINATES, held_coordinates

#: a node's position coordinates (what a joint holds)
POSITION = ("ux", "uy", "uz")


class Constraints:
    """The eliminated coordinates and the joints of a scene on its unknowns ``dofs``."""

    def __init__(self, scene: Scene, mesh: PlateMesh, dofs: DofMap, in_plane: bool,
                 reference: np.ndarray) -> None:
        self.scene, self.mesh, self.dofs = scene, mesh, dofs
        self.fixed = self._supports(in_plane)
        #: per voltage load: its index, the φ it prescribes and their slopes (held at 0)
        self.voltage_dofs: list[tuple[int, np.ndarray, np.ndarray]] = self._electrodes()
        self._check_electrodes()
        self.free = np.flatnonzero(~self.fixed)
        self.full_to_free = np.full(dofs.size, -1)
        self.full_to_free[self.free] = np.arange(self.free.size)
        self.joint_dofs, self.joint_targets = self._joints(in_plane, reference)

    @property
    def n_mult(self) -> int:
        return int(self.joint_dofs.size)

    def apply(self, x: np.ndarray, scales: dict[int, float]) -> np.ndarray:
        """Set the prescribed potentials for the loads' current values (in place)."""
        for i, values, slopes in self.voltage_dofs:
            x[values] = scales.get(i, 0.0)
            x[slopes] = 0.0
        return x

    # ------------------------------------------------------------------ set-up
    def _supports(self, in_plane: bool) -> np.ndarray:
        dofs, mesh = self.dofs, self.mesh
        fixed = np.zeros(dofs.size, dtype=bool)
        for i, bc in enumerate(self.scene.bcs):
            nodes = mesh.select_nodes(bc.at, f"bc.{i}.at")
            held = held_coordinates(mesh, nodes, bc.fix)
            for k, component in enumerate(COORDINATES):
                if component in dofs.components:
                    fixed[dofs.dofs(nodes[held[:, k]], component)] = True
        if in_plane:
            for component in catalog.OUT_OF_PLANE["mechanical"]:
                fixed[dofs.dofs(np.arange(mesh.n_nodes), component)] = True
        return fixed

    def _electrodes(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """A voltage load prescribes φ = V and φ_x = φ_y = 0 on its elements' nodes."""
        out = []
        for i, load in enumerate(self.scene.loads):
            if load.kind != "voltage":
                continue
            elems = self.mesh.select_elements(load.region, f"load.{i}.region")
            nodes = np.unique(self.mesh.elements[elems])
            values = self.dofs.dofs(nodes, "phi")
            slopes = np.concatenate([self.dofs.dofs(nodes, c) for c in catalog.FIELDS["electric"]
                                     if c != "phi"])
            self.fixed[values] = self.fixed[slopes] = True
            out.append((i, values, slopes))
        return out

    def _check_electrodes(self) -> None:
        """A node's potential is prescribed once: a ground (``fix`` with phi) and a voltage
        load, or two voltage loads, on the same node contradict each other."""
        owner: dict[int, str] = {}
        for i, bc in enumerate(self.scene.bcs):
            if "phi" in bc.components:
                for node in self.mesh.select_nodes(bc.at, f"bc.{i}.at"):
                    owner.setdefault(int(node), f"bc.{i} (fix = {bc.fix!r})")
        for i, values, _ in self.voltage_dofs:
            nodes = values // self.dofs.per_node
            for node in nodes:
                other = owner.get(int(node))
                if other is not None:
                    x, y = self.mesh.nodes[int(node)]
                    raise SceneError(f"load.{i}.region", f"the voltage load prescribes the "
                                     f"potential of node (x = {x:.4g}, y = {y:.4g}), which "
                                     f"{other} prescribes too", "electrodes and grounds on "
                                     "disjoint nodes (one prescribed potential per node)")
            for node in nodes:
                owner.setdefault(int(node), f"load.{i} (voltage)")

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
