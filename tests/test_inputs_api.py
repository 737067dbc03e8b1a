"""Wrong or silent inputs, and the Python API's consistency (issue 20, items 4-5).

Each bad input is one SceneError naming the key (exit 2 on the command line); the Python API
takes what a scene file takes (numpy numbers, arrays of points) and means what it means.
"""

from __future__ import annotations

import numpy as np
import pytest

import piezoancf as pz
from piezoancf import cli
from piezoancf.fem.assembly import Problem, setup_memory
from piezoancf.scene.schema import load_scene_dict, load_scene_file
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.tools.study import run_study


def bad(capsys, *argv: str) -> str:
    """Exit 2 with one line on stderr; that line."""
    assert cli.main(list(argv)) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# ------------------------------------------------------------------ 4. inputs
def test_ground_and_voltage_on_the_same_nodes_is_rejected(capsys, tmp_path):
    # paper-4.3's electrode covers the whole plate; grounding its edge contradicts it
    out = tmp_path / "out"
    line = bad(capsys, "run", "paper-4.3", "--set", 'bc=[{at={x=0.0}, fix="clamp"}, '
               '{at={x=0.1}, fix="ground"}]', "--out", str(out))
    assert line.startswith("piezoancf: error: load.0.region") and "bc.1" in line
    assert not (out / "summary.json").exists()
    # disjoint: a ground on nodes the electrode does not cover is fine
    scene = load_scene_file("paper-4.3", [
        'bc=[{at={x=0.0}, fix="clamp"}, {at={x=0.1}, fix="ground"}]',
        "load.0.region={x=[0.0, 0.05]}"])
    assert Problem(scene).voltage_dofs


def test_thickness_not_below_the_plate_size_is_rejected(capsys):
    line = bad(capsys, "explain", "paper-4.1", "--set", "plate.thickness=0.2")
    assert "plate.thickness" in line and "min(length, width)" in line


def test_study_arguments_are_checked_before_any_run():
    for kwargs, key in (({"workers": -1}, "--workers"), ({"repeats": 0}, "--repeats"),
                        ({"quantities": ["Z.ux"]}, "--error-of"),
                        ({"quantities": ["A.uz"]}, "--error-of")):
        with pytest.raises(pz.SceneError) as info:
            run_study("paper-4.1", {"plate.mesh": ["[2,2]"]},
                      **{"workers": 0, "repeats": 1, **kwargs})
        assert info.value.key == key
    with pytest.raises(pz.SceneError, match="A.ux, A.uy, A.phi"):
        run_study("paper-4.1", {"plate.mesh": ["[2,2]"]}, workers=0, repeats=1,
                  quantities=["A.uz"])


