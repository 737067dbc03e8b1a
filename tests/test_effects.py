"""The effect registry (issue 5, items 1-5): which effects and unknowns each scene gets,
that pruning is exact where it is claimed exact, and that a kernel not called for is
never called.

Unknown counts are derived by hand from the mesh: an n×m mesh has (n+1)(m+1) nodes; per
node 6 in-plane coordinates (x, y of r, r_x, r_y), 3 out-of-plane ones (z of r, r_x, r_y;
dropped by the in-plane model) and 3 electric ones (φ, φ_x, φ_y; only with piezo +
dielectric). A clamp fixes all 9 mechanical coordinates of its nodes.
"""

from __future__ import annotations

import numpy as np
import pytest

from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.fem.kernels import EFFECT_INFO
from piezoancf.physics.effects import EFFECTS, UNKNOWN_GROUPS, plan_effects
from piezoancf.scene.schema import load_scene_dict, load_scene_file, packaged_scenes
from piezoancf.solvers.checks import OutOfPlaneStability
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.static import solve_static

ALL_FOUR = 'effects=["membrane","bending","piezo","dielectric"]'
NODES_6X6 = 7 * 7  # 49

EXPECTED = {
    # corner clamp: one node holds ux, uy and rx_y (its orientation in the plane; the
    # strain stays free); charge: 3 electric per node
    "paper-4.1": (("membrane", "piezo", "dielectric"), True,
                  {"mechanical": NODES_6X6 * 6 - 1 * 3,  # 291
                   "electrical": NODES_6X6 * 3, "multipliers": 0}),  # 147
    # clamp on x = 0 (7 nodes: ux, uy and the slope along the line, ry_x, ry_y, each);
    # open circuit: every potential is free
    "paper-4.2": (("membrane", "piezo", "dielectric"), True,
                  {"mechanical": NODES_6X6 * 6 - 7 * 4,  # 266
                   "electrical": NODES_6X6 * 3, "multipliers": 0}),  # 147
    # full electrodes on both faces: every node's φ, φ_x, φ_y is prescribed (0 free)
    "paper-4.3": (("membrane", "piezo", "dielectric", "inertia"), True,
                  {"mechanical": NODES_6X6 * 6 - 7 * 4,  # 266
                   "electrical": NODES_6X6 * 3 - NODES_6X6 * 3, "multipliers": 0}),  # 0
    # gravity along -z: the full plate; a spherical joint adds 3 multipliers, fixes nothing
    "paper-4.4": (("membrane", "bending", "piezo", "dielectric", "inertia", "gravity"), False,
                  {"mechanical": NODES_6X6 * 9,  # 441
                   "electrical": NODES_6X6 * 3, "multipliers": 3}),  # 147
}


def test_registry_declares_unknowns_kernels_and_ingredients():
    for name, effect in EFFECTS.items():
        assert set(effect.unknowns) <= set(UNKNOWN_GROUPS), name
        assert effect.called_for_by, name
        for kernel in effect.kernels:
            assert kernel in EFFECT_INFO, (name, kernel)
    assert EFFECTS["bending"].unknowns == ("in-plane", "out-of-plane")
    assert "electric" in EFFECTS["dielectric"].unknowns
    assert EFFECTS["inertia"].kernels == () and EFFECTS["gravity"].kernels == ()


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_packaged_scene_effects_and_unknowns(name):
    effects, in_plane, counts = EXPECTED[name]
    problem = Problem(load_scene_file(name))
    assert problem.plan.effects == effects
    assert problem.plan.in_plane is in_plane
    assert problem.unknown_counts() == counts
    assert (problem.mass_full is not None) == ("inertia" in effects)


def test_piezo_under_mechanical_load_keeps_the_field_and_says_why():
    plan = plan_effects(load_scene_file("paper-4.2", ["probe.0.quantities=[\"ux\"]",
                                                     "probe.1.quantities=[\"ux\"]",
                                                     "probe.2.quantities=[\"ux\"]"]))
    assert "piezo" in plan.effects and plan.electric
    assert "open-circuit stiffening" in plan.reasons["piezo"]


HARD = sorted(n for n in packaged_scenes() if n.startswith("hard-"))


