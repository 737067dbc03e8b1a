"""Materials: validation and the derived constants of FORMULATION §4 against hand computation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from piezoancf.errors import PiezoError, SceneError
from piezoancf.scene.materials import EPSILON_0, MATERIALS, PVDF, Material, get_material

E, NU = 2.0e9, 0.29
D31, D32, D33, EPS_R = 23e-12, 3e-12, -33e-12, 12.0


def test_pvdf_datasheet_constants() -> None:
    assert PVDF.name == "pvdf"
    assert (PVDF.young, PVDF.poisson, PVDF.density) == (E, NU, 1780.0)
    assert (PVDF.d31, PVDF.d32, PVDF.d33, PVDF.rel_permittivity) == (D31, D32, D33, EPS_R)
    assert PVDF.is_piezoelectric
    assert MATERIALS["pvdf"] is PVDF
    assert EPSILON_0 == 8.8541878128e-12


def test_plane_stress_stiffness() -> None:
    c = PVDF.plane_stress_stiffness()
    assert c.shape == (3, 3)
    f = E / (1.0 - NU**2)
    expected = np.array([[f, f * NU, 0.0], [f * NU, f, 0.0], [0.0, 0.0, f * (1.0 - NU) / 2.0]])
    np.testing.assert_allclose(c, expected, rtol=1e-15)


def test_piezo_stress_constants_by_hand() -> None:
    e31 = 2e9 * (23e-12 + 0.29 * 3e-12) / (1 - 0.29**2)
    e32 = 2e9 * (3e-12 + 0.29 * 23e-12) / (1 - 0.29**2)
    assert PVDF.e31 == pytest.approx(e31, rel=1e-14)
    assert PVDF.e32 == pytest.approx(e32, rel=1e-14)
    assert PVDF.e31 == pytest.approx(0.052122, rel=1e-4)  # C/m^2
    assert PVDF.e32 == pytest.approx(0.021115, rel=1e-4)
    # e = d c: the same numbers from the stiffness matrix.
    e_vec = np.array([D31, D32, 0.0]) @ PVDF.plane_stress_stiffness()
    np.testing.assert_allclose(e_vec, [e31, e32, 0.0], rtol=1e-14, atol=0.0)


def test_permittivities_by_hand() -> None:
    chi_t = 12.0 * 8.8541878128e-12
    assert PVDF.chi_T == pytest.approx(chi_t, rel=1e-15)
    e31 = 2e9 * (23e-12 + 0.29 * 3e-12) / (1 - 0.29**2)
    e32 = 2e9 * (3e-12 + 0.29 * 23e-12) / (1 - 0.29**2)
    chi33 = chi_t - (23e-12 * e31 + 3e-12 * e32)
    assert PVDF.chi33_bar == pytest.approx(chi33, rel=1e-14)
    assert 0.0 < PVDF.chi33_bar < PVDF.chi_T


def test_elastic_material() -> None:
    steel = Material(young=210e9, poisson=0.3, density=7850)
    assert steel.name == "custom"
    assert not steel.is_piezoelectric
    assert isinstance(steel.density, float)
    assert steel.to_dict() == {"young": 210e9, "poisson": 0.3, "density": 7850.0}
    with pytest.raises(SceneError):
        _ = steel.e31
    with pytest.raises(SceneError):
        _ = steel.chi33_bar


def test_integers_become_floats_and_frozen() -> None:
    m = Material(young=2, poisson=0)
    assert isinstance(m.young, float) and isinstance(m.poisson, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.young = 3.0  # type: ignore[misc]


def test_to_dict_round_trip() -> None:
    d = PVDF.to_dict()
    assert "name" not in d
    assert d == {
        "young": E, "poisson": NU, "density": 1780.0,
        "d31": D31, "d32": D32, "d33": D33, "rel_permittivity": EPS_R,
        "coercive_field": 50e6, "breakdown_field": 80e6,
    }
    assert Material(name="pvdf", **d) == PVDF
    assert Material(**d) != PVDF  # the name takes part in equality


@pytest.mark.parametrize(
    ("kwargs", "key", "fragment"),
    [
        ({"young": 0.0}, "material.young", "0.0"),
        ({"young": -1.0}, "material.young", "-1.0"),
        ({"young": math.inf}, "material.young", "inf"),
        ({"young": math.nan}, "material.young", "nan"),
        ({"young": "2e9"}, "material.young", "'2e9'"),
        ({"young": True}, "material.young", "bool"),
        ({"poisson": 0.5}, "material.poisson", "0.5"),
        ({"poisson": -1.0}, "material.poisson", "-1.0"),
        ({"density": 0.0}, "material.density", "0.0"),
        ({"rel_permittivity": -3.0}, "material.rel_permittivity", "-3.0"),
        ({"d31": math.nan}, "material.d31", "nan"),
        ({"d33": math.inf}, "material.d33", "inf"),
        ({"d32": None}, "material.d32", "d32"),
        ({"rel_permittivity": None}, "material.rel_permittivity", "rel_permittivity"),
        ({"d31": None, "d32": None}, "material.d31", "d31"),
        ({"name": ""}, "material.name", "''"),
        ({"rel_permittivity": 1e-3}, "material.rel_permittivity", "chi33_bar"),
    ],
)
def test_invalid_materials(kwargs: dict[str, object], key: str, fragment: str) -> None:
    base: dict[str, object] = {"name": "x", **PVDF.to_dict()}
    base.update(kwargs)
    with pytest.raises(SceneError) as info:
        Material(**base)  # type: ignore[arg-type]
    assert info.value.key == key
    assert fragment in str(info.value)
    assert str(info.value).startswith(f"{key}: ")
    assert "\n" not in str(info.value)


def test_only_d33_is_not_enough() -> None:
    with pytest.raises(SceneError) as info:
        Material(young=1e9, poisson=0.3, d33=-33e-12)
    assert info.value.key == "material.d31"


def test_get_material() -> None:
    assert get_material("pvdf") is PVDF
    assert get_material("PVDF") is PVDF
    with pytest.raises(SceneError) as info:
        get_material("pvfd")
    err = info.value
    assert isinstance(err, PiezoError)
    assert err.key == "material"
    assert "'pvfd'" in str(err) and "did you mean 'pvdf'?" in str(err)
    assert "allowed: aluminium, brass, mfc-p2, pet, pvdf, pzt5a" in str(err)
