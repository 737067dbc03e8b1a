"""The plate's section: what its layers add up to (docs/physics.md, "Layered sections").

A plate of one ``[material]``, or a ``[[layer]]`` stack of one isotropic layer centred on
the reference surface, is a *single-layer* section: it runs the single-layer kernels
(``membrane``, ``bending``, ``piezo``, ``dielectric``) with that material. Any other stack
is a *laminate*: the generated section sums (``generated.sections.section``) give its
stiffness A, B, D and, per piezoelectric layer, the constants of that layer's coupling and
dielectric kernels; each piezoelectric layer has its own potential-difference field.

The laminate thresholds: B counts as zero below ``ZERO_RTOL`` of A·H (a symmetric stack
sums to zero up to round-off), and a layer is on the reference surface when its
mid-height is within ``ZERO_RTOL`` of H.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import SceneError
from ..generated import sections
from ..scene.materials import Material, OrthotropicMaterial
from ..scene.schema import Layer, Scene

#: relative size below which B (against A·H) or a layer's mid-height (against H) is zero
ZERO_RTOL = 1e-12
#: the potential field of a plate with one piezoelectric layer (the catalog's name)
SINGLE_FIELD = "electric"


def layer_field(name: str, n_piezo: int) -> str:
    """The DofMap field of a piezoelectric layer: the catalog's "electric" when it is the
    only one, else "electric:<name>" (components "phi:<name>", ...)."""
    return SINGLE_FIELD if n_piezo == 1 else f"{SINGLE_FIELD}:{name}"


@dataclass(frozen=True)
class PiezoLayer:
    """A piezoelectric layer of a laminate: its field and its kernels' parameters."""

    name: str  # the layer's name ("" for a plate of one [material])
    index: int  # its position in the stack, bottom = 0
    field: str  # its DofMap field
    constants: dict[str, float]  # pe31, pe32, pe36, zbar, h, chi11, chi22, chi33 (laminate)

    @property
    def zbar(self) -> float:
        return self.constants.get("zbar", 0.0)


@dataclass(frozen=True)
class Section:
    """The section of a scene's plate (see the module docstring)."""

    thickness: float
    layers: tuple[Layer, ...]  # () for a plate of one [material]
    z: tuple[float, ...]  # the interfaces, bottom to top, the reference surface at 0
    constants: dict[str, float]  # A11 … D66 (laminates; {} for a single layer)
    piezo: tuple[PiezoLayer, ...]
    mass_per_area: float | None  # Σ ρ_k h_k (kg/m²), None if a density is missing
    single: Material | None  # the material of a single-layer section, else None

    @property
    def is_laminate(self) -> bool:
        return self.single is None

    @property
    def fields(self) -> tuple[str, ...]:
        """The potential fields, bottom to top."""
        return tuple(layer.field for layer in self.piezo)

    def matrix(self, which: str) -> np.ndarray:
        """A, B or D (3×3, on [ε_xx, ε_yy, γ_xy])."""
        return sections.matrix(self.constants, which)

    @cached_property
    def coupled(self) -> bool:
        """B ≠ 0 (an asymmetric stack: membrane strain and curvature are coupled)."""
        if not self.is_laminate:
            return False
        a, b = self.matrix("A"), self.matrix("B")
        return bool(np.max(np.abs(b)) > ZERO_RTOL * np.max(np.abs(a)) * self.thickness)

    def off_reference(self, layer: PiezoLayer) -> bool:
        """z̄_k ≠ 0: the layer's voltage bends the plate (laminates only)."""
        return self.is_laminate and abs(layer.zbar) > ZERO_RTOL * self.thickness

    @property
    def membrane_stiffness(self) -> float:
        """The largest membrane stiffness A_ii (N/m): E h for a single layer."""
        if self.single is not None:
            return self.single.young * self.thickness
        return max(self.constants["A11"], self.constants["A22"])

    def potential_per_strain(self) -> float:
        """h |ē| / χ̄33 over the piezoelectric layers: the potential (V) a unit membrane
        strain induces in open circuit; 1 V without coupling."""
        best = 0.0
        if self.single is not None:
            m = self.single
            if m.is_piezoelectric and m.chi33_bar > 0:
                best = self.thickness * max(abs(m.e31), abs(m.e32)) / m.chi33_bar
        else:
            for layer in self.piezo:
                c = layer.constants
                best = max(best, c["h"] * max(abs(c["pe31"]), abs(c["pe32"]),
                                              abs(c["pe36"])) / c["chi33"])
        return best or 1.0

    def describe(self) -> list[str]:
        """The section in words (``piezoancf explain``)."""
        if not self.layers:
            return [f"one layer of {self.single.name if self.single else '?'}, "
                    f"h = {self.thickness:.4g} m (single-layer kernels)"]
        lines = []
        for k, layer in enumerate(self.layers):
            role = ("piezoelectric, poled " + ("up" if (layer.poling or 1) > 0 else "down")
                    if layer.is_piezoelectric else "elastic")
            angle = f", angle {layer.angle:g} deg" if layer.angle is not None else ""
            lines.append(f"layer {k} {layer.name}: {layer.material.name}, "
                         f"h = {layer.thickness:.4g} m, z = [{self.z[k]:.4g}, "
                         f"{self.z[k + 1]:.4g}] m, {role}{angle}")
        if self.single is not None:
            lines.append("one isotropic layer centred on the reference surface: the "
                         "single-layer kernels, B = 0")
            return lines
        lines.append("asymmetric stack: membrane–bending coupling on (B ≠ 0)" if self.coupled
                     else "symmetric about the reference surface: B = 0, no membrane–bending "
                     "coupling")
        for layer in self.piezo:
            where = (f"z̄ = {layer.zbar:.4g} m off the reference surface: its voltage bends "
                     "the plate" if self.off_reference(layer)
                     else "on the reference surface: its voltage only stretches the plate")
            lines.append(f"potential difference phi:{layer.name} ({layer.field}): {where}")
        return lines


