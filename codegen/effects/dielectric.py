"""Dielectric enthalpy: H_d = −∫ ½ [h χ̄11 φ_x² + h χ̄22 φ_y² + χ̄33 φ²/h] dA (FORMULATION §4–5).

χ̄11 = χ̄22 = χ^T (isotropic in-plane choice), χ̄33 = χ^T − (d31 ē31 + d32 ē32): the
permittivity at constant in-plane strain.
"""

from .common import EPSILON_0, piezo_stress_constants

NAME = "dielectric"
MECH = ()
ELEC = ("phi", "phix", "phiy")
PARAMS = ("h", "rel_permittivity", "young", "poisson", "d31", "d32")
PARAM_DOC = {"h": "thickness, m", "rel_permittivity": "ε_r at constant stress",
             "young": "Young's modulus, Pa", "poisson": "Poisson's ratio",
             "d31": "strain constant, C/N", "d32": "strain constant, C/N"}


def density(g, p, ops):
    e31, e32 = piezo_stress_constants(p["young"], p["poisson"], p["d31"], p["d32"])
    chi_t = p["rel_permittivity"] * EPSILON_0
    chi_33 = chi_t - (p["d31"] * e31 + p["d32"] * e32)
    h = p["h"]
    return -(h * chi_t * (g["phix"] ** 2 + g["phiy"] ** 2) + chi_33 * g["phi"] ** 2 / h) / 2
