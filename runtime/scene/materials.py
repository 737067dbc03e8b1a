"""Materials: datasheet constants and the layer constants derived from them.

A material is given by datasheet constants (FORMULATION §4): Young's modulus
``E``, Poisson's ratio ``ν``, density ``ρ``, strain constants ``d31, d32, d33``
and the relative permittivity at constant stress ``ε_r``. Elasticity is
isotropic. A material is piezoelectric only when ``d31``, ``d32`` and
``rel_permittivity`` are all given; without them it is purely elastic.

Derived constants of a thin layer in plane stress (FORMULATION §4):

- plane-stress stiffness on ``[ε_xx, ε_yy, γ_xy]``:
  ``c̄ = E/(1−ν²) [[1, ν, 0], [ν, 1, 0], [0, 0, (1−ν)/2]]``
- piezoelectric stress constants (``ē = d̄ c̄``, ``d̄ = [d31, d32, 0]``):
  ``ē31 = E(d31 + ν d32)/(1−ν²)``, ``ē32 = E(d32 + ν d31)/(1−ν²)``, ``ē36 = 0``
- permittivity at constant stress ``χ^T = ε_r ε_0``
- permittivity at constant in-plane strain ``χ̄33 = χ^T − (d31 ē31 + d32 ē32)``
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..errors import SceneError
from ..generated import catalog

__all__ = ["EPSILON_0", "MATERIALS", "PVDF", "Material", "OrthotropicMaterial", "get_material"]

#: Vacuum permittivity, F/m (CODATA 2018): the catalog's, which the kernels use.
EPSILON_0 = catalog.EPSILON_0

_NUMBER_FIELDS = ("young", "poisson", "density", "d31", "d32", "d33", "rel_permittivity",
                  "coercive_field", "breakdown_field")
_PIEZO_REQUIRED = ("d31", "d32", "rel_permittivity")


def _number(value: Any, key: str) -> float:
    """``value`` as a finite float (ints accepted, bools not), else a SceneError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(key, f"expected a number, got {type(value).__name__} {value!r}",
                         "a finite number")
    result = float(value)
    if not math.isfinite(result):
        raise SceneError(key, f"{key.rsplit('.', 1)[-1]} = {value!r} is not finite",
                         "a finite number")
    return result


