"""Scenes: packaged files, round trip, overrides and one clear error per bad input."""

from __future__ import annotations

import copy
import math
import pickle
import sys
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from piezoancf.errors import PiezoError, SceneError, SolveError
from piezoancf.scene.materials import PVDF, Material
from piezoancf.scene.schema import (
    DEFAULT_GRAVITY,
    MECHANICAL_COMPONENTS,
    BoundaryCondition,
    DynamicSettings,
    Load,
    OutputSettings,
    Plate,
    Probe,
    Scene,
    Selection,
    StaticSettings,
    apply_overrides,
    load_scene_dict,
    load_scene_file,
    packaged_scenes,
    resolve_scene_path,
    scene_to_dict,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PAPER = ("paper-4.1", "paper-4.2", "paper-4.3", "paper-4.4")


def base() -> dict[str, Any]:
    """A valid static scene with every section, used as the start of the bad inputs."""
    return {
        "name": "base",
        "analysis": "static",
        "material": PVDF.to_dict(),
        "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": [2, 2]},
        "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
        "load": [{"kind": "surface_charge", "value": 0.01}],
        "probe": [{"name": "A", "at": {"x": 0.1, "y": 0.1}, "quantities": ["ux", "phi"]}],
    }


def dynamic_base() -> dict[str, Any]:
    d = base()
    d["analysis"] = "dynamic"
    d["dynamic"] = {"t_end": 0.1, "dt": 1e-3}
    return d


def round_trip(scene: Scene) -> Scene:
    text = tomli_w.dumps(scene_to_dict(scene))
    return load_scene_dict(tomllib.loads(text), source="round-trip")


# ------------------------------------------------------------------- packaged
def test_packaged_scenes_listed_sorted() -> None:
    scenes = packaged_scenes()
    assert list(scenes) == sorted(scenes)
    assert set(PAPER) <= set(scenes)
    for name, path in scenes.items():
        assert path.is_file() and path.stem == name


@pytest.mark.parametrize("name", PAPER)
def test_packaged_scene_loads(name: str) -> None:
    scene = load_scene_file(name)
    assert scene.name == name
    assert scene.description
    assert scene.material == PVDF
    assert scene.source == str(packaged_scenes()[name])
    # each file starts with a comment header saying what it is
    text = packaged_scenes()[name].read_text(encoding="utf-8")
    assert text.startswith("# Paper example " + name.split("-")[1])


def test_paper_4_1_contents() -> None:
    s = load_scene_file("paper-4.1")
    assert s.analysis == "static" and s.dynamic is None and s.effects is None
    assert s.plate == Plate(length=0.1, width=0.1, thickness=1e-3, mesh=(6, 6))
    assert s.bcs == (BoundaryCondition(at=Selection(x=0.0, y=0.0), fix="clamp"),)
    assert s.bcs[0].components == MECHANICAL_COMPONENTS
    assert s.loads == (Load(kind="surface_charge", value=0.01),)
    assert [p.name for p in s.probes] == ["A", "B"]
    assert s.probes[1] == Probe(name="B", at=(0.1, 0.05), quantities=("ux", "uy", "phi"))
    assert s.static == StaticSettings() and s.output == OutputSettings()


def test_paper_4_2_contents() -> None:
    s = load_scene_file("paper-4.2")
    assert s.bcs[0].at == Selection(x=0.0) and s.bcs[0].at.is_edge
    (load,) = s.loads
    assert load.kind == "edge_traction" and load.at == Selection(x=0.1)
    assert load.traction == (1e4, 0.0, 0.0)
    assert [p.name for p in s.probes] == ["A", "B", "C"]
    assert s.probes[2].at == (0.0, 0.05)  # the middle of the clamped edge


def test_paper_4_3_contents() -> None:
    s = load_scene_file("paper-4.3")
    assert s.analysis == "dynamic"
    assert s.dynamic == DynamicSettings(t_end=0.2, dt=1e-3, rho_inf=0.8)
    (load,) = s.loads
    assert (load.kind, load.amplitude, load.frequency, load.phase) == ("voltage", 1e4, 10.0, 0.0)
    assert load.value is None and load.is_time_varying and load.is_electric
    assert s.probes[0].quantities == ("ux", "uy")
    assert s.output.energy


