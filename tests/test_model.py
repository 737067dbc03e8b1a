"""The Python model-building API: a thin layer over scenes, bit for bit the same results."""

from __future__ import annotations

import numpy as np
import pytest

import piezoancf as pz
from piezoancf import loads
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import Selection, load_scene_file
from piezoancf.solvers.static import solve_static

DESCRIPTION = "charge-driven in-plane deformation of a corner-clamped PVDF patch"


def build_41() -> pz.Model:
    model = pz.Model(name="paper-4.1", description=DESCRIPTION)
    plate = model.add_plate(size=(0.1, 0.1), thickness=1e-3, mesh=(6, 6), material=pz.PVDF)
    model.clamp(plate.node(0.0, 0.0))
    model.add_load(loads.SurfaceCharge(0.01))
    model.add_probe("A", 0.1, 0.1, quantities=("ux", "uy", "phi"))
    model.add_probe("B", 0.1, 0.05, quantities=("ux", "uy", "phi"))
    return model


@pytest.fixture(scope="module")
def model_41() -> pz.Model:
    return build_41()


@pytest.fixture(scope="module")
def result_41(model_41: pz.Model) -> pz.Result:
    return model_41.solve_static()


def test_public_api() -> None:
    assert pz.__version__ == "0.1.0"
    for name in pz.__all__:
        assert hasattr(pz, name), name
    assert issubclass(pz.SceneError, pz.PiezoError)
    assert issubclass(pz.SolveError, pz.PiezoError)
    assert pz.materials.PVDF is pz.PVDF


def test_python_model_is_the_packaged_scene(model_41: pz.Model) -> None:
    assert model_41.to_scene() == load_scene_file("paper-4.1")


def test_same_results_as_the_scene_bit_for_bit(result_41: pz.Result) -> None:
    scene = load_scene_file("paper-4.1")
    problem = Problem(scene, result_41.backend)
    reference = solve_static(problem)
    x = reference.steps[-1].x
    assert np.array_equal(result_41.state, x)
    assert result_41.probes == problem.probe_values(x)
    assert result_41.energies == problem.energies(x)
    assert result_41.stats["newton_iterations"] == reference.newton_iterations
    assert result_41.stats["load_steps"] == len(reference.steps)
    assert result_41.stats["converged"] is True
    q, e = problem.nodal(x)
    assert np.array_equal(result_41.positions, q[:, :3])
    assert np.array_equal(result_41.slopes_x, q[:, 3:6])
    assert np.array_equal(result_41.slopes_y, q[:, 6:9])
    assert e is not None and result_41.potentials is not None
    assert np.array_equal(result_41.potentials, e[:, 0])
    assert result_41.positions.shape == (49, 3)
    assert result_41.potentials.shape == (49,)


def test_solved_twice_identical(model_41: pz.Model, result_41: pz.Result) -> None:
    again = model_41.solve_static()
    assert np.array_equal(again.state, result_41.state)
    assert again.probes == result_41.probes


def test_point_evaluation_matches_probes(result_41: pz.Result) -> None:
    u = result_41.displacement(0.1, 0.1)
    a = result_41.probes["A"]
    assert u[0] == a["ux"] and u[1] == a["uy"]
    assert result_41.potential(0.1, 0.1) == a["phi"]
    b = result_41.displacement(0.1, 0.05)
    assert b[0] == result_41.probes["B"]["ux"]
    assert np.allclose(result_41.displacement(0.0, 0.0), 0.0)
    with pytest.raises(pz.SceneError):
        result_41.displacement(0.2, 0.0)


def test_toml_round_trip(model_41: pz.Model, tmp_path) -> None:
    path = model_41.to_toml(tmp_path / "patch.toml")
    loaded = pz.load_scene(path)
    assert loaded.to_scene() == model_41.to_scene()
    assert pz.Model.from_scene(model_41.to_scene()).to_scene() == model_41.to_scene()
    assert pz.load_scene("paper-4.1").to_scene() == model_41.to_scene()


def test_save_load_round_trip(result_41: pz.Result, tmp_path) -> None:
    path = result_41.save(tmp_path / "result")
    back = pz.Result.load(path)
    for name in ("state", "reference", "positions", "displacements", "slopes_x", "slopes_y",
                 "potentials", "potential_gradients", "multipliers"):
        assert np.array_equal(getattr(back, name), getattr(result_41, name)), name
    assert back.scene == result_41.scene
    assert back.probes == result_41.probes
    assert back.energies == result_41.energies
    assert back.stats == result_41.stats
    assert back.effects == result_41.effects
    assert back.unknowns == result_41.unknowns
    assert np.array_equal(back.displacement(0.05, 0.03), result_41.displacement(0.05, 0.03))
    text = repr(back)
    assert "paper-4.1" in text and "probe A" in text and "piezo" in text


