"""Dielectric enthalpy: H_d = −∫ ½ [h χ̄11 φ_x² + h χ̄22 φ_y² + χ̄33 φ²/h] dA (FORMULATION §4–5).

χ̄11 = χ̄22 = χ^T (isotropic in-plane choice), χ̄33 = χ^T − (d31 ē31 + d32 ē32): the
permittivity at constant in-plane strain.
"""

from .common import layer_constants

NAME = "dielectric"
MECH = ()
ELEC = ("phi", "phix", "phiy")
PARAMS = ("h", "rel_permittivity", "young", "poisson", "d31", "d32")
PARAM_DOC = {"h": "thickness, m", "rel_permittivity": "ε_r at constant stress",
             "young": "Young's modulus, Pa", "poisson": "Poisson's ratio",
             "d31": "strain constant, C/N", "d32": "strain constant, C/N"}


def density(g, p, ops):
    constants = layer_constants(p)
    chi_t, chi_33 = constants["chi_T"], constants["chi33_bar"]
    h = p["h"]
    return -(h * chi_t * (g["phix"] ** 2 + g["phiy"] ** 2) + chi_33 * g["phi"] ** 2 / h) / 2
