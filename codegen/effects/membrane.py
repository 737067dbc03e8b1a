"""Membrane strain energy: U_m = ∫ ½ h ε0ᵀ c̄ ε0 dA (FORMULATION §5)."""

from .common import membrane_strain, plane_stress_form

NAME = "membrane"
MECH = ("rx", "ry")
ELEC = ()
PARAMS = ("h", "young", "poisson")
PARAM_DOC = {"h": "thickness, m", "young": "Young's modulus, Pa", "poisson": "Poisson's ratio"}


def density(g, p, ops):
    eps = membrane_strain(g["rx"], g["ry"])
    return p["h"] / 2 * plane_stress_form(eps, eps, p["young"], p["poisson"])