@pytest.mark.parametrize("name", HARD)
def test_hard_scene_plan_is_consistent(name):
    """Scenes added later: counts follow from the plan's unknown groups."""
    problem = Problem(load_scene_file(name))
    plan, mesh = problem.plan, problem.mesh
    per_node = sum(UNKNOWN_GROUPS[g] for g in plan.unknown_groups() if g != "electric")
    counts = problem.unknown_counts()
    assert counts["mechanical"] <= mesh.n_nodes * per_node
    assert plan.in_plane == ("bending" not in plan.effects)
    if not plan.electric:
        assert counts["electrical"] == 0 and problem.ndpn == 9


# ------------------------------------------------------------------- exact pruning
def _solve(scene):
    problem = Problem(scene)
    result = solve_static(problem)
    assert result.converged
    return problem, result.steps[-1].x


@pytest.mark.parametrize("name", ["paper-4.1", "paper-4.2"])
def test_in_plane_model_equals_full_plate(name):
    mesh = "plate.mesh=[4,4]"
    p_in, x_in = _solve(load_scene_file(name, [mesh]))
    p_full, x_full = _solve(load_scene_file(name, [mesh, ALL_FOUR]))
    assert p_in.plan.in_plane and not p_full.plan.in_plane
    # 25 nodes × 3 out-of-plane coordinates more, less those the clamp fixes
    clamped = 1 if name == "paper-4.1" else 5
    assert p_full.unknown_counts()["mechanical"] - p_in.unknown_counts()["mechanical"] == \
        25 * 3 - clamped * 3
    v_in, v_full = p_in.probe_values(x_in), p_full.probe_values(x_full)
    for probe, values in v_in.items():
        for q, value in values.items():
            # measured ≤ 6.5e-15 (auto, banded) and 1.5e-12 (superlu); zeros stay exactly 0
            assert v_full[probe][q] == pytest.approx(value, rel=2e-11, abs=1e-18), (probe, q)


def test_in_plane_model_equals_full_plate_dynamic_43():
    over = ["plate.mesh=[3,3]", "dynamic.t_end=0.01", "dynamic.dt=2e-3"]
    p_in = Problem(load_scene_file("paper-4.3", over))
    p_full = Problem(load_scene_file("paper-4.3", [*over, 'effects=["membrane","bending",'
                                                   '"piezo","dielectric","inertia"]']))
    assert p_in.plan.in_plane and not p_full.plan.in_plane
    r_in = solve_dynamic(p_in, progress=False)
    r_full = solve_dynamic(p_full, progress=False)
    ux_in = np.array([p["A"]["ux"] for p in r_in.probes])
    ux_full = np.array([p["A"]["ux"] for p in r_full.probes])
    # measured ≤ 1.0e-12 of max |u_x| (auto, superlu, banded)
    np.testing.assert_allclose(ux_full, ux_in, rtol=0, atol=1e-11 * np.abs(ux_in).max())


def _traction_patch(material) -> dict:
    return {"material": material,
            "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": [3, 3]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "edge_traction", "at": {"x": 0.1}, "traction": [2e4, 5e3, 0.0]}],
            "probe": [{"name": "A", "at": {"x": 0.1, "y": 0.1}, "quantities": ["ux", "uy"]}]}


def test_elastic_material_needs_no_electric_field():
    """An elastic plate (no electric unknowns) equals the same plate with the electric field
    simulated but no coupling (d31 = d32 = 0): the field is exactly decoupled."""
    elastic = {"young": 2.0e9, "poisson": 0.3}
    uncoupled = {**elastic, "d31": 0.0, "d32": 0.0, "rel_permittivity": 12.0}
    p_el, x_el = _solve(load_scene_dict(_traction_patch(elastic)))
    p_un, x_un = _solve(load_scene_dict(_traction_patch(uncoupled)))
    assert not p_el.plan.electric and p_un.plan.electric
    # 16 nodes: 16×6 − 4 clamped×4 (ux, uy, ry_x, ry_y) = 80 in-plane; the uncoupled one
    # adds 16×3 = 48 electric
    assert p_el.unknown_counts() == {"mechanical": 80, "electrical": 0, "multipliers": 0}
    assert p_un.unknown_counts() == {"mechanical": 80, "electrical": 48, "multipliers": 0}
    a_el, a_un = p_el.probe_values(x_el)["A"], p_un.probe_values(x_un)["A"]
    for q in ("ux", "uy"):
        assert a_un[q] == pytest.approx(a_el[q], rel=1e-12)  # measured: equal (0.0)


