"""Derived fields of a state: strains, stress resultants, electric field and displacement,
surface charge (docs/physics.md, "Derived fields").

Everything here is evaluated from the interpolated position r and its derivatives (the
generated shape-function table, ``generated/shape.py``) and from each layer's potential
difference, through the same strain measures and section constants the kernels use:

- membrane strain ε0 = [½(r_x·r_x − 1), ½(r_y·r_y − 1), r_x·r_y] (Green–Lagrange);
- curvature κ = [r_xx·n̂, r_yy·n̂, 2 r_xy·n̂], n̂ = r_x × r_y / ‖r_x × r_y‖ (engineering
  twist; flat reference);
- with the section's enthalpy per area
  W = ½ ε0ᵀAε0 − ε0ᵀBκ + ½ κᵀDκ + Σ_k φ_k (p_k ē_k)ᵀ(ε0 − z̄_k κ) − ½ Σ_k χ̄33,k φ_k²/h_k
  (A, B, D and the per-layer constants from ``generated/sections.py``, or h c̄, 0, h³/12 c̄
  and the material's ē, χ̄33 for a single layer), the membrane forces N = ∂W/∂ε0 (N/m)
  and the bending moments M = ∂W/∂κ (N m/m), the twist moment conjugate to 2κ_xy;
- per piezoelectric layer k: the charge per unit area on the electrode φ_k is measured at
  (the layer's top face) σ_k = −∂W/∂φ_k = χ̄33,k φ_k/h_k − (p_k ē_k)ᵀ(ε0 − z̄_k κ) (C/m²),
  the field along the poling E_k = −p_k φ_k/h_k (V/m, −φ_k/pitch along the fibres of a
  d33-mode ply) and, for a d31-mode layer, the displacement along the poling
  D_k = −p_k σ_k = ē_kᵀ ε(z̄_k) + χ̄33,k E_k (C/m², averaged over the layer's thickness).

Nodal values (the ParaView files) of κ, N and M, which involve second derivatives that
jump between elements, are the average of the adjacent elements' corner values.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SceneError
from ..generated import shape
from ..scene.materials import OrthotropicMaterial
from ..scene.schema import Scene

if TYPE_CHECKING:
    from ..fem.mesh import PlateMesh

__all__ = ["Kinematics", "LayerLaw", "SectionLaw", "at_points", "curvature", "locate",
           "membrane_strain", "nodal_fields", "section_law"]


@dataclass(frozen=True)
class LayerLaw:
    """One piezoelectric layer's constants (``name`` "" for a plate of one [material])."""

    name: str
    pe: np.ndarray  # p_k ē_k on [ε_xx, ε_yy, γ_xy], C/m²
    zbar: float  # mid-height above the reference surface, m
    h: float  # thickness, m
    chi33: float  # permittivity at constant in-plane strain, F/m
    poling: int  # +1 or −1
    field_length: float  # the length its potential drops over (h, or a d33 ply's pitch)
    d33_mode: bool


@dataclass(frozen=True)
class SectionLaw:
    """A, B, D (3×3 on [ε_xx, ε_yy, γ_xy]) and the piezoelectric layers, bottom to top."""

    A: np.ndarray
    B: np.ndarray
    D: np.ndarray
    layers: tuple[LayerLaw, ...]


def section_law(scene: Scene) -> SectionLaw:
    """The constitutive constants of ``scene``'s section (the kernels' parameters)."""
    from .section import section_of

    section = section_of(scene)
    h = section.thickness
    if section.single is not None:
        m = section.single
        c = m.plane_stress_stiffness()
        layers: tuple[LayerLaw, ...] = ()
        if m.is_piezoelectric:
            layers = (LayerLaw(section.piezo[0].name, np.array([m.e31, m.e32, 0.0]), 0.0, h,
                               m.chi33_bar, 1, h, False),)
        return SectionLaw(h * c, np.zeros((3, 3)), h**3 / 12.0 * c, layers)
    out = []
    for layer in section.piezo:
        k, ply = layer.constants, scene.layers[layer.index]
        d33 = isinstance(ply.material, OrthotropicMaterial) and ply.material.mode == "d33"
        pitch = (ply.material.pitch or ply.thickness) if d33 else k["h"]  # type: ignore[union-attr]
        out.append(LayerLaw(layer.name, np.array([k["pe31"], k["pe32"], k["pe36"]]),
                            k["zbar"], k["h"], k["chi33"], int(ply.poling or 1), pitch, d33))
    return SectionLaw(section.matrix("A"), section.matrix("B"), section.matrix("D"),
                      tuple(out))


# ------------------------------------------------------------------ kinematics
@dataclass(frozen=True)
class Kinematics:
    """r and its derivatives at points, each (n, 3); per layer (φ, φ_x, φ_y), each (n, 3)."""

    r: np.ndarray
    rx: np.ndarray
    ry: np.ndarray
    rxx: np.ndarray
    ryy: np.ndarray
    rxy: np.ndarray
    phi: dict[str, np.ndarray]


