"""Dielectric enthalpy of one layer of a stack (FORMULATION §13):
H_d,k = −∫ ½ [h_k χ̄11 φ_k,x² + h_k χ̄22 φ_k,y² + χ̄33,k φ_k²/h_k] dA.

The same energy as ``dielectric`` with the layer's permittivities given directly
(generated/sections.py: χ̄11 = χ̄22 = χ^T, χ̄33,k at constant in-plane strain of the ply),
called once per piezoelectric layer with that layer's e_E.
"""

NAME = "laminate_dielectric"
MECH = ()
ELEC = ("phi", "phix", "phiy")
PARAMS = ("h", "chi11", "chi22", "chi33")
PARAM_DOC = {"h": "layer thickness h_k, m", "chi11": "permittivity χ̄11, F/m",
             "chi22": "permittivity χ̄22, F/m",
             "chi33": "permittivity at constant in-plane strain χ̄33,k, F/m"}


def density(g, p, ops):
    h = p["h"]
    return -(h * (p["chi11"] * g["phix"] ** 2 + p["chi22"] * g["phiy"] ** 2)
             + p["chi33"] * g["phi"] ** 2 / h) / 2
