"""Membrane–bending coupling of a layered section: U_mb = −∫ ε0ᵀ B κ dA (FORMULATION §13).

B = Σ c̄_k (z_k² − z_{k−1}²)/2: zero for a stack symmetric about the reference surface, so
this effect is called only when B ≠ 0 (unimorphs, a reference surface off the mid-plane).
The sign follows from ε(z) = ε0 − z κ in ½ ∫ ε(z)ᵀ c̄ ε(z) dz. Linear in κ = κ̃/‖n‖, so
unlike the bending densities it needs the square root of n·n.
"""

from .common import membrane_strain, scaled_curvature, section_form, section_params

NAME = "membrane_bending"
MECH = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC = ()
PARAMS = section_params("B")
PARAM_DOC = {p: "membrane-bending coupling B, N" for p in PARAMS}


def density(g, p, ops):
    eps = membrane_strain(g["rx"], g["ry"])
    nn, kappa_n = scaled_curvature(g)
    return -section_form(eps, kappa_n, {k[1:]: p[k] for k in PARAMS}) / ops.sqrt(nn)