def test_paper_4_4_contents() -> None:
    s = load_scene_file("paper-4.4")
    assert (s.plate.length, s.plate.width, s.plate.thickness, s.plate.mesh) == (
        0.3, 0.3, 1e-3, (6, 6))
    assert s.bcs == ()
    (joint,) = s.joints
    assert joint.kind == "spherical" and joint.at.is_node and joint.position is None
    assert s.loads == (Load(kind="gravity", g=(0.0, 0.0, -9.81)),)
    assert s.probes == (Probe(name="C", at=(0.3, 0.3), quantities=("ux", "uy", "uz", "phi")),)
    assert s.dynamic == DynamicSettings(t_end=1.0, dt=1e-3, rho_inf=1.0)
    assert s.output.energy


# ----------------------------------------------------------------- round trip
@pytest.mark.parametrize("name", PAPER)
def test_round_trip_packaged(name: str) -> None:
    scene = load_scene_file(name)
    again = round_trip(scene)
    assert again == scene
    assert scene_to_dict(again) == scene_to_dict(scene)


def test_round_trip_everything() -> None:
    data: dict[str, Any] = {
        "name": "everything",
        "description": "all the keys",
        "analysis": "dynamic",
        "effects": ["membrane", "bending", "piezo", "dielectric", "inertia", "gravity"],
        "material": {"name": "mine", "young": 1e9, "poisson": 0.3, "density": 1000,
                     "d31": 1e-11, "d32": 2e-12, "rel_permittivity": 10},
        "plate": {"length": 0.2, "width": 0.1, "thickness": 2e-3, "mesh": [4, 2],
                  "quadrature": 3, "origin": [1, 2, 3]},
        "bc": [
            {"at": {"x": 0}, "fix": "clamp"},
            {"at": {"x": 0.2, "y": [0.0, 0.05]}, "fix": ["uz", "rx_z"]},
            {"at": {"y": 0.1}, "fix": "ground"},
            {"at": {"x": 0.1, "y": 0.05}, "fix": "pin"},
        ],
        "joint": [{"kind": "spherical", "at": {"x": 0.2, "y": 0.1}, "position": [0.2, 0.1, 0]}],
        "load": [
            {"kind": "surface_charge", "amplitude": 0.01, "frequency": 5, "phase": 0.5,
             "region": {"x": [0.0, 0.1]}},
            {"kind": "voltage", "value": 100, "region": "all", "steps": 3},
            {"kind": "edge_traction", "at": {"y": 0.0}, "traction": [1, 2, 3]},
            {"kind": "edge_force", "at": {"x": 0.2}, "force": [0, 0, -1]},
            {"kind": "point_force", "at": {"x": 0.2, "y": 0.1}, "force": [0, 1, 0]},
            {"kind": "gravity"},
            {"kind": "edge_moment", "at": {"x": 0.2}, "moment": 1.5, "axis": [0, 3, 4]},
        ],
        "probe": [{"name": "P", "at": {"x": 0.05, "y": 0.02}},
                  {"name": "Q", "at": {"x": 0.2, "y": 0}, "quantities": ["phi"]}],
        "static": {"steps": 4, "tolerance": 1e-8, "max_iterations": 12},
        "dynamic": {"t_end": 1, "dt": 0.01, "rho_inf": 0.5, "output_every": 5},
        "output": {"energy": True, "fields": False, "plots": False},
    }
    scene = load_scene_dict(data)
    assert scene.material.name == "mine" and isinstance(scene.material.density, float)
    assert scene.plate.origin == (1.0, 2.0, 3.0)
    assert all(isinstance(v, float) for v in scene.plate.origin)
    assert scene.bcs[1].at == Selection(x=0.2, y=(0.0, 0.05))
    assert scene.bcs[1].components == ("uz", "rx_z")
    assert scene.bcs[2].components == ("phi",)
    assert scene.loads[0].region == Selection(x=(0.0, 0.1))
    assert scene.loads[1].region is None and scene.loads[1].steps == 3
    assert scene.loads[5].g == DEFAULT_GRAVITY
    assert scene.loads[6].axis == pytest.approx((0.0, 0.6, 0.8), abs=1e-16)
    assert scene.probes[0].quantities == ("ux", "uy", "uz")
    assert scene.dynamic == DynamicSettings(t_end=1.0, dt=0.01, rho_inf=0.5, output_every=5)
    assert round_trip(scene) == scene
    assert round_trip(round_trip(scene)) == scene


