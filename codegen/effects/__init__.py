"""One module per physical effect: its point density W(g; parameters), nothing else.

Each module declares
- ``NAME``: the effect (and kernel) name;
- ``MECH``: the mechanical kinematic quantities it reads, a subset of
  ``("rx", "ry", "rxx", "ryy", "rxy")`` (each a 3-vector);
- ``ELEC``: the electric ones, a subset of ``("phi", "phix", "phiy")``;
- ``PARAMS``: the names of its parameters, in kernel order, with units in ``PARAM_DOC``;
- ``density(g, p, ops)``: the scalar density (energy per unit area, or per unit length
  for edge effects), where ``g`` maps quantity names to 3-lists (mechanical) or scalars
  (electric), ``p`` maps parameter names to scalars and ``ops`` supplies the few
  functions beyond arithmetic (``atan2``) for the engine at hand (SymPy or CasADi).

Every density is the contribution to the total potential Π of FORMULATION §6 (loads
enter as minus their work), so the runtime only ever adds.
"""

from __future__ import annotations

from types import ModuleType

from . import bending, dielectric, edge_moment, membrane, piezo

EFFECTS: tuple[ModuleType, ...] = (membrane, bending, piezo, dielectric, edge_moment)

#: The physical effects a scene may call for, in order, with the generated kernel each one
#: calls (None: a constant generated matrix or vector, shape.mass_pattern / area_vector)
#: and the fields it acts on. The edge moment is a load's kernel, not an effect.
PHYSICS: dict[str, dict[str, object]] = {
    "membrane": {"kernel": "membrane", "fields": ("mechanical",)},
    "bending": {"kernel": "bending", "fields": ("mechanical",)},
    "piezo": {"kernel": "piezo", "fields": ("mechanical", "electric")},
    "dielectric": {"kernel": "dielectric", "fields": ("electric",)},
    "inertia": {"kernel": None, "fields": ("mechanical",)},
    "gravity": {"kernel": None, "fields": ("mechanical",)},
}

MECH_QUANTITIES = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC_QUANTITIES = ("phi", "phix", "phiy")
# Row of the shape-function table (s, s_x, s_y, s_xx, s_yy, s_xy) each quantity is built from.
TABLE_ROW = {"rx": 1, "ry": 2, "rxx": 3, "ryy": 4, "rxy": 5, "phi": 0, "phix": 1, "phiy": 2}