def _ply(layer: Layer) -> dict[str, float | str]:
    m = layer.material
    ply: dict[str, float | str] = {"h": layer.thickness}
    if isinstance(m, OrthotropicMaterial):
        ply.update(m.ply())
        ply["theta"] = math.radians(layer.angle or 0.0)
    else:
        ply.update(young=m.young, poisson=m.poisson)
        if m.is_piezoelectric:
            ply.update(d31=m.d31 or 0.0, d32=m.d32 or 0.0,
                       rel_permittivity=m.rel_permittivity or 0.0)
    if layer.is_piezoelectric:
        ply["poling"] = float(layer.poling or 1)
    return ply


def bottom_height(scene: Scene) -> float:
    """z_0, the stack's bottom face below the reference surface (plate.reference)."""
    ref, h = scene.plate.reference, scene.plate.thickness
    if ref == "mid":
        return -0.5 * h
    if ref == "bottom":
        return 0.0
    if ref == "top":
        return -h
    return -float(ref)


def section_of(scene: Scene) -> Section:
    """The section of ``scene``'s plate; SceneError for a ply the kernels cannot use."""
    h = scene.plate.thickness
    if not scene.layers:
        m = scene.material
        assert m is not None
        piezo = (PiezoLayer("", 0, SINGLE_FIELD, {}),) if m.is_piezoelectric else ()
        return Section(h, (), (-0.5 * h, 0.5 * h), {}, piezo,
                       None if m.density is None else m.density * h, m)
    layers = scene.layers
    z0 = bottom_height(scene)
    plies = [_ply(layer) for layer in layers]
    constants = sections.section(plies, z0)
    n_piezo = sum(layer.is_piezoelectric for layer in layers)
    piezo = []
    for entry in constants["layers"]:
        k = int(entry["layer"])
        layer = layers[k]
        if not entry["chi33"] > 0.0:
            raise SceneError(f"layer.{k}.material.rel_permittivity", f"layer {layer.name!r}: "
                             f"the permittivity at constant strain is {entry['chi33']:.4g} "
                             "F/m, not positive (the coupling exceeds the permittivity)",
                             "a larger rel_permittivity or smaller d31, d32")
        values = {name: float(entry[name]) for name in
                  ("pe31", "pe32", "pe36", "zbar", "h", "chi11", "chi22", "chi33")}
        piezo.append(PiezoLayer(layer.name, k, layer_field(layer.name, n_piezo), values))
    densities = [layer.material.density for layer in layers]
    mass = None if any(d is None for d in densities) else \
        float(sum(d * layer.thickness for d, layer in zip(densities, layers, strict=True)))
    only = layers[0].material
    single = only if (len(layers) == 1 and isinstance(only, Material)
                      and abs(z0 + 0.5 * h) <= ZERO_RTOL * h
                      and (layers[0].poling or 1) > 0) else None
    z = tuple(float(v) for v in constants["z"])
    table = {k: float(v) for k, v in constants.items() if k[0] in "ABD" and len(k) == 3}
    return Section(h, layers, z, table, tuple(piezo), mass, single)
