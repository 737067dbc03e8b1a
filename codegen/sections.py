"""Layered sections (FORMULATION §4, §13): a ply's reduced constants, derived symbolically.

A ply is orthotropic in its own axes (1 along the fibres, 2 across, 3 the plate normal)
with E1, E2, G12, ν12, rotated by the ply angle θ about the normal (axis 1 at θ from x,
counter-clockwise). Derived here and emitted as plain Python into generated/sections.py,
so the runtime never needs SymPy:

- c̄ = Tᵀ Q T, the plane-stress stiffness on [ε_xx, ε_yy, γ_xy], with Q the ply-axes one
  and T the strain rotation (plate axes -> ply axes, engineering shear);
- ē = c̄ d̄ with d̄ = T⁻¹ [d31, d32, 0] the ply's strain constants in plate axes (§4's
  ē = d̄ c̄), which is Tᵀ (Q [d31, d32, 0]): the ply-axes ē rotated as a stress;
- χ̄33 = χ^T − d̄·ē (a scalar: the same in either axes);
- an MFC P1 ply (d33 mode, interdigitated electrodes of pitch p): the field runs along the
  fibres, E_1 = −φ/p, so ∫ over the layer of −εᵀ ē_1 E_1 gives the same kernels as a d31
  ply with φ's coupling scaled by h/p and ē_1 = Tᵀ Q [d33, d31, 0] (d33 along the fibre,
  d31 across), and the φ² permittivity term χ̄ h/p² (written as the kernels' χ̄33/h with
  χ̄33 = χ̄ h²/p²).

The isotropic ply is E1 = E2 = E, G12 = E/(2(1+ν)), ν12 = ν; at θ = 0 its constants are
common.layer_constants' (a test compares them symbolically).
"""

from __future__ import annotations

import sympy as sp

from .effects.common import _VOIGT_INDEX, EPSILON_0, VOIGT_PAIRS

#: a ply's inputs, in the generated function's order (θ in radians)
PLY_INPUTS = ("e1", "e2", "g12", "nu12", "theta", "d31", "d32", "rel_permittivity")
MFC_INPUTS = ("e1", "e2", "g12", "nu12", "theta", "d33", "d31", "rel_permittivity", "h",
              "pitch")


def ply_axes_stiffness(e1, e2, g12, nu12) -> sp.Matrix:
    """Q: the orthotropic plane-stress stiffness in ply axes on [ε11, ε22, γ12]."""
    nu21 = nu12 * e2 / e1
    det = 1 - nu12 * nu21
    return sp.Matrix([[e1 / det, nu12 * e2 / det, 0], [nu12 * e2 / det, e2 / det, 0],
                      [0, 0, g12]])


def strain_rotation(theta) -> sp.Matrix:
    """T: [ε11, ε22, γ12] (ply axes) = T [ε_xx, ε_yy, γ_xy] (plate axes)."""
    c, s = sp.cos(theta), sp.sin(theta)
    return sp.Matrix([[c**2, s**2, c * s], [s**2, c**2, -c * s],
                      [-2 * c * s, 2 * c * s, c**2 - s**2]])


def _stiffness_entries(cbar: sp.Matrix) -> dict[str, sp.Expr]:
    return {f"c{ij}": sp.expand(cbar[i, j]) for ij, (i, j) in _VOIGT_INDEX.items()}


def ply_constants(s: dict[str, sp.Expr]) -> dict[str, sp.Expr]:
    """c11 … c66 (Pa), e31, e32, e36 (C/m²), chi_T, chi33_bar (F/m) of a d31-mode ply."""
    q = ply_axes_stiffness(s["e1"], s["e2"], s["g12"], s["nu12"])
    t = strain_rotation(s["theta"])
    cbar = t.T * q * t
    d_ply = sp.Matrix([s["d31"], s["d32"], 0])
    # ē = c̄ d̄ with d̄ = T⁻¹ d̄_ply (strain-like) is Tᵀ (Q d̄_ply): no inverse to simplify
    e_plate = t.T * (q * d_ply)
    chi_t = s["rel_permittivity"] * EPSILON_0
    out = _stiffness_entries(cbar)
    out.update({f"e3{k}": sp.expand(e_plate[i]) for i, k in enumerate("126")})
    out["chi_T"] = chi_t
    # d̄·ē is invariant; in ply axes it is the short expression
    out["chi33_bar"] = chi_t - sp.expand((d_ply.T * q * d_ply)[0, 0])
    return out


def mfc_p1_constants(s: dict[str, sp.Expr]) -> dict[str, sp.Expr]:
    """The equivalent constants of an MFC P1 (d33-mode) ply for the d31 kernels: c11 … c66,
    e31, e32, e36 = (h/p) ē_1 in plate axes (C/m²), chi_T, chi33_bar = χ̄ h²/p² (F/m)."""
    q = ply_axes_stiffness(s["e1"], s["e2"], s["g12"], s["nu12"])
    t = strain_rotation(s["theta"])
    d_ply = sp.Matrix([s["d33"], s["d31"], 0])
    e_plate = t.T * (q * d_ply)
    ratio = s["h"] / s["pitch"]
    chi_t = s["rel_permittivity"] * EPSILON_0
    out = _stiffness_entries(t.T * q * t)
    out.update({f"e3{k}": sp.expand(ratio * e_plate[i]) for i, k in enumerate("126")})
    out["chi_T"] = chi_t
    out["chi33_bar"] = sp.expand((chi_t - (d_ply.T * q * d_ply)[0, 0]) * ratio**2)
    return out


def isotropic_ply(young, poisson) -> dict[str, sp.Expr]:
    """E1 = E2 = E, G12 = E/(2(1+ν)), ν12 = ν."""
    return {"e1": young, "e2": young, "g12": young / (2 * (1 + poisson)), "nu12": poisson}


def thickness_weights(lo, hi) -> dict[str, sp.Expr]:
    """∫ z^n dz over [lo, hi], n = 0, 1, 2: a ply's share of A, B, D (§13's sums)."""
    z = sp.Symbol("z", real=True)
    return {m: sp.integrate(z**n, (z, lo, hi)) for n, m in enumerate("ABD")}


__all__ = ["PLY_INPUTS", "MFC_INPUTS", "VOIGT_PAIRS", "ply_constants", "mfc_p1_constants",
           "isotropic_ply", "thickness_weights"]
