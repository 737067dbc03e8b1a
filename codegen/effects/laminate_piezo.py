"""Piezoelectric coupling of one layer of a stack, membrane part (FORMULATION §13):
H_pe,k = ∫ φ_k (p_k ē_k)ᵀ ε0 dA.

φ_k is the layer's own potential difference (top minus bottom of layer k), on the same 12
shape functions as today's φ: the kernel is called once per piezoelectric layer with that
layer's e_E. p_k ē_k are the layer's plane-stress stress constants rotated to the plate
axes and signed by the poling (generated/sections.py), three components: a rotated ply
couples φ to the shear γ_xy too. With pe36 = 0, (pe31, pe32) = (ē31, ē32) it is ``piezo``.
"""

from .common import membrane_strain

NAME = "laminate_piezo"
MECH = ("rx", "ry")
ELEC = ("phi",)
PARAMS = ("pe31", "pe32", "pe36")
PARAM_DOC = {"pe31": "p_k ē_k on ε_xx, C/m²", "pe32": "p_k ē_k on ε_yy, C/m²",
             "pe36": "p_k ē_k on γ_xy, C/m²"}


def density(g, p, ops):
    eps = membrane_strain(g["rx"], g["ry"])
    return g["phi"] * (p["pe31"] * eps[0] + p["pe32"] * eps[1] + p["pe36"] * eps[2])
