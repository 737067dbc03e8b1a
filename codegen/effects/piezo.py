"""Piezoelectric coupling: H_pe = ∫ φ (ē31 ε0_xx + ē32 ε0_yy) dA (FORMULATION §5).

From −∫∫ εᵀēᵀẼ dz dA with the referential field Ẽ_z = −φ/h: the thickness cancels and the
bending part integrates to zero for a layer symmetric about the mid-surface.
"""

from .common import membrane_strain, piezo_stress_constants

NAME = "piezo"
MECH = ("rx", "ry")
ELEC = ("phi",)
PARAMS = ("young", "poisson", "d31", "d32")
PARAM_DOC = {"young": "Young's modulus, Pa", "poisson": "Poisson's ratio",
             "d31": "strain constant, C/N", "d32": "strain constant, C/N"}


def density(g, p, ops):
    e31, e32 = piezo_stress_constants(p["young"], p["poisson"], p["d31"], p["d32"])
    eps_xx, eps_yy, _ = membrane_strain(g["rx"], g["ry"])
    return g["phi"] * (e31 * eps_xx + e32 * eps_yy)