def test_source_is_not_part_of_equality_and_name_defaults_to_stem(tmp_path: Path) -> None:
    data = base()
    del data["name"]
    path = tmp_path / "my-scene.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    from_file = load_scene_file(path)
    assert from_file.name == "my-scene"
    assert from_file.source == str(path)
    assert load_scene_file(str(path)) == from_file
    assert load_scene_dict({**data, "name": "my-scene"}) == from_file


def test_minimal_scene_defaults() -> None:
    scene = load_scene_dict({"material": {"young": 1e9, "poisson": 0.3},
                             "plate": {"length": 1, "width": 1, "thickness": 0.01,
                                       "mesh": [1, 1]}})
    assert scene.name == "scene" and scene.description == "" and scene.analysis == "static"
    assert scene.plate.quadrature == 5 and scene.plate.origin == (0.0, 0.0, 0.0)
    assert isinstance(scene.plate.length, float)
    assert scene.bcs == scene.joints == scene.loads == scene.probes == ()
    assert not scene.material.is_piezoelectric
    assert round_trip(scene) == scene


# ------------------------------------------------------------------ overrides
def test_overrides_change_what_they_should() -> None:
    data = tomllib.loads(packaged_scenes()["paper-4.1"].read_text(encoding="utf-8"))
    before = copy.deepcopy(data)
    new = apply_overrides(data, ["plate.mesh=[8,8]", "load.0.value=0.02", 'name="x"',
                                 "description = a bare string", "probe.1.at.y=0.025"])
    assert data == before  # the input is not modified
    scene = load_scene_dict(new)
    assert scene.plate.mesh == (8, 8)
    assert scene.loads[0].value == 0.02
    assert scene.name == "x"
    assert scene.description == "a bare string"
    assert scene.probes[1].at == (0.1, 0.025)
    original = load_scene_file("paper-4.1")
    assert scene.plate.length == original.plate.length
    assert scene.bcs == original.bcs and scene.probes[0] == original.probes[0]


def test_overrides_through_load_scene_file() -> None:
    scene = load_scene_file("paper-4.1", overrides=[
        "analysis=dynamic", "dynamic.t_end=0.01", "dynamic.dt=1e-4",
        "plate.quadrature=4", "material.young=3e9",
    ])
    assert scene.analysis == "dynamic"
    assert scene.dynamic == DynamicSettings(t_end=0.01, dt=1e-4)
    assert scene.plate.quadrature == 4
    assert scene.material.young == 3e9 and scene.material.poisson == PVDF.poisson
    assert scene.material.name == "custom"
    assert load_scene_file("paper-4.3", overrides=["dynamic.dt=1e-4"]).dynamic == (
        DynamicSettings(t_end=0.2, dt=1e-4, rho_inf=0.8))


def test_override_creates_key_then_validation_catches_misspelling() -> None:
    data = apply_overrides(base(), ["plate.thicknes=2e-3"])
    assert data["plate"]["thicknes"] == 2e-3
    with pytest.raises(SceneError) as info:
        load_scene_dict(data)
    assert info.value.key == "plate.thicknes"
    assert "did you mean 'thickness'?" in str(info.value)


@pytest.mark.parametrize(
    ("override", "key", "fragment"),
    [
        ("plate.mesh", "plate.mesh", "="),
        ("=3", "=3", "malformed"),
        ("plate..mesh=[2,2]", "plate..mesh", "malformed"),
        ("load.3.value=1", "load.3.value", "out of range"),
        ("load.x.value=1", "load.x.value", "'x'"),
        ("name.first=1", "name.first", "not a table"),
        ("joint.0.kind=spherical", "joint.0.kind", "joint"),
    ],
)
def test_bad_overrides(override: str, key: str, fragment: str) -> None:
    with pytest.raises(SceneError) as info:
        apply_overrides(base(), [override])
    assert info.value.key == key
    assert fragment in str(info.value)


# ------------------------------------------------------------------ bad input
def _set(data: dict[str, Any], path: str, value: Any) -> None:
    parts = path.split(".")
    cur: Any = data
    for p in parts[:-1]:
        cur = cur[int(p)] if isinstance(cur, list) else cur.setdefault(p, {})
    last: Any = int(parts[-1]) if isinstance(cur, list) else parts[-1]
    if value is _DELETE:
        del cur[last]
    else:
        cur[last] = value


class _Delete:
    """The marker of a key to delete (a stable repr: test ids must match across workers)."""

    def __repr__(self) -> str:
        return "<deleted>"


