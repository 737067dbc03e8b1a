"""Laminate membrane energy: U_m = ∫ ½ ε0ᵀ A ε0 dA (FORMULATION §13).

A = Σ c̄_k (z_k − z_{k−1}) of a layered section (generated/sections.py), anisotropic in
general (rotated or orthotropic plies give A16, A26 ≠ 0). A centred single isotropic layer
keeps the ``membrane`` kernel (A = h c̄): this one is for every other stack.
"""

from .common import membrane_strain, section_form, section_params

NAME = "laminate_membrane"
MECH = ("rx", "ry")
ELEC = ()
PARAMS = section_params("A")
PARAM_DOC = {p: "membrane stiffness A, N/m" for p in PARAMS}


def density(g, p, ops):
    eps = membrane_strain(g["rx"], g["ry"])
    return section_form(eps, eps, {k[1:]: p[k] for k in PARAMS}) / 2
