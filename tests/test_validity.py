"""Physical-validity warnings (physics/validity.py): each one fires where the closed-form
field or strain crosses its limit, and not below it."""

from __future__ import annotations

import json

import pytest

from piezoancf.io.run import run_scene
from piezoancf.scene.schema import load_scene_dict, load_scene_file

LIMITS = {"young": 2e9, "poisson": 0.0, "d31": 2e-11, "d32": 2e-11, "rel_permittivity": 12.0,
          "coercive_field": 5e6, "breakdown_field": 8e6}


def patch(volts: float, material=LIMITS, traction: float = 0.0) -> dict:
    """A 1 mm plate under a voltage: the field is exactly −V/h = −V/1e-3 along the poling."""
    return {"material": material,
            "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": [2, 2]},
            "bc": [{"at": {"x": 0.0, "y": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "voltage", "value": volts},
                     {"kind": "edge_traction", "at": {"x": 0.1}, "traction": [traction, 0, 0]}],
            "output": {"fields": False, "plots": False}}


def warnings(data: dict, tmp_path) -> list[str]:
    run_scene(load_scene_dict(data), tmp_path / "run")
    return json.loads((tmp_path / "run" / "summary.json").read_text()).get("warnings", [])


@pytest.mark.parametrize(("volts", "expected"), [
    (4000.0, []),                       # 4 MV/m against the poling: below both limits
    (6000.0, ["coercive"]),             # 6 MV/m against: beyond the coercive field only
    (-6000.0, []),                      # 6 MV/m along the poling: no depolarisation
    (-9000.0, ["breakdown"]),           # 9 MV/m along: breakdown
    (9000.0, ["breakdown", "coercive"]),
])
def test_field_warnings_follow_the_limits(volts, expected, tmp_path):
    found = warnings(patch(volts), tmp_path)
    assert [w for w in ("breakdown", "coercive") if any(w in f for f in found)] == expected


def test_strain_warning(tmp_path):
    """An edge traction of 3 % of E: the membrane strain is beyond 2 % (Green–Lagrange)."""
    def pulled(fraction: float) -> dict:  # held along x = 0 against the pull (ν = 0)
        return {**patch(0.0, traction=fraction * 2e9), "bc": [{"at": {"x": 0.0}, "fix": "clamp"}]}

    assert not warnings(pulled(0.01), tmp_path)
    found = warnings(pulled(0.03), tmp_path)
    assert len(found) == 1 and "membrane strain" in found[0]


def test_unused_d33_is_named_but_not_for_a_packaged_material(tmp_path):
    found = warnings(patch(0.0, material={**LIMITS, "d33": -3e-11}), tmp_path)
    assert found == ["material.d33 is accepted but unused: a thin plate has no thickness "
                     "strain (only a d33-mode ply uses d33)"]
    from piezoancf.physics.validity import input_warnings

    assert input_warnings(load_scene_file("paper-4.2")) == []  # the packaged PVDF's d33
