"""Piezoelectric coupling of one layer of a stack, bending part (FORMULATION §13):
H_pb,k = −∫ z̄_k φ_k (p_k ē_k)ᵀ κ dA.

The term that makes a voltage bend a unimorph or a bimorph: the layer's mid-height z̄_k
above the reference surface times its membrane coupling, through ε(z) = ε0 − z κ. Called
only when z̄_k ≠ 0, once per piezoelectric layer with that layer's e_E, like
``laminate_piezo``. Linear in κ = κ̃/‖n‖ (one square root).
"""

from .common import scaled_curvature

NAME = "piezo_bending"
MECH = ("rx", "ry", "rxx", "ryy", "rxy")
ELEC = ("phi",)
PARAMS = ("zbar", "pe31", "pe32", "pe36")
PARAM_DOC = {"zbar": "mid-height of the layer above the reference surface, m",
             "pe31": "p_k ē_k on κ_xx, C/m²", "pe32": "p_k ē_k on κ_yy, C/m²",
             "pe36": "p_k ē_k on the twist 2κ_xy, C/m²"}


def density(g, p, ops):
    nn, kappa_n = scaled_curvature(g)
    coupling = p["pe31"] * kappa_n[0] + p["pe32"] * kappa_n[1] + p["pe36"] * kappa_n[2]
    return -p["zbar"] * g["phi"] * coupling / ops.sqrt(nn)
