"""Fused kernels: the sum of several effects' densities, derived and emitted as one kernel.

Each effect keeps its own module and its own kernel (a scene pays only for the effects it
calls for). When a scene's active kernels are exactly a bundle's components, the runtime
calls the bundle instead: one gather and one Bᵀ H B contraction instead of one per effect,
the same energy, force and Jacobian (a test compares them to round-off). Measured at 5×5
Gauss: the coupled set as four kernels 48 µs per element with the Jacobian, fused 30 µs.
"""

from __future__ import annotations

from types import ModuleType, SimpleNamespace

from .common import membrane_strain, scaled_curvature, section_form, section_params

from . import (
    bending,
    dielectric,
    laminate_bending,
    laminate_dielectric,
    laminate_membrane,
    laminate_piezo,
    membrane,
    membrane_bending,
    piezo,
    piezo_bending,
)

MECH_ORDER = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC_ORDER = ("phi", "phix", "phiy")

BUNDLES: dict[str, tuple[ModuleType, ...]] = {
    "coupled": (membrane, bending, piezo, dielectric),
    "coupled_inplane": (membrane, piezo, dielectric),
    "shell": (membrane, bending),
}
#: Fused kernels of a layered section with one piezoelectric layer (its φ_k in e_E, the
#: same 12 slots as every kernel): catalogued apart with the laminate kernels, so no scene
#: of today is matched to them.
LAMINATE_BUNDLES: dict[str, tuple[ModuleType, ...]] = {
    "laminate_coupled": (laminate_membrane, laminate_bending, membrane_bending, laminate_piezo,
                         piezo_bending, laminate_dielectric),
}


def _laminate_coupled_density(g, p, ops):
    """The six laminate densities summed, with the two terms linear in κ over one square
    root, −(ε0ᵀ B κ̃ + z̄ φ (pē)ᵀ κ̃)/‖n‖: the same function, but SymPy differentiates one
    quotient by ‖n‖ instead of two (fewer operations in the Hessian)."""
    eps = membrane_strain(g["rx"], g["ry"])
    nn, kappa_n = scaled_curvature(g)
    coupling = laminate_piezo.density(g, p, ops) + laminate_dielectric.density(g, p, ops)
    quadratic = laminate_membrane.density(g, p, ops) + laminate_bending.density(g, p, ops)
    pe = (p["pe31"], p["pe32"], p["pe36"])
    linear = section_form(eps, kappa_n, {k[1:]: p[k] for k in section_params("B")}) \
        + p["zbar"] * g["phi"] * sum(a * b for a, b in zip(pe, kappa_n, strict=True))
    return quadratic + coupling - linear / ops.sqrt(nn)


#: bundles whose density is written out rather than summed (tests compare with the sum)
DENSITIES = {"laminate_coupled": _laminate_coupled_density}


def bundle(name: str) -> SimpleNamespace:
    """A module-like effect whose density is the sum of the components' densities."""
    parts = {**BUNDLES, **LAMINATE_BUNDLES}[name]
    params: list[str] = []
    doc: dict[str, str] = {}
    for part in parts:
        for p in part.PARAMS:
            if p not in params:
                params.append(p)
                doc[p] = part.PARAM_DOC[p]

    def density(g, p, ops):
        return sum(part.density(g, p, ops) for part in parts)

    density = DENSITIES.get(name, density)

    return SimpleNamespace(
        NAME=name,
        MECH=tuple(q for q in MECH_ORDER if any(q in part.MECH for part in parts)),
        ELEC=tuple(q for q in ELEC_ORDER if any(q in part.ELEC for part in parts)),
        PARAMS=tuple(params),
        PARAM_DOC=doc,
        COMPONENTS=tuple(part.NAME for part in parts),
        density=density,
        __doc__=f"Fused kernel: {' + '.join(part.NAME for part in parts)} "
                "(the sum of their densities; see codegen/effects/bundles.py).",
    )


FUSED = tuple(bundle(name) for name in BUNDLES)
LAMINATE_FUSED = tuple(bundle(name) for name in LAMINATE_BUNDLES)
