"""Fused kernels: the sum of several effects' densities, derived and emitted as one kernel.

Each effect keeps its own module and its own kernel (a scene pays only for the effects it
calls for). When a scene's active kernels are exactly a bundle's components, the runtime
calls the bundle instead: one gather and one Bᵀ H B contraction instead of one per effect,
the same energy, force and Jacobian (a test compares them to round-off). Measured at 5×5
Gauss: the coupled set as four kernels 48 µs per element with the Jacobian, fused 30 µs.
"""

from __future__ import annotations

from types import ModuleType, SimpleNamespace

from . import (
    LAYER_SEPARATOR,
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
from .common import membrane_strain, scaled_curvature, section_form, section_params

MECH_ORDER = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC_ORDER = ("phi", "phix", "phiy", "phi_2", "phix_2", "phiy_2")


def _suffix(layer: int) -> str:
    """Layer 1 keeps the plain names (phi, zbar, …); layer k reads phi_k, zbar_k, …"""
    return "" if layer == 1 else f"{LAYER_SEPARATOR}{layer}"


def on_layer(part: ModuleType, layer: int) -> SimpleNamespace:
    """A per-layer effect (laminate_piezo, piezo_bending, laminate_dielectric) on the
    ``layer``-th piezoelectric layer of a multi-layer kernel: it reads that layer's
    potential (phi_k, phix_k, phiy_k: the k-th 12 coordinates of eE) and its parameters
    (zbar_k, pe31_k, …). Its NAME stays the kernel's, so the components name kernels."""
    suffix = _suffix(layer)

    def density(g, p, ops):
        local = {**{q: g[q] for q in part.MECH}, **{q: g[q + suffix] for q in part.ELEC}}
        return part.density(local, {q: p[q + suffix] for q in part.PARAMS}, ops)

    return SimpleNamespace(
        NAME=part.NAME, LABEL=f"{part.NAME} (layer {layer})", MECH=part.MECH,
        ELEC=tuple(q + suffix for q in part.ELEC),
        PARAMS=tuple(q + suffix for q in part.PARAMS),
        PARAM_DOC={q + suffix: f"layer {layer}: {part.PARAM_DOC[q]}" for q in part.PARAMS},
        density=density)


BUNDLES: dict[str, tuple[ModuleType, ...]] = {
    "coupled": (membrane, bending, piezo, dielectric),
    "coupled_inplane": (membrane, piezo, dielectric),
    "shell": (membrane, bending),
}
#: Fused kernels of a layered section with one piezoelectric layer (its φ_k in e_E, the
#: same 12 slots as every kernel): catalogued apart with the laminate kernels, so no scene
#: of today is matched to them.
LAMINATE_BUNDLES: dict[str, tuple[ModuleType | SimpleNamespace, ...]] = {
    "laminate_coupled": (laminate_membrane, laminate_bending, membrane_bending, laminate_piezo,
                         piezo_bending, laminate_dielectric),
    # two piezoelectric layers (a bimorph, or a unimorph with an electroded sensor layer):
    # eE[n_elem][24] holds layer 1's 12 coordinates of φ, then layer 2's
    "laminate_coupled2": (laminate_membrane, laminate_bending, membrane_bending, laminate_piezo,
                          piezo_bending, laminate_dielectric, on_layer(laminate_piezo, 2),
                          on_layer(piezo_bending, 2), on_layer(laminate_dielectric, 2)),
}


def _laminate_density(layers: int):
    """The laminate densities of a stack with ``layers`` piezoelectric layers summed, with
    the terms linear in κ over one square root, −(ε0ᵀ B κ̃ + Σ_k z̄_k φ_k (pē_k)ᵀ κ̃)/‖n‖: the
    same function as the sum of the parts, but SymPy differentiates one quotient by ‖n‖
    instead of one per term (laminate_coupled: 3958 operations in W+dW+H, against 4553)."""

    def density(g, p, ops):
        eps = membrane_strain(g["rx"], g["ry"])
        nn, kappa_n = scaled_curvature(g)
        total = laminate_membrane.density(g, p, ops) + laminate_bending.density(g, p, ops)
        linear = section_form(eps, kappa_n, {k[1:]: p[k] for k in section_params("B")})
        for layer in range(1, layers + 1):
            sx = _suffix(layer)
            local = {**g, **{q: g[q + sx] for q in ("phi", "phix", "phiy")}}
            params = {q: p[q + sx] for q in (*laminate_piezo.PARAMS, *laminate_dielectric.PARAMS,
                                             "zbar")}
            total += laminate_piezo.density(local, params, ops) \
                + laminate_dielectric.density(local, params, ops)
            pe = (params["pe31"], params["pe32"], params["pe36"])
            linear += params["zbar"] * local["phi"] * sum(
                a * b for a, b in zip(pe, kappa_n, strict=True))
        return total - linear / ops.sqrt(nn)

    return density


#: bundles whose density is written out rather than summed (tests compare with the sum)
DENSITIES = {"laminate_coupled": _laminate_density(1), "laminate_coupled2": _laminate_density(2)}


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

    def summed(g, p, ops):
        return sum(part.density(g, p, ops) for part in parts)

    labels = [getattr(part, "LABEL", part.NAME) for part in parts]

    return SimpleNamespace(
        NAME=name,
        MECH=tuple(q for q in MECH_ORDER if any(q in part.MECH for part in parts)),
        ELEC=tuple(q for q in ELEC_ORDER if any(q in part.ELEC for part in parts)),
        PARAMS=tuple(params),
        PARAM_DOC=doc,
        COMPONENTS=tuple(part.NAME for part in parts),
        density=DENSITIES.get(name, summed),
        __doc__=f"Fused kernel: {' + '.join(labels)} "
                "(the sum of their densities; see codegen/effects/bundles.py).",
    )


FUSED = tuple(bundle(name) for name in BUNDLES)
LAMINATE_FUSED = tuple(bundle(name) for name in LAMINATE_BUNDLES)