@dataclass(frozen=True, kw_only=True)
class Material:
    """Datasheet constants of an isotropic, optionally piezoelectric material (SI units).

    Attributes:
        name: a label (``"custom"`` unless it is a packaged material).
        young: Young's modulus E, Pa (> 0).
        poisson: Poisson's ratio ν, −1 < ν < 0.5.
        density: ρ, kg/m³ (> 0); needed for dynamics and gravity.
        d31, d32, d33: piezoelectric strain constants, C/N (= m/V).
        rel_permittivity: relative permittivity at constant stress ε_r (> 0).
        coercive_field, breakdown_field: V/m, for warnings only: a field against the
            poling beyond the coercive field depolarises the layer, any field beyond the
            breakdown field arcs through it (the model does neither).

    Validation happens on construction and raises :class:`SceneError` with keys
    such as ``material.young``. Integers are stored as floats.
    """

    name: str = "custom"
    young: float
    poisson: float
    density: float | None = None
    d31: float | None = None
    d32: float | None = None
    d33: float | None = None
    rel_permittivity: float | None = None
    coercive_field: float | None = None
    breakdown_field: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise SceneError("material.name", f"expected a non-empty string, got {self.name!r}")
        for field_name in _NUMBER_FIELDS:
            value = getattr(self, field_name)
            if value is None and field_name not in ("young", "poisson"):
                continue
            if value is None:
                raise SceneError(f"material.{field_name}", "missing (required)",
                                 "a finite number")
            object.__setattr__(self, field_name, _number(value, f"material.{field_name}"))

        if not self.young > 0.0:
            raise SceneError("material.young", f"young = {self.young!r} is not positive",
                             "young > 0 Pa")
        if not -1.0 < self.poisson < 0.5:
            raise SceneError("material.poisson", f"poisson = {self.poisson!r} is out of range",
                             "-1 < poisson < 0.5")
        if self.density is not None and not self.density > 0.0:
            raise SceneError("material.density", f"density = {self.density!r} is not positive",
                             "density > 0 kg/m^3")
        for limit in ("coercive_field", "breakdown_field"):
            value = getattr(self, limit)
            if value is not None and not value > 0.0:
                raise SceneError(f"material.{limit}", f"{limit} = {value!r} is not positive",
                                 f"{limit} > 0 V/m")
        if self.rel_permittivity is not None and not self.rel_permittivity > 0.0:
            raise SceneError("material.rel_permittivity",
                             f"rel_permittivity = {self.rel_permittivity!r} is not positive",
                             "rel_permittivity > 0")

        electric = ("d31", "d32", "d33", "rel_permittivity")
        given = [k for k in electric if getattr(self, k) is not None]
        if given:
            missing = [k for k in _PIEZO_REQUIRED if getattr(self, k) is None]
            if missing:
                raise SceneError(
                    f"material.{missing[0]}",
                    f"missing: a piezoelectric material needs d31, d32 and rel_permittivity "
                    f"(given: {', '.join(given)})",
                    "all of d31, d32, rel_permittivity (d33 optional), or none of them "
                    "for an elastic material",
                )
            if not self.chi33_bar > 0.0:
                raise SceneError(
                    "material.rel_permittivity",
                    f"the permittivity at constant strain chi33_bar = {self.chi33_bar:.6g} F/m "
                    "is not positive (the coupling exceeds the permittivity)",
                    "rel_permittivity*EPSILON_0 > d31*e31 + d32*e32",
                )

    # ----------------------------------------------------------------- queries
    @property
    def is_piezoelectric(self) -> bool:
        """True when d31, d32 and rel_permittivity are all given."""
        return all(getattr(self, k) is not None for k in _PIEZO_REQUIRED)

    def _require_piezo(self, what: str) -> None:
        if not self.is_piezoelectric:
            raise SceneError(
                "material",
                f"{what} is undefined: material {self.name!r} is not piezoelectric",
                "a material with d31, d32 and rel_permittivity",
            )

    def plane_stress_stiffness(self) -> np.ndarray:
        """``c̄ = E/(1−ν²) [[1, ν, 0], [ν, 1, 0], [0, 0, (1−ν)/2]]`` on ``[ε_xx, ε_yy, γ_xy]``."""
        E, nu = self.young, self.poisson
        factor = E / (1.0 - nu * nu)
        return factor * np.array(
            [[1.0, nu, 0.0], [nu, 1.0, 0.0], [0.0, 0.0, 0.5 * (1.0 - nu)]], dtype=float
        )

    def _layer_constant(self, name: str) -> float:
        """One of the derived layer constants, from the generated catalog (the kernels'
        own expressions)."""
        self._require_piezo(name)
        return float(catalog.layer_constants(self.young, self.poisson, self.d31, self.d32,
                                             self.rel_permittivity)[name])

    @property
    def e31(self) -> float:
        """``ē31 = E(d31 + ν d32)/(1−ν²)``, C/m² (piezoelectric materials only)."""
        return self._layer_constant("e31")

    @property
    def e32(self) -> float:
        """``ē32 = E(d32 + ν d31)/(1−ν²)``, C/m² (piezoelectric materials only)."""
        return self._layer_constant("e32")

    @property
    def chi_T(self) -> float:
        """``χ^T = ε_r ε_0``, permittivity at constant stress, F/m."""
        return self._layer_constant("chi_T")

    @property
    def chi33_bar(self) -> float:
        """``χ̄33 = χ^T − (d31 ē31 + d32 ē32)``, permittivity at constant in-plane strain, F/m."""
        return self._layer_constant("chi33_bar")

    def to_dict(self) -> dict[str, float]:
        """The constants as a TOML-ready table: None fields and the name omitted."""
        out: dict[str, float] = {}
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if value is not None:
                out[f.name] = float(value)
        return out


#: Representative PVDF (FORMULATION §11; not a commercial product).
PVDF = Material(
    name="pvdf",
    young=2.0e9,
    poisson=0.29,
    density=1780.0,
    d31=23e-12,
    d32=3e-12,
    d33=-33e-12,
    rel_permittivity=12.0,
    coercive_field=50e6,  # representative of poled PVDF films (50 V/µm)
    breakdown_field=80e6,  # a typical dielectric strength of PVDF film (80 V/µm)
)

#: PZT-5A (Navy type II), the harvester's ceramic: E = 1/s11^E, d31 = d32 (transversely
#: isotropic about the poling axis), ε_r at constant stress.
PZT5A = Material(name="pzt5a", young=61.0e9, poisson=0.31, density=7750.0, d31=-171e-12,
                 d32=-171e-12, d33=374e-12, rel_permittivity=1700.0,
                 coercive_field=1.2e6)  # 12 kV/cm, typical of a soft PZT
#: Substrates and shims (representative handbook values).
PET = Material(name="pet", young=4.0e9, poisson=0.38, density=1390.0)
BRASS = Material(name="brass", young=105.0e9, poisson=0.34, density=9000.0)
ALUMINIUM = Material(name="aluminium", young=70.0e9, poisson=0.33, density=2700.0)


