"""Small algebra shared by the densities (works on SymPy and CasADi scalars alike)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

EPSILON_0 = 8.8541878128e-12  # F/m, vacuum permittivity


def dot(a: Sequence[Any], b: Sequence[Any]) -> Any:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Sequence[Any], b: Sequence[Any]) -> list[Any]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def membrane_strain(rx: Sequence[Any], ry: Sequence[Any]) -> tuple[Any, Any, Any]:
    """Green–Lagrange membrane strain [ε_xx, ε_yy, γ_xy] for a flat reference (A = I)."""
    return (dot(rx, rx) - 1) / 2, (dot(ry, ry) - 1) / 2, dot(rx, ry)


def plane_stress_form(a: Sequence[Any], b: Sequence[Any], young: Any, poisson: Any) -> Any:
    """aᵀ c̄ b with the isotropic plane-stress stiffness c̄ (Voigt, engineering shear)."""
    c = young / (1 - poisson**2)
    return c * (a[0] * b[0] + poisson * (a[0] * b[1] + a[1] * b[0]) + a[1] * b[1]
                + (1 - poisson) / 2 * a[2] * b[2])


def piezo_stress_constants(young: Any, poisson: Any, d31: Any, d32: Any) -> tuple[Any, Any]:
    """ē31, ē32 of the layer from ē = d̄ c̄ (FORMULATION §4)."""
    c = young / (1 - poisson**2)
    return c * (d31 + poisson * d32), c * (d32 + poisson * d31)


#: the datasheet constants the layer constants are derived from
DATASHEET = ("young", "poisson", "d31", "d32", "rel_permittivity")


def layer_constants(p: dict[str, Any]) -> dict[str, Any]:
    """The derived constants of a thin piezoelectric layer in plane stress (FORMULATION §4),
    from the datasheet ``p`` (keys :data:`DATASHEET`): the piezoelectric stress constants
    ``e31``, ``e32`` (C/m²), the permittivity at constant stress ``chi_T`` and at constant
    in-plane strain ``chi33_bar`` (F/m). The densities and the runtime's materials both use
    these (the catalog carries them as a generated function)."""
    e31, e32 = piezo_stress_constants(p["young"], p["poisson"], p["d31"], p["d32"])
    chi_t = p["rel_permittivity"] * EPSILON_0
    return {"e31": e31, "e32": e32, "chi_T": chi_t,
            "chi33_bar": chi_t - (p["d31"] * e31 + p["d32"] * e32)}


#: the six independent entries of a symmetric 3×3 section matrix on [ε_xx, ε_yy, γ_xy]
#: (Voigt indices 1, 2, 6), in kernel parameter order
VOIGT_PAIRS = ("11", "12", "16", "22", "26", "66")
_VOIGT_INDEX = {"11": (0, 0), "12": (0, 1), "16": (0, 2), "22": (1, 1), "26": (1, 2),
                "66": (2, 2)}


def section_form(a: Sequence[Any], b: Sequence[Any], m: dict[str, Any]) -> Any:
    """aᵀ M b with the symmetric M given by its six entries ``m["11"] … m["66"]``."""
    total = 0
    for key, (i, j) in _VOIGT_INDEX.items():
        total += m[key] * (a[i] * b[j] if i == j else a[i] * b[j] + a[j] * b[i])
    return total


def section_params(prefix: str) -> tuple[str, ...]:
    """Kernel parameter names of a section matrix: ``A11, A12, A16, A22, A26, A66``."""
    return tuple(f"{prefix}{ij}" for ij in VOIGT_PAIRS)


def scaled_curvature(g: dict[str, Any]) -> tuple[Any, tuple[Any, Any, Any]]:
    """n·n and κ̃ = ‖n‖ κ = [r_xx·n, r_yy·n, 2 r_xy·n] with n = r_x × r_y (flat reference):
    κ = κ̃ / ‖n‖, so a density quadratic in κ needs no square root."""
    n = cross(g["rx"], g["ry"])
    return dot(n, n), (dot(g["rxx"], n), dot(g["ryy"], n), 2 * dot(g["rxy"], n))