# ------------------------------------------------------------------- kernel calls
def _calls_during(problem, run) -> dict[str, int]:
    """The kernel calls of ``run``, less those of the in-plane model's out-of-plane stability
    check (issue 13): by design it evaluates the full energy, bending included, once per load
    step or output step (tests/test_inplane_stability.py); the solve itself pays only for
    the effects called for."""
    kernels = problem.backend.kernels
    for kernel in kernels.values():
        kernel.calls = 0
    matrix = OutOfPlaneStability.matrix

    def uncounted(self, x):
        before = {name: k.calls for name, k in kernels.items()}
        try:
            return matrix(self, x)
        finally:
            for name, k in kernels.items():
                k.calls = before[name]

    OutOfPlaneStability.matrix = uncounted
    try:
        run()
    finally:
        OutOfPlaneStability.matrix = matrix
    return {name: k.calls for name, k in kernels.items() if k.calls}


def _components(name: str) -> tuple[str, ...]:
    return tuple(getattr(EFFECT_INFO[name], "components", (name,)))


@pytest.mark.parametrize("scene, never", [
    (("paper-4.1", ["plate.mesh=[3,3]"]), {"bending"}),
    (("paper-4.2", ["plate.mesh=[3,3]", 'effects=["membrane"]',  # no phi probe without piezo
                    *(f'probe.{i}.quantities=["ux","uy"]' for i in range(3))]),
     {"bending", "piezo", "dielectric"}),
    (_traction_patch({"young": 2.0e9, "poisson": 0.3}), {"bending", "piezo", "dielectric"}),
])
def test_kernels_not_called_for_are_never_called(scene, never):
    scene = load_scene_dict(scene) if isinstance(scene, dict) else load_scene_file(*scene)
    problem = Problem(scene)
    calls = _calls_during(problem, lambda: solve_static(problem))
    assert calls, "no kernel was called at all"
    allowed = set(problem.plan.effects) | ({"edge_moment"} if problem.edge_moments else set())
    for name in calls:
        assert set(_components(name)) <= allowed, (name, problem.plan.effects)
        assert not set(_components(name)) & never, name


def test_dynamic_43_never_calls_bending_and_44_calls_it():
    p43 = Problem(load_scene_file("paper-4.3", ["plate.mesh=[2,2]", "dynamic.t_end=0.004",
                                                "dynamic.dt=2e-3"]))
    calls = _calls_during(p43, lambda: solve_dynamic(p43, progress=False))
    assert calls and all("bending" not in _components(n) for n in calls)
    p44 = Problem(load_scene_file("paper-4.4", ["plate.mesh=[2,2]", "dynamic.t_end=0.004",
                                                "dynamic.dt=2e-3"]))
    calls = _calls_during(p44, lambda: solve_dynamic(p44, progress=False))
    assert any("bending" in _components(n) for n in calls)


# ------------------------------------------------------------------- bad combinations
@pytest.mark.parametrize("scene, overrides, words", [
    ("paper-4.1", ['effects=["membrane"]'], "dielectric"),
    ("paper-4.1", ['effects=["membrane","piezo"]'], "together"),
    ("paper-4.2", ['effects=["bending"]'], "membrane"),
    ("paper-4.4", ['effects=["membrane","bending","gravity"]'], "inertia"),
    ("paper-4.4", ['effects=["membrane","bending","inertia"]'], "gravity"),
])
def test_unsolvable_combination_is_a_scene_error_naming_effects(scene, overrides, words):
    with pytest.raises(SceneError) as info:
        Problem(load_scene_file(scene, overrides))
    assert info.value.key == "effects"
    assert words in str(info.value)


def test_explicit_piezo_on_elastic_material_is_an_error():
    scene = _traction_patch({"young": 2.0e9, "poisson": 0.3})
    scene["effects"] = ["membrane", "piezo", "dielectric"]
    with pytest.raises(SceneError) as info:
        plan_effects(load_scene_dict(scene))
    assert info.value.key == "effects"
