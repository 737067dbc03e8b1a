"""Laminate bending energy: U_b = ∫ ½ κᵀ D κ dA, unit-normal curvature (FORMULATION §2, §13).

D = Σ c̄_k (z_k³ − z_{k−1}³)/3 of a layered section, anisotropic in general (D16, D26 ≠ 0
for rotated plies, so the twist couples to the curvatures, unlike ``bending``). As in
``bending`` the density is written with κ̃ = ‖n‖ κ and one division by n·n.
"""

from .common import scaled_curvature, section_form, section_params

NAME = "laminate_bending"
MECH = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC = ()
PARAMS = section_params("D")
PARAM_DOC = {p: "bending stiffness D, N m" for p in PARAMS}


def density(g, p, ops):
    nn, kappa_n = scaled_curvature(g)
    return section_form(kappa_n, kappa_n, {k[1:]: p[k] for k in PARAMS}) / (2 * nn)