_DELETE = _Delete()

# (start, dotted path to change, new value, expected error key, fragment of the message)
BAD: list[tuple[str, str, Any, str, str]] = [
    ("static", "plate.thicknes", 1e-3, "plate.thicknes", "did you mean 'thickness'?"),
    ("static", "materia", {}, "materia", "did you mean 'material'?"),
    ("static", "load.0.valeu", 1.0, "load.0.valeu", "did you mean 'value'?"),
    ("static", "plate.thickness", 0, "plate.thickness", "thickness = 0 is not positive"),
    ("static", "plate.length", -0.1, "plate.length", "-0.1"),
    ("static", "plate.width", math.nan, "plate.width", "nan"),
    ("static", "plate.thickness", "1mm", "plate.thickness", "'1mm'"),
    ("static", "plate.thickness", True, "plate.thickness", "boolean true"),
    ("static", "plate.mesh", [0, 2], "plate.mesh", "[0, 2]"),
    ("static", "plate.mesh", [2.5, 2], "plate.mesh", "[2.5, 2]"),
    ("static", "plate.mesh", [True, 2], "plate.mesh", "[true, 2]"),
    ("static", "plate.mesh", [2, 2, 2], "plate.mesh", "[2, 2, 2]"),
    ("static", "plate.quadrature", 9, "plate.quadrature", "9"),
    ("static", "plate.quadrature", 5.0, "plate.quadrature", "5.0"),
    ("static", "plate.origin", [0, 0], "plate.origin", "[0, 0]"),
    ("static", "plate", _DELETE, "plate", "missing"),
    ("static", "material.young", 0.0, "material.young", "0.0"),
    ("static", "material.poisson", 0.5, "material.poisson", "poisson = 0.5"),
    ("static", "material.d32", _DELETE, "material.d32", "d32"),
    ("static", "material.youngs", 1e9, "material.youngs", "did you mean 'young'?"),
    ("static", "material", "steel", "material", "'steel'"),
    ("static", "analysis", "transient", "analysis", "'transient'"),
    ("static", "effects", ["membrane", "bendin"], "effects", "did you mean 'bending'?"),
    ("static", "effects", ["membrane", "membrane"], "effects", "duplicate effect 'membrane'"),
    ("static", "effects", [], "effects", "non-empty"),
    ("static", "name", "a/b", "name", "'a/b'"),
    ("static", "bc", {"at": {"x": 0.0}, "fix": "clamp"}, "bc", "[[bc]]"),
    ("static", "bc.0.fix", "glue", "bc.0.fix", "'glue'"),
    ("static", "bc.0.fix", ["ux", "rz"], "bc.0.fix", "'rz'"),
    ("static", "bc.0.fix", ["ux", "ux"], "bc.0.fix", "duplicate component 'ux'"),
    ("static", "bc.0.at", {}, "bc.0.at", "empty selection"),
    ("static", "bc.0.at", {"z": 0.0}, "bc.0.at.z", "'z'"),
    ("static", "bc.0.at", {"x": 0.2}, "bc.0.at.x", "0.2"),
    ("static", "bc.0.at", {"x": [0.05, 0.0]}, "bc.0.at.x", "lo > hi"),
    ("static", "bc.0.at", {"y": [0.0, 0.2]}, "bc.0.at.y", "[0.0, 0.2]"),
    ("static", "bc.0.at", {"x": "left"}, "bc.0.at.x", "'left'"),
    ("static", "load.0.kind", "pressure", "load.0.kind", "'pressure'"),
    ("static", "load.0.kind", "surface_chrage", "load.0.kind", "did you mean 'surface_charge'?"),
    ("static", "load.0.kind", _DELETE, "load.0.kind", "missing"),
    ("static", "load.0", {"kind": "edge_traction", "at": {"x": 0.1}}, "load.0.traction",
     "missing"),
    ("static", "load.0", {"kind": "edge_traction", "at": {"x": 0.1}, "traction": [1, 0]},
     "load.0.traction", "[1, 0]"),
    ("static", "load.0", {"kind": "edge_traction", "at": {"x": 0.05}, "traction": [1, 0, 0]},
     "load.0.at", "not an edge"),
    ("static", "load.0", {"kind": "edge_traction", "at": {"x": 0.1, "y": 0.1},
                          "traction": [1, 0, 0]}, "load.0.at", "needs an edge"),
    ("static", "load.0", {"kind": "point_force", "at": {"x": 0.1}, "force": [1, 0, 0]},
     "load.0.at", "one node"),
    ("static", "load.0", {"kind": "edge_moment", "at": {"x": 0.1}, "moment": 1.0,
                          "axis": [0, 0, 0]}, "load.0.axis", "zero"),
    ("static", "load.0.traction", [1, 0, 0], "load.0.traction",
     "does not apply to a surface_charge load"),
    ("static", "load.0.amplitude", 0.01, "load.0.value", "both value and amplitude"),
    ("static", "load.0.value", _DELETE, "load.0.value", "missing"),
    ("static", "load.0.frequency", 3.0, "load.0.frequency", "without amplitude"),
    ("static", "load.0.steps", 0, "load.0.steps", "0"),
    ("static", "load.0.region", "top", "load.0.region", "'top'"),
    ("static", "load.0", {"kind": "voltage", "amplitude": 1.0}, "load.0.frequency", "missing"),
    ("static", "load.0", {"kind": "voltage", "amplitude": 1.0, "frequency": 1.0},
     "load.0.amplitude", "dynamic"),
    ("static", "probe.0.at", {"x": 0.2, "y": 0.05}, "probe.0.at.x", "0.2"),
    ("static", "probe.0.at", {"x": 0.05, "y": -0.01}, "probe.0.at.y", "-0.01"),
    ("static", "probe.0.at", {"x": 0.05}, "probe.0.at.y", "missing"),
    ("static", "probe.0.quantities", ["ux", "w"], "probe.0.quantities", "'w'"),
    ("static", "probe.0.name", "t", "probe.0.name", "reserved"),
    ("static", "probe.1", {"name": "A", "at": {"x": 0.0, "y": 0.0}}, "probe.1.name",
     "duplicate probe name 'A'"),
    ("static", "static.steps", 0, "static.steps", "0"),
    ("static", "static.tolerance", 0.0, "static.tolerance", "0.0"),
    ("static", "output.energy", "yes", "output.energy", "'yes'"),
    ("static", "output.energie", True, "output.energie", "did you mean 'energy'?"),
    ("static", "analysis", "dynamic", "dynamic", "[dynamic]"),
    ("dynamic", "dynamic.rho_inf", 1.5, "dynamic.rho_inf", "rho_inf = 1.5"),
    ("dynamic", "dynamic.dt", -1, "dynamic.dt", "dt = -1"),
    ("dynamic", "dynamic.dt", 1.0, "dynamic.dt", "larger than t_end"),
    ("dynamic", "dynamic.t_end", 0.0, "dynamic.t_end", "0.0"),
    ("dynamic", "dynamic.t_end", math.inf, "dynamic.t_end", "inf"),
    ("dynamic", "dynamic.dt", _DELETE, "dynamic.dt", "missing"),
    ("dynamic", "dynamic.output_every", 0, "dynamic.output_every", "0"),
    ("dynamic", "material.density", _DELETE, "material.density", "dynamic"),
]