def test_paraview(result_41: pz.Result, tmp_path) -> None:
    import meshio

    path = result_41.to_paraview(tmp_path / "patch.vtu")
    mesh = meshio.read(path)
    assert np.allclose(mesh.point_data["displacement"], result_41.displacements)


def test_load_constructors_and_selections() -> None:
    model = pz.Model(name="cantilever", analysis="static")
    plate = model.add_plate(size=(0.2, 0.05), thickness=1e-3, mesh=(4, 2), material="pvdf")
    model.clamp(plate.edge(x=0.0))
    model.fix(plate.edge(y=0.0), ["uy"])
    model.ground(plate.node(0.0, 0.0))
    model.add_load(loads.EdgeTraction(plate.edge(x=0.2), (1e3, 0.0, 0.0)))
    model.add_load(loads.EdgeForce(plate.edge(x=0.2), (0.0, 0.0, -1e-3)))
    model.add_load(loads.PointForce(plate.node(0.2, 0.05), [0.0, 0.0, 1e-4]))
    model.add_load(loads.Gravity())
    model.add_load(loads.Voltage(10.0, region=plate.region(x=(0.0, 0.1))))
    model.add_load(loads.EdgeMoment(plate.edge(x=0.2), 1e-4, (0.0, 1.0, 0.0)))
    model.effects = ["membrane", "bending", "piezo", "dielectric", "gravity"]
    scene = model.to_scene()
    assert [ld.kind for ld in scene.loads] == ["edge_traction", "edge_force", "point_force",
                                               "gravity", "voltage", "edge_moment"]
    assert scene.loads[3].g == (0.0, 0.0, -9.81)
    assert scene.loads[4].region == Selection(x=(0.0, 0.1))
    assert scene.effects == ("membrane", "bending", "piezo", "dielectric", "gravity")
    pinned = pz.Model(name="pinned")
    p2 = pinned.add_plate(size=(0.1, 0.1), thickness=1e-3, mesh=(2, 2), material=pz.PVDF)
    pinned.pin(p2.edge(x=0.0))
    pinned.add_joint(p2.node(0.1, 0.1), position=(0.1, 0.1, 0.0))
    assert pinned.to_scene().joints[0].position == (0.1, 0.1, 0.0)


@pytest.mark.parametrize(("call", "key"), [
    (lambda: pz.Model().add_plate(size=(0.1, 0.1), thickness=0, mesh=(2, 2), material="pvdf"),
     "plate.thickness"),
    (lambda: pz.Material(young=-1, poisson=0.3), "material.young"),
    (lambda: pz.Model().add_plate(size=(0.1, 0.1), thickness=1e-3, mesh=(0, 2),
                                  material="pvdf"), "plate.mesh"),
    (lambda: pz.Model().add_plate(size=(0.1, 0.1), thickness=1e-3, mesh=(2, 2),
                                  material="pvfd"), "material"),
    (lambda: build_41().add_probe("C", 0.2, 0.1), "probe.2.at.x"),
    (lambda: build_41().add_probe("A", 0.1, 0.1), "probe.2.name"),
    (lambda: build_41().add_load(loads.SurfaceCharge(0.01, region={"x": (0.0, 0.5)})),
     "load.1.region.x"),
    (lambda: build_41().add_load(loads.Voltage(amplitude=1.0, frequency=2.0)),
     "load.1.amplitude"),
    (lambda: build_41().add_load(loads.EdgeForce({"x": 0.05}, (1.0, 0.0, 0.0))), "load.1.at"),
    (lambda: build_41().fix({"x": 0.0}, ["ux", "uq"]), "bc.1.fix"),
    (lambda: build_41().add_plate(size=(1, 1), thickness=1, mesh=(1, 1), material="pvdf"),
     "plate"),
    (lambda: pz.Model().clamp({"x": 0.0}), "plate"),
    (lambda: build_41().plate.node(0.03, 0.0), "at"),
    (lambda: setattr(build_41(), "effects", ["membrane", "magic"]), "effects"),
])
def test_bad_input_names_the_key(call, key) -> None:
    with pytest.raises(pz.SceneError) as info:
        call()
    assert info.value.key == key, str(info.value)


def test_failed_call_leaves_the_model_unchanged() -> None:
    model = build_41()
    before = model.to_scene()
    with pytest.raises(pz.SceneError):
        model.add_probe("C", 0.2, 0.1)
    assert model.to_scene() == before
