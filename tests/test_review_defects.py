"""Defects found in review (issue 13): electric ingredients without the electric field, a
spherical joint in the in-plane model, a bad PIEZOANCF_SOLVER, loading a run's folder as a
Result, and ``Model.set`` (the CLI's ``--set`` in Python)."""

from __future__ import annotations

import copy
import json
from typing import Any

import numpy as np
import pytest

import piezoancf as pz
from piezoancf.cli import EXIT_BAD_INPUT, main
from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.physics.effects import plan_effects
from piezoancf.scene.schema import load_scene_dict, load_scene_file
from piezoancf.solvers.static import solve_static

L = 0.1  # plate size (m), square
TRACTION = 1.0e6  # Pa on the edge x = L, in-plane


def _plate_scene(material: Any = "pvdf", **tables: Any) -> dict[str, Any]:
    """A square 2×2 plate pulled in-plane on x = L, held by ``tables`` (bc, joint, ...)."""
    data: dict[str, Any] = {
        "material": material,
        "plate": {"length": L, "width": L, "thickness": 1e-3, "mesh": [2, 2]},
        "load": [{"kind": "edge_traction", "at": {"x": L}, "traction": [TRACTION, 0.0, 0.0]}],
        "probe": [{"name": "A", "at": {"x": L, "y": L}, "quantities": ["ux", "uy"]}],
    }
    data.update(copy.deepcopy(tables))
    return data


# ------------------------------------------------------------------ 1: electric ingredients
SYMMETRY = {"at": {"y": 0.0}, "fix": ["uy"]}
MECHANICAL_ONLY = ["membrane"]


@pytest.mark.parametrize(("change", "key"), [
    ({"bc": [SYMMETRY, {"at": {"x": 0.0}, "fix": "ground"}]}, "bc.1.fix"),
    ({"bc": [SYMMETRY, {"at": {"x": 0.0}, "fix": ["ux", "phi"]}]}, "bc.1.fix"),
    ({"probe": [{"name": "A", "at": {"x": L, "y": L}, "quantities": ["ux", "phi"]}]},
     "probe.0.quantities"),
])
def test_potential_ingredient_without_the_electric_field_is_a_scene_error(change, key):
    data = _plate_scene(**{"bc": [SYMMETRY, {"at": {"x": 0.0}, "fix": ["ux"]}], **change})
    data["effects"] = MECHANICAL_ONLY
    with pytest.raises(SceneError) as info:
        Problem(load_scene_dict(data))
    assert info.value.key == key
    assert "phi" in info.value.message
    assert info.value.allowed is not None and "'piezo' and 'dielectric'" in info.value.allowed
    # the allowed alternative is accepted and simulates the potential
    data["effects"] = ["membrane", "piezo", "dielectric"]
    assert plan_effects(load_scene_dict(data)).electric


@pytest.mark.parametrize("load", [{"kind": "voltage", "value": 10.0},
                                  {"kind": "surface_charge", "value": 0.01}])
def test_electric_load_without_the_electric_field_is_a_scene_error(load):
    data = _plate_scene(bc=[SYMMETRY, {"at": {"x": 0.0}, "fix": ["ux"]}])
    data["load"].append(load)
    data["effects"] = MECHANICAL_ONLY
    with pytest.raises(SceneError, match="load.1 is electric") as info:
        Problem(load_scene_dict(data))
    assert info.value.allowed is not None and "'piezo' and 'dielectric'" in info.value.allowed


# ------------------------------------------------------------------ 2: joint, in-plane model
# A custom elastic plate: x = 0 held in x (a line), the corner (0, 0) held in position by a
# pin (elimination) or by a spherical joint (multipliers). Both hold exactly ux, uy there;
# the in-plane model holds uz everywhere already.
ELASTIC = {"young": 2.0e9, "poisson": 0.3}
HOLD_X = {"at": {"x": 0.0}, "fix": ["ux"]}
CORNER = {"x": L, "y": 0.0}


def _solve(data: dict[str, Any]) -> tuple[Problem, np.ndarray, np.ndarray]:
    problem = Problem(load_scene_dict(data))
    assert problem.plan.in_plane  # the scene under test: out-of-plane unknowns dropped
    last = solve_static(problem).steps[-1]
    return problem, last.x, last.lam


def test_spherical_joint_in_the_in_plane_model_equals_a_pin():
    # the joint sits at (L, 0): not on the held line x = 0, so no bc holds its node
    pinned, x_pin, _ = _solve(_plate_scene(ELASTIC, bc=[HOLD_X, {"at": CORNER, "fix": "pin"}]))
    jointed, x_joint, lam = _solve(_plate_scene(ELASTIC, bc=[HOLD_X], joint=[
        {"kind": "spherical", "at": CORNER}]))
    assert jointed.n_mult == 2  # ux, uy: uz is no unknown of the in-plane model
    u = x_pin - pinned.reference_state()
    assert np.abs(u).max() > 1e-6  # the plate does deform
    assert np.abs(x_joint - x_pin).max() <= 1e-8 * np.abs(u).max()
    # the multipliers are minus the pin's reactions (R = f + Φ_qᵀ λ = 0 at the joint)
    pinned.residual_and_jacobian(x_pin, np.zeros(0), pinned.load_scales(1.0), want_k=False)
    reactions = dict(zip(np.flatnonzero(pinned.fixed), pinned.reactions(), strict=True))
    expected = -np.array([reactions[dof] for dof in jointed.joint_dofs])
    assert np.abs(expected).max() > 1.0  # N: the corner does carry load
    assert np.allclose(lam, expected, rtol=1e-8, atol=1e-8 * TRACTION * 1e-3 * L)


