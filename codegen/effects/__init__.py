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

from . import (
    bending,
    dielectric,
    edge_moment,
    laminate_bending,
    laminate_dielectric,
    laminate_membrane,
    laminate_piezo,
    membrane,
    membrane_bending,
    piezo,
    piezo_bending,
)

EFFECTS: tuple[ModuleType, ...] = (membrane, bending, piezo, dielectric, edge_moment)

#: The kernels of layered sections (FORMULATION §13). Kept out of EFFECTS and PHYSICS: the
#: catalog lists them apart (LAMINATE_EFFECTS, LAMINATE_PHYSICS), so the runtime's planner,
#: which reads PHYSICS, never infers them for a scene of today; a centred single isotropic
#: layer keeps running membrane, bending, piezo, dielectric.
LAMINATE_EFFECTS: tuple[ModuleType, ...] = (
    laminate_membrane, laminate_bending, membrane_bending, laminate_piezo, piezo_bending,
    laminate_dielectric)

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

#: The effects of a layered section, for the planner of a [[layer]] stack: the kernel, the
#: fields, whether it is called once per piezoelectric layer (with that layer's φ_k in e_E)
#: and when it is called for. Inertia and gravity stay PHYSICS's (ρ h -> Σ ρ_k h_k).
LAMINATE_PHYSICS: dict[str, dict[str, object]] = {
    "laminate_membrane": {"kernel": "laminate_membrane", "fields": ("mechanical",),
                          "per_layer": False,
                          "when": "a stack that is not one centred isotropic layer (else membrane)"},
    "laminate_bending": {"kernel": "laminate_bending", "fields": ("mechanical",),
                         "per_layer": False,
                         "when": "bending on, a stack that is not one centred isotropic layer "
                                 "(else bending)"},
    "membrane_bending": {"kernel": "membrane_bending", "fields": ("mechanical",),
                         "per_layer": False, "when": "bending on and B != 0"},
    "laminate_piezo": {"kernel": "laminate_piezo", "fields": ("mechanical", "electric"),
                       "per_layer": True,
                       "when": "each piezoelectric layer of a stack that is not one centred "
                               "isotropic layer (else piezo)"},
    "piezo_bending": {"kernel": "piezo_bending", "fields": ("mechanical", "electric"),
                      "per_layer": True, "when": "bending on and zbar != 0 for the layer"},
    "laminate_dielectric": {"kernel": "laminate_dielectric", "fields": ("electric",),
                            "per_layer": True,
                            "when": "each piezoelectric layer of a stack that is not one "
                                    "centred isotropic layer (else dielectric)"},
}

MECH_QUANTITIES = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC_QUANTITIES = ("phi", "phix", "phiy")
#: a kernel over several piezoelectric layers reads layer k's φ_k as phi_k, phix_k, phiy_k
#: (k = 2, 3, …; layer 1's keep the plain names); its eE holds the layers one after another
LAYER_SEPARATOR = "_"


def elec_quantity(name: str) -> tuple[str, int]:
    """An electric quantity's base name and its layer (0-based): "phix_2" -> ("phix", 1)."""
    base, _, layer = name.partition(LAYER_SEPARATOR)
    if base not in ELEC_QUANTITIES or (layer and not layer.isdigit()):
        raise ValueError(f"{name!r} is not an electric quantity")
    return base, int(layer) - 1 if layer else 0

# Row of the shape-function table (s, s_x, s_y, s_xx, s_yy, s_xy) each quantity is built from.
TABLE_ROW = {"rx": 1, "ry": 2, "rxx": 3, "ryy": 4, "rxy": 5, "phi": 0, "phix": 1, "phiy": 2}