def test_missing_bending_is_named(capsys, tmp_path):
    code = cli.main(["run", "hard-thin-plate", "--set", 'effects=["membrane"]',
                     "--set", "static.steps=1", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == cli.EXIT_SOLVE_FAILED
    assert "'bending' is left out" in err and "load.0 (edge_force)" in err


def test_explain_on_the_largest_mesh_refuses_with_the_estimate(capsys, monkeypatch):
    # the estimate against what the machine has; a machine with 10 TB would build it
    need = setup_memory(1000 * 1000, 48)
    assert need > 50e9  # ~94 GB: more than this project's machines have
    monkeypatch.setattr("piezoancf.fem.assembly.available_memory", lambda: int(need // 4))
    line = bad(capsys, "explain", "paper-4.1", "--set", "plate.mesh=[1000,1000]")
    assert "plate.mesh" in line and f"{need / 1e9:.3g} GB" in line and "coarser mesh" in line


# ------------------------------------------------------------------ 5. Python API
def test_solve_dynamic_uses_the_scenes_settings():
    """The API's solve is the scene file's run: the same final state, bit for bit, as the
    solver on the scene itself (ρ∞ = 1 from paper-4.4, not the 0.8 default)."""
    overrides = ["plate.mesh=[2,2]", "dynamic.t_end=0.003"]
    model = pz.load_scene("paper-4.4", overrides)
    result = model.solve_dynamic(t_end=0.003, dt=1e-3)
    direct = solve_dynamic(Problem(load_scene_file("paper-4.4", overrides)), progress=False)
    np.testing.assert_array_equal(result.state, direct.x[-1])
    assert result.stats["rho_inf"] == 1.0
    assert model.solve_dynamic(0.002, 1e-3, rho_inf=0.5).stats["rho_inf"] == 0.5
    with pytest.raises(pz.SceneError, match="dynamic.t_end"):
        pz.load_scene("paper-4.1").solve_dynamic(dt=1e-3)


def test_numpy_numbers_and_arrays_of_points():
    model = pz.Model()
    plate = model.add_plate(size=np.array([0.1, 0.1]), thickness=np.float64(1e-3),
                            mesh=(np.int64(2), np.int32(2)), material="pvdf")
    assert plate.mesh == (2, 2)
    model.clamp(plate.edge(x=0.0))
    model.add_load(pz.loads.SurfaceCharge(0.01))
    result = model.solve_static()
    xs, ys = np.array([[0.1, 0.05], [0.1, 0.0]]), np.array([[0.1, 0.1], [0.05, 0.0]])
    u = result.displacement(xs, ys)
    phi = result.potential(xs, ys)
    assert u.shape == (2, 2, 3) and phi.shape == (2, 2)
    for i in range(2):
        for j in range(2):
            np.testing.assert_array_equal(u[i, j], result.displacement(xs[i, j], ys[i, j]))
            assert phi[i, j] == result.potential(xs[i, j], ys[i, j])
    assert isinstance(result.potential(0.1, 0.1), float)
    np.testing.assert_array_equal(u[1, 1], 0.0)  # the clamped edge


def test_to_paraview_into_a_folder(tmp_path):
    result = pz.load_scene("paper-4.1", ["plate.mesh=[2,2]"]).solve_static()
    folder = tmp_path / "out"
    assert result.to_paraview(f"{folder}/") == folder / "paper-4.1.vtu"
    assert (folder / "paper-4.1.vtu").is_file() and not (tmp_path / "out.vtu").exists()
    assert result.to_paraview(folder) == folder / "paper-4.1.vtu"  # an existing folder
    assert result.to_paraview(tmp_path / "named") == tmp_path / "named.vtu"


@pytest.mark.parametrize("call, key", [
    (lambda: pz.load_scene(None), "scene"),
    (lambda: pz.load_scene(3), "scene"),
    (lambda: pz.load_scene("paper-4.1", "plate.mesh=[2,2]"), "overrides"),
    (lambda: setattr(pz.Model(), "effects", 3), "effects"),
])
def test_wrong_argument_types_are_library_errors(call, key):
    with pytest.raises(pz.SceneError) as info:
        call()
    assert info.value.key == key


def test_every_packaged_scene_stays_a_thin_plate():
    for name in ("paper-4.1", "paper-4.2", "paper-4.3", "paper-4.4", "hard-thin-plate"):
        plate = load_scene_file(name).plate
        assert plate.thickness < min(plate.length, plate.width)
    doc = {"material": "pvdf", "plate": {"length": 0.1, "width": 0.01, "thickness": 0.01,
                                         "mesh": [2, 1]}}
    with pytest.raises(pz.SceneError, match="plate.thickness"):
        load_scene_dict(doc)


def test_ground_without_the_electric_effects_is_a_scene_error():
    """Found by the run fuzz: a ground on a plate whose effects leave out the potential
    raised an IndexError in the set-up."""
    doc = {"material": "pvdf", "effects": ["membrane"],
           "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": [1, 1]},
           "bc": [{"at": {"x": 0.0}, "fix": "clamp"}, {"at": {"x": 0.1}, "fix": "ground"}]}
    with pytest.raises(pz.SceneError) as info:
        Problem(load_scene_dict(doc))
    assert info.value.key == "bc.1.fix" and "dielectric" in str(info.value)
