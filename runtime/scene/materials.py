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

__all__ = ["EPSILON_0", "MATERIALS", "PVDF", "Material", "get_material"]

#: Vacuum permittivity, F/m (CODATA 2018): the catalog's, which the kernels use.
EPSILON_0 = catalog.EPSILON_0

_NUMBER_FIELDS = ("young", "poisson", "density", "d31", "d32", "d33", "rel_permittivity")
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
)

#: Packaged materials by name.
MATERIALS: dict[str, Material] = {"pvdf": PVDF}


def get_material(name: str, key: str = "material") -> Material:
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