@pytest.mark.parametrize(("start", "path", "value", "key", "fragment"), BAD,
                         ids=[f"{b[1]}={b[2]!r}" for b in BAD])
def test_bad_input(start: str, path: str, value: Any, key: str, fragment: str) -> None:
    data = base() if start == "static" else dynamic_base()
    if path.startswith("probe.1"):
        data["probe"].append({})
    _set(data, path, value)
    with pytest.raises(SceneError) as info:
        load_scene_dict(data)
    err = info.value
    assert err.key == key, str(err)
    text = str(err)
    assert fragment in text, text
    assert text.startswith(f"{key}: ") and "\n" not in text


ELASTIC = {"young": 1e9, "poisson": 0.3, "density": 1000.0}


@pytest.mark.parametrize(
    ("change", "key", "fragment"),
    [
        (lambda d: d["probe"][0].update(quantities=["ux", "phi"]), "probe.0.quantities", "phi"),
        (lambda d: d.update(load=[{"kind": "surface_charge", "value": 0.01}]), "load.0.kind",
         "piezoelectric"),
        (lambda d: d.update(load=[{"kind": "voltage", "value": 10.0}]), "load.0.kind",
         "piezoelectric"),
        (lambda d: d.update(bc=[{"at": {"x": 0.0}, "fix": "ground"}]), "bc.0.fix",
         "piezoelectric"),
        (lambda d: d.update(bc=[{"at": {"x": 0.0}, "fix": ["ux", "phi"]}]), "bc.0.fix",
         "piezoelectric"),
        (lambda d: (d["material"].pop("density"),
                    d.update(load=[{"kind": "gravity"}])), "material.density", "gravity"),
    ],
)
def test_electric_and_density_needs(change: Any, key: str, fragment: str) -> None:
    data = base()
    data["material"] = dict(ELASTIC)
    data["load"] = []
    data["probe"][0]["quantities"] = ["ux"]
    load_scene_dict(data)  # the elastic starting point is valid
    change(data)
    with pytest.raises(SceneError) as info:
        load_scene_dict(data)
    assert info.value.key == key
    assert fragment in str(info.value)