@dataclass(frozen=True, kw_only=True)
class OrthotropicMaterial:
    """An orthotropic ply in its own axes (axis 1 along the fibres), SI units: used only
    as a ``[[layer]]`` material, turned into plate axes by the layer's ``angle``.

    Attributes:
        young1, young2: Young's moduli along and across the fibres, Pa (> 0).
        shear12: in-plane shear modulus G12, Pa (> 0).
        poisson12: ν12 (strain across per strain along), with ν12² < E1/E2.
        density: kg/m³.
        d31, d32: strain constants along axes 1 and 2 for a field along the poling axis.
        rel_permittivity: ε_r at constant stress along the field.
        mode: ``"d31"`` (field through the thickness, e.g. MFC P2) or ``"d33"`` (field
            along the fibres between interdigitated electrodes, MFC P1: needs ``d33`` and
            the electrode ``pitch``, and ``d31`` is the strain across the fibres).
    """

    name: str = "custom"
    young1: float
    young2: float
    shear12: float
    poisson12: float
    density: float | None = None
    d31: float | None = None
    d32: float | None = None
    d33: float | None = None
    rel_permittivity: float | None = None
    mode: str = "d31"
    pitch: float | None = None
    coercive_field: float | None = None
    breakdown_field: float | None = None

    def __post_init__(self) -> None:
        for name in ("young1", "young2", "shear12", "poisson12", "density", "d31", "d32", "d33",
                     "rel_permittivity", "pitch", "coercive_field", "breakdown_field"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _number(value, f"material.{name}"))
        for name in ("young1", "young2", "shear12"):
            if not getattr(self, name) > 0.0:
                raise SceneError(f"material.{name}", f"{name} = {getattr(self, name)!r} is not "
                                 "positive", f"{name} > 0 Pa")
        if not self.poisson12 ** 2 < self.young1 / self.young2:
            raise SceneError("material.poisson12", f"poisson12 = {self.poisson12!r} makes the "
                             "ply's stiffness indefinite", "poisson12² < young1/young2")
        for name in ("density", "rel_permittivity", "pitch", "coercive_field", "breakdown_field"):
            value = getattr(self, name)
            if value is not None and not value > 0.0:
                raise SceneError(f"material.{name}", f"{name} = {value!r} is not positive",
                                 f"{name} > 0")
        if self.mode not in ("d31", "d33"):
            raise SceneError("material.mode", f"unknown mode {self.mode!r}",
                             '"d31" (field through the thickness) or "d33" (along the fibres)')
        needed = ("d31", "rel_permittivity") + (("d33", "pitch") if self.mode == "d33" else ())
        given = [k for k in ("d31", "d32", "d33", "rel_permittivity", "pitch")
                 if getattr(self, k) is not None]
        if given or self.mode == "d33":
            missing = [k for k in needed if getattr(self, k) is None]
            if missing:
                raise SceneError(f"material.{missing[0]}", f"missing: a piezoelectric "
                                 f"{self.mode}-mode ply needs {', '.join(needed)}",
                                 ", ".join(needed) + " (or none of them: an elastic ply)")

    @property
    def is_piezoelectric(self) -> bool:
        return self.d31 is not None and self.rel_permittivity is not None

    def ply(self) -> dict[str, float | str]:
        """The ply's constants as ``generated.sections.section`` reads them (no h, θ)."""
        out: dict[str, float | str] = {"e1": self.young1, "e2": self.young2,
                                       "g12": self.shear12, "nu12": self.poisson12}
        if self.is_piezoelectric:
            out.update(d31=self.d31 or 0.0, d32=self.d32 or 0.0,
                       rel_permittivity=self.rel_permittivity or 0.0)
            if self.mode == "d33":
                out.update(mode="d33", d33=self.d33 or 0.0, pitch=self.pitch or 0.0)
        return out

    def to_dict(self) -> dict[str, float | str]:
        out: dict[str, float | str] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "name" or value is None or (f.name == "mode" and value == "d31"):
                continue
            out[f.name] = value
        return out


#: MFC P2-type ply (d31 mode, PZT fibres in epoxy, fibres along axis 1): representative
#: published constants of a macro-fibre composite; check a product's own datasheet.
MFC_P2 = OrthotropicMaterial(name="mfc-p2", young1=30.336e9, young2=15.857e9, shear12=5.515e9,
                             poisson12=0.31, density=5440.0, d31=-1.7e-10, d32=-1.0e-10,
                             rel_permittivity=1500.0,
                             coercive_field=1.0e6)  # its allowed reverse field, about 1 V/µm

#: Packaged materials by name.
MATERIALS: dict[str, Material | OrthotropicMaterial] = {
    m.name: m for m in (PVDF, PZT5A, PET, BRASS, ALUMINIUM, MFC_P2)}


def get_material(name: str, key: str = "material") -> Material | OrthotropicMaterial:
    """The packaged material called ``name`` (case-insensitive); SceneError if unknown."""
    if not isinstance(name, str):
        raise SceneError(key, f"expected a material name or table, got {name!r}",
                         ", ".join(sorted(MATERIALS)))
    found = MATERIALS.get(name.strip().lower())
    if found is None:
        close = difflib.get_close_matches(name.strip().lower(), list(MATERIALS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SceneError(key, f"unknown material {name!r}{hint}",
                         ", ".join(sorted(MATERIALS)) + ", or a [material] table")
    return found
