"""The nodal fields of the element, declared once (FORMULATION §1).

Each field is interpolated with the same 12 shape functions: per node its value and its two
in-plane derivatives (∂/∂x, ∂/∂y), so 3 nodal slots per node and 4 nodes per element. The
mechanical field is the position vector r (3 components: r, r_x, r_y per node, 9 numbers);
the electric field is the potential difference φ (a scalar: φ, φ_x, φ_y). The generated
catalog carries these declarations; the runtime numbers the unknowns from them.
"""

from __future__ import annotations

NODES_PER_ELEMENT = 4
#: the nodal slots of every field: value, ∂/∂x, ∂/∂y (in the shape functions' order)
NODAL_SLOTS = ("", "x", "y")
SHAPE_FUNCTIONS = NODES_PER_ELEMENT * len(NODAL_SLOTS)

#: field -> (vector components or () for a scalar, the name of its value and its slopes)
FIELDS: dict[str, dict[str, tuple[str, ...]]] = {
    "mechanical": {"vector": ("x", "y", "z"), "slots": ("u", "rx", "ry")},
    "electric": {"vector": (), "slots": ("phi", "phi_x", "phi_y")},
}

#: the highest time derivative of each field in its equations: the position carries inertia
#: (2: a differential unknown, with Newmark relations in dynamics); the potential obeys
#: Gauss's law without one (0: algebraic, solved at every instant like a multiplier)
TIME_ORDER: dict[str, int] = {"mechanical": 2, "electric": 0}


def components(field: str) -> tuple[str, ...]:
    """A node's coordinates of ``field``, in storage order: for the position ``ux, uy, uz``
    (displacement names for r), then ``rx_x, rx_y, rx_z`` (r_x), ``ry_x, ry_y, ry_z``."""
    spec = FIELDS[field]
    if not spec["vector"]:
        return spec["slots"]
    value, *slopes = spec["slots"]
    return tuple(f"{value}{c}" for c in spec["vector"]) + tuple(
        f"{slope}_{c}" for slope in slopes for c in spec["vector"])


def out_of_plane(field: str) -> tuple[str, ...]:
    """The components along the plate normal (z): those the in-plane model drops."""
    return tuple(c for c in components(field) if c.endswith("z")) if FIELDS[field]["vector"] \
        else ()


def values(field: str) -> tuple[str, ...]:
    """The field's value coordinates of a node (r: ux, uy, uz; φ: phi)."""
    comps = components(field)
    return comps[:len(comps) // len(NODAL_SLOTS)]


def along(field: str, direction: str) -> dict[str, str]:
    """Each value coordinate -> its derivative along ``direction`` ("x" or "y")."""
    comps, vals = components(field), values(field)
    k = NODAL_SLOTS.index(direction)
    return dict(zip(vals, comps[k * len(vals):(k + 1) * len(vals)], strict=True))