def locate(mesh: PlateMesh, x: np.ndarray, y: np.ndarray, key: str = "point"
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(element, xi, eta) of reference points (arrays); a point off the plate is an error."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    tol = 1e-9 * max(mesh.length, mesh.width)
    off = (x < -tol) | (x > mesh.length + tol) | (y < -tol) | (y > mesh.width + tol)
    if off.any():
        k = int(np.flatnonzero(off)[0])
        raise SceneError(key, f"point ({x[k]:g}, {y[k]:g}) is outside the plate",
                         f"x in [0, {mesh.length:g}], y in [0, {mesh.width:g}]")
    i = np.clip(np.floor(x / mesh.dx).astype(int), 0, mesh.nx - 1)
    j = np.clip(np.floor(y / mesh.dy).astype(int), 0, mesh.ny - 1)
    lookup = np.empty((mesh.nx, mesh.ny), dtype=int)
    lookup[mesh.element_grid[:, 0], mesh.element_grid[:, 1]] = np.arange(mesh.n_elements)
    return lookup[i, j], x / mesh.dx - i, y / mesh.dy - j


def at_points(mesh: PlateMesh, q: np.ndarray, phis: dict[str, np.ndarray], element: np.ndarray,
              xi: np.ndarray, eta: np.ndarray, table: np.ndarray | None = None) -> Kinematics:
    """Interpolate the nodal q (n_nodes, 9: r, r_x, r_y) and each layer's (φ, φ_x, φ_y)
    at points (element, xi, eta), with the shape functions' derivatives (``table``: their
    shape table at the points, if known)."""
    if table is None:
        table = shape.table(xi, eta, mesh.dx, mesh.dy)  # (n, 6, 12)
    nodes = mesh.elements[element]  # (n, 4)

    def interp(field: np.ndarray) -> np.ndarray:  # (n, 6, k): value and derivatives
        coeffs = field[nodes].reshape(len(element), table.shape[2], -1)
        return np.einsum("nrs,nsk->nrk", table, coeffs)

    g = interp(q)
    layers = {name: interp(phi)[:, :3, 0] for name, phi in phis.items()}
    return Kinematics(g[:, 0], g[:, 1], g[:, 2], g[:, 3], g[:, 4], g[:, 5], layers)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def membrane_strain(k: Kinematics) -> np.ndarray:
    """(n, 3) Green–Lagrange membrane strain [ε_xx, ε_yy, γ_xy]."""
    return np.column_stack([0.5 * (_dot(k.rx, k.rx) - 1.0), 0.5 * (_dot(k.ry, k.ry) - 1.0),
                            _dot(k.rx, k.ry)])


def curvature(k: Kinematics) -> np.ndarray:
    """(n, 3) curvature [κ_xx, κ_yy, 2κ_xy] along the unit normal (1/m)."""
    n = np.cross(k.rx, k.ry)
    n = n / np.linalg.norm(n, axis=1)[:, None]
    return np.column_stack([_dot(k.rxx, n), _dot(k.ryy, n), 2.0 * _dot(k.rxy, n)])


def _layer_strain(layer: LayerLaw, eps: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    return eps - layer.zbar * kappa  # ε(z̄_k) = ε0 − z̄_k κ


def quantities(law: SectionLaw, k: Kinematics) -> dict[str, np.ndarray]:
    """Every derived quantity at the points of ``k`` (see the module docstring): names as
    in the result files (``<name>_<layer>`` per layer of a stack)."""
    eps, kappa = membrane_strain(k), curvature(k)
    n_force = eps @ law.A - kappa @ law.B  # A, B, D symmetric
    moment = -eps @ law.B + kappa @ law.D
    out: dict[str, np.ndarray] = {"membrane_strain": eps, "curvature": kappa}
    stack = len(law.layers) > 1
    for layer in law.layers:
        if layer.name not in k.phi:
            continue
        phi = k.phi[layer.name][:, 0]
        n_force = n_force + phi[:, None] * layer.pe
        moment = moment - (layer.zbar * phi)[:, None] * layer.pe
        sigma = layer.chi33 * phi / layer.h - _layer_strain(layer, eps, kappa) @ layer.pe
        tail = f"_{layer.name}" if stack else ""
        out["electric_field" + tail] = -layer.poling * phi / layer.field_length
        if not layer.d33_mode:
            out["electric_displacement" + tail] = -layer.poling * sigma
        out["charge_density" + tail] = sigma
    out["membrane_force"] = n_force
    out["bending_moment"] = moment
    return out


@lru_cache(maxsize=8)
def _corners(mesh: PlateMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every element's corners: element, node, the shape table there, each node's count
    (the same for every step of a run)."""
    elements = np.repeat(np.arange(mesh.n_elements), 4)
    corners = mesh.elements.ravel()
    local = (mesh.grid_index[corners] - mesh.element_grid[elements]).astype(float)  # 0 or 1
    table = shape.table(local[:, 0], local[:, 1], mesh.dx, mesh.dy)
    return elements, corners, table, np.bincount(corners, minlength=mesh.n_nodes).astype(float)


def nodal_fields(mesh: PlateMesh, law: SectionLaw, q: np.ndarray, phis: dict[str, np.ndarray]
                 ) -> dict[str, np.ndarray]:
    """The derived quantities at the nodes: each element's corner values, averaged over the
    elements that share the node."""
    elements, corners, table, count = _corners(mesh)
    values = quantities(law, at_points(mesh, q, phis, elements, table[:, 0, 0], table[:, 0, 0],
                                       table))
    out = {}
    for name, v in values.items():
        total = np.zeros((mesh.n_nodes,) + v.shape[1:])
        np.add.at(total, corners, v)
        out[name] = total / count.reshape((-1,) + (1,) * (v.ndim - 1))
    return out