def test_spherical_joint_on_a_node_a_bc_holds_is_still_rejected():
    data = _plate_scene(ELASTIC, bc=[HOLD_X], joint=[{"kind": "spherical",
                                                      "at": {"x": 0.0, "y": 0.0}}])
    with pytest.raises(SceneError, match="ux") as info:
        Problem(load_scene_dict(data))
    assert info.value.key == "joint.0.at"
    assert "bc" in info.value.message


# ------------------------------------------------------------------ 3: PIEZOANCF_SOLVER
def test_bad_solver_variable_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PIEZOANCF_SOLVER", "gauss")
    code = main(["run", "paper-4.1", "--set", "plate.mesh=[2,2]", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert len(err.strip().splitlines()) == 1
    assert "PIEZOANCF_SOLVER" in err and "'gauss'" in err
    assert "auto, superlu, banded, pardiso" in err


# ------------------------------------------------------------------ 4: a run's folder
def test_a_runs_folder_and_its_fields_file_load_as_a_result(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "paper-4.1", "--set", "plate.mesh=[2,2]", "--set", "output.plots=false",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for source in (out, out / "results.h5", out / "results.xdmf", str(out)):
        result = pz.Result.load(source)
        assert result.probes == summary["probes"]
        assert result.scene.plate.mesh == (2, 2) and result.scene.name == "paper-4.1"
        for name, (x, y) in (("A", (L, L)), ("B", (L, L / 2))):
            probe = summary["probes"][name]
            ux, uy, _ = result.displacement(x, y)
            assert ux == pytest.approx(probe["ux"], rel=1e-12)
            assert uy == pytest.approx(probe["uy"], rel=1e-12)
            assert result.potential(x, y) == pytest.approx(probe["phi"], rel=1e-12)
    # the nodal field of the result files at the node A is the probe
    node_a = int(np.flatnonzero((np.abs(result.mesh.nodes - [L, L]) < 1e-12).all(axis=1))[0])
    assert result.nodal("displacement")[node_a, 0] == pytest.approx(summary["probes"]["A"]["ux"],
                                                                    rel=1e-12)


def test_result_save_and_load_of_a_file_still_work(tmp_path):
    model = pz.load_scene("paper-4.1", ["plate.mesh=[2,2]"])
    result = model.solve_static()
    again = pz.Result.load(result.save(tmp_path / "r"))
    assert again.probes == result.probes
    assert np.array_equal(again.state, result.state)


def test_loading_a_folder_without_a_result_names_it(tmp_path):
    with pytest.raises(SceneError) as info:
        pz.Result.load(tmp_path)
    assert info.value.key == str(tmp_path)
    assert "results.h5" in info.value.message


# ------------------------------------------------------------------ 5: Model.set
def test_model_set_changes_keys_like_the_command_line_set():
    model = pz.load_scene("paper-4.1")
    model.set("plate.mesh", [2, 2])
    model.set("load.0.value", 0.005)
    data = model.to_dict()
    assert data["plate"]["mesh"] == [2, 2] and data["load"][0]["value"] == 0.005
    assert model.plate.mesh == (2, 2)
    # the same scene as --set gives, and the same solution
    same = load_scene_file("paper-4.1", ["plate.mesh=[2,2]", "load.0.value=0.005"])
    assert model.to_scene() == same
    result = model.solve_static()
    assert result.n_nodes == 9
    problem = Problem(same)
    x = solve_static(problem).steps[-1].x
    assert result.probes == problem.probe_values(x)


def test_model_set_takes_python_values():
    model = pz.load_scene("paper-4.1")
    model.set("plate.mesh", (3, 2))  # a tuple, as elsewhere in the Python API
    model.set("static", {"steps": 2, "tolerance": 1e-9})
    model.set("analysis", "static")  # a str stays a str (no TOML parsing)
    model.set("material.young", 3e9)  # the packaged material becomes a table
    scene = model.to_scene()
    assert scene.plate.mesh == (3, 2) and scene.static.steps == 2
    assert scene.material.young == 3e9 and scene.material.d31 == pz.PVDF.d31


@pytest.mark.parametrize(("key", "value", "words"), [
    ("plate.mesh", [0, 2], "plate.mesh"),
    ("plate.meshh", [2, 2], "plate.meshh"),
    ("load.5.value", 1.0, "load.5.value"),
    ("analysis", "statik", "analysis"),
])
def test_model_set_bad_key_or_value_is_the_set_error(key, value, words):
    model = pz.load_scene("paper-4.1")
    before = model.to_dict()
    with pytest.raises(SceneError) as info:
        model.set(key, value)
    assert info.value.key == words
    text = f"{value}".replace(" ", "") if not isinstance(value, str) else value
    with pytest.raises(SceneError) as cli:
        load_scene_file("paper-4.1", [f"{key}={text}"])
    assert str(info.value) == str(cli.value)  # the same message as --set
    assert model.to_dict() == before  # a rejected set changes nothing
