"""Fused kernels: the sum of several effects' densities, derived and emitted as one kernel.

Each effect keeps its own module and its own kernel (a scene pays only for the effects it
calls for). When a scene's active kernels are exactly a bundle's components, the runtime
calls the bundle instead: one gather and one Bᵀ H B contraction instead of one per effect,
the same energy, force and Jacobian (a test compares them to round-off). Measured at 5×5
Gauss: the coupled set as four kernels 48 µs per element with the Jacobian, fused 30 µs.
"""

from __future__ import annotations

from types import ModuleType, SimpleNamespace

from . import bending, dielectric, membrane, piezo

MECH_ORDER = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC_ORDER = ("phi", "phix", "phiy")

BUNDLES: dict[str, tuple[ModuleType, ...]] = {
    "coupled": (membrane, bending, piezo, dielectric),
    "coupled_inplane": (membrane, piezo, dielectric),
    "shell": (membrane, bending),
}


def bundle(name: str) -> SimpleNamespace:
    """A module-like effect whose density is the sum of the components' densities."""
    parts = BUNDLES[name]
    params: list[str] = []
    doc: dict[str, str] = {}
    for part in parts:
        for p in part.PARAMS:
            if p not in params:
                params.append(p)
                doc[p] = part.PARAM_DOC[p]

    def density(g, p, ops):
        return sum(part.density(g, p, ops) for part in parts)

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
