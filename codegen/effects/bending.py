"""Bending energy: U_b = ∫ ½ (h³/12) κᵀ c̄ κ dA with the unit-normal curvature (FORMULATION §2).

κ = [r_xx·n̂, r_yy·n̂, 2 r_xy·n̂] with n̂ = n/‖n‖, n = r_x × r_y, flat reference (K = 0).
The density is quadratic in κ, so it is written with the unnormalised κ̃ = ‖n‖ κ and
one division by n·n: the same function with no square root to differentiate.
"""

from .common import cross, dot, plane_stress_form

NAME = "bending"
MECH = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC = ()
PARAMS = ("h", "young", "poisson")
PARAM_DOC = {"h": "thickness, m", "young": "Young's modulus, Pa", "poisson": "Poisson's ratio"}


def density(g, p, ops):
    n = cross(g["rx"], g["ry"])
    kappa_n = (dot(g["rxx"], n), dot(g["ryy"], n), 2 * dot(g["rxy"], n))
    h = p["h"]
    return h**3 / 24 * plane_stress_form(kappa_n, kappa_n, p["young"], p["poisson"]) / dot(n, n)