def test_selection_tolerance_and_reference_coordinates() -> None:
    data = base()
    data["plate"]["origin"] = [5.0, 5.0, 0.0]  # `at` does not depend on the origin
    data["probe"][0]["at"] = {"x": 0.1 + 1e-12, "y": -1e-12}
    data["bc"][0]["at"] = {"x": [0.0, 0.1 + 1e-12]}
    scene = load_scene_dict(data)
    assert scene.probes[0].at == (0.1 + 1e-12, -1e-12)
    data["probe"][0]["at"] = {"x": 0.1 + 1e-9, "y": 0.0}
    with pytest.raises(SceneError) as info:
        load_scene_dict(data)
    assert info.value.key == "probe.0.at.x"


def test_selection_kinds() -> None:
    assert Selection(x=0.0, y=1.0).is_node and not Selection(x=0.0, y=1.0).is_edge
    assert Selection(y=0.0).is_edge and not Selection(y=0.0).is_node
    assert not Selection(x=(0.0, 1.0)).is_edge and not Selection(x=0.0, y=(0.0, 1.0)).is_node
    with pytest.raises(SceneError):
        Selection()


# --------------------------------------------------------------------- files
def test_toml_syntax_error_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\nplate = {\n', encoding="utf-8")
    with pytest.raises(SceneError) as info:
        load_scene_file(path)
    assert info.value.key == str(path)
    assert "invalid TOML" in str(info.value) and "line" in str(info.value)


def test_unknown_scene_name() -> None:
    with pytest.raises(SceneError) as info:
        load_scene_file("paper-4.9")
    assert info.value.key == "paper-4.9"
    assert "paper-4.1" in str(info.value)
    with pytest.raises(SceneError):
        resolve_scene_path("no/such/file.toml")
    assert resolve_scene_path("paper-4.2.toml") == packaged_scenes()["paper-4.2"]


def test_a_file_wins_over_a_packaged_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = base()
    data["name"] = "local"
    (tmp_path / "paper-4.1").write_text(tomli_w.dumps(data), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    assert load_scene_file("paper-4.1").name == "local"


# -------------------------------------------------------------------- errors
def test_error_classes() -> None:
    err = SceneError("plate.mesh", "mesh = [0, 2] is not\n two positive integers",
                     "two positive integers")
    assert isinstance(err, PiezoError)
    assert err.key == "plate.mesh"
    assert err.allowed == "two positive integers"
    copied = pickle.loads(pickle.dumps(err))
    assert (copied.key, str(copied)) == (err.key, str(err))
    assert str(err) == ("plate.mesh: mesh = [0, 2] is not two positive integers; "
                        "allowed: two positive integers")
    assert str(SceneError("name", "bad")) == "name: bad"
    solve = SolveError("static step 2/4", "Newton did not converge")
    assert isinstance(solve, PiezoError)
    assert solve.step == "static step 2/4"
    assert str(solve) == "static step 2/4: Newton did not converge"


def test_material_table_in_scene_is_validated_by_material() -> None:
    data = base()
    data["material"] = {"young": 1e9, "poisson": 0.3, "d31": 1e-12}
    with pytest.raises(SceneError) as info:
        load_scene_dict(data)
    assert info.value.key == "material.d32"
    assert isinstance(load_scene_dict(base()).material, Material)


def test_a_mesh_too_large_for_any_machine_is_a_scene_error():
    from piezoancf.errors import SceneError as Error
    from piezoancf.scene.schema import load_scene_file as load

    with pytest.raises(Error) as info:
        load("paper-4.1", ["plate.mesh=[100000,100000]"])
    assert info.value.key == "plate.mesh" and "1000000" in str(info.value)
