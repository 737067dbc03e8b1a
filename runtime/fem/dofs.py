"""The global numbering of the unknowns: the fields a scene has, node by node.

The generated catalog declares the element's fields and each one's coordinates per node
(``catalog.FIELDS``: the position field's r, r_x, r_y, the potential's φ, φ_x, φ_y); a
scene has the fields its effects act on. The unknowns are interleaved node by node (all
of a node's fields together), so the matrix stays banded. Nothing here knows how many
coordinates a field has: it reads the catalog.

After the nodal coordinates come the **global** unknowns, one number each for the whole
plate, e.g. a conductor's potential that many nodal potentials are tied to
(``constraints.Tie``). Each belongs to a field, for its time order and its scale.

A layer stack with several piezoelectric layers has one copy of the catalog's electric
field per layer, named ``"electric:<layer>"``, whose components carry the layer's name
(``phi:<layer>``, ``phi_x:<layer>``, ``phi_y:<layer>``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..generated import catalog

#: the coordinates of a node, every field, in storage order (for names in scenes and output)
ALL_COMPONENTS: tuple[str, ...] = tuple(c for f in catalog.FIELDS.values() for c in f)


def base_field(field: str) -> str:
    """The catalog field a (layer's copy of a) field is: "electric:top" -> "electric"."""
    return field.partition(":")[0]


def field_components(field: str) -> tuple[str, ...]:
    """A field's coordinates per node: the catalog's, with ":<layer>" for a layer's copy."""
    base, _, layer = field.partition(":")
    return tuple(f"{c}:{layer}" if layer else c for c in catalog.FIELDS[base])


class DofMap:
    """Numbering of the nodal coordinates of ``fields`` on a mesh's nodes."""

    def __init__(self, n_nodes: int, elements: np.ndarray, fields: Sequence[str],
                 globals_: Sequence[tuple[str, str]] = ()) -> None:
        unknown = [f for f in fields if base_field(f) not in catalog.FIELDS]
        if unknown:
            raise ValueError(f"unknown field {unknown[0]!r}; the catalog has "
                             f"{', '.join(catalog.FIELDS)}")
        order = list(catalog.FIELDS)  # catalog order, a field's layer copies as given
        self.fields = tuple(sorted(dict.fromkeys(fields), key=lambda f: order.index(base_field(f))))
        self.n_nodes = n_nodes
        self.elements = elements
        self.components = tuple(c for f in self.fields for c in field_components(f))
        self.per_node = len(self.components)
        self.nodal_size = n_nodes * self.per_node
        #: the global unknowns: (name, field), stored after the nodal coordinates
        self.globals = tuple(globals_)
        for name, field in self.globals:
            if field not in self.fields:
                raise ValueError(f"global unknown {name!r} of field {field!r}, which the "
                                 f"scene does not have ({', '.join(self.fields)})")
        self._global = {name: self.nodal_size + k for k, (name, _) in enumerate(self.globals)}
        self.size = self.nodal_size + len(self.globals)
        self._slot = {c: i for i, c in enumerate(self.components)}
        self._field_slots = {f: np.array([self._slot[c] for c in field_components(f)])
                             for f in self.fields}

    def has(self, field: str) -> bool:
        return field in self._field_slots

    def width(self, field: str) -> int:
        """Coordinates of ``field`` per node."""
        return len(catalog.FIELDS[base_field(field)])

    def slot(self, component: str) -> int:
        """Position of ``component`` among a node's unknowns."""
        return self._slot[component]

    def dofs(self, nodes: np.ndarray | int, component: str) -> np.ndarray:
        """Global index of ``component`` at ``nodes``."""
        return np.asarray(nodes) * self.per_node + self._slot[component]

    def global_dof(self, name: str) -> int:
        """Index of the global unknown ``name`` in the state vector."""
        return self._global[name]

    def node_dofs(self, field: str) -> np.ndarray:
        """(n_nodes, width) global indices of ``field`` at every node."""
        base = np.arange(self.n_nodes)[:, None] * self.per_node
        return base + self._field_slots[field]

    def element_dofs(self, field: str) -> np.ndarray:
        """(n_elements, nodes × width) global indices of ``field``, node by node in the
        element's local order (the kernels' e_P or e_E)."""
        return self.node_dofs(field)[self.elements].reshape(len(self.elements), -1)

    def of_base(self, base: str) -> tuple[str, ...]:
        """The fields that are ``base`` or a layer's copy of it."""
        return tuple(f for f in self.fields if base_field(f) == base)

    def mask(self, field: str) -> np.ndarray:
        """Boolean mask over all unknowns: those of ``field``."""
        out = np.zeros(self.size, dtype=bool)
        out[self.node_dofs(field).ravel()] = True
        out[[self._global[n] for n, f in self.globals if f == field]] = True
        return out

    def time_order(self) -> np.ndarray:
        """Each unknown's highest time derivative (its field's ``catalog.TIME_ORDER``)."""
        out = np.zeros(self.size, dtype=int)
        for f in self.fields:
            out[self.mask(f)] = catalog.TIME_ORDER[base_field(f)]
        return out

    def nodal(self, x: np.ndarray, field: str) -> np.ndarray:
        """``field``'s coordinates of the state ``x`` per node: (n_nodes, width)."""
        return x[:self.nodal_size].reshape(self.n_nodes, self.per_node)[:, self._field_slots[field]]


def nodal_slots(nodal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A field's per-node coordinates (n_nodes, width) split into its value, its derivative
    along x and along y, each (n_nodes, width / 3): for the position r, r_x, r_y."""
    value, along_x, along_y = np.split(nodal, len(catalog.NODAL_SLOTS), axis=1)
    return value, along_x, along_y
