"""Layered sections through the solver: scene keys, planner and closed forms (FORMULATION §13).

Expected values come from closed forms (the bimorph and Timoshenko's unimorph curvature,
the free strain of a rotated orthotropic ply, the exact circle of a voltage roll-up),
from an independent route (the single-layer scene the same plate gives; central
differences of the residual; the kernels called one by one against the fused ones), or
are errors the scene loader must name.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.physics.effects import plan_effects
from piezoancf.scene.schema import load_scene_dict, load_scene_file, scene_to_dict
from piezoancf.solvers.static import solve_static

D31 = 22e-12
#: the PVDF of the bimorph closed form (FORMULATION §13, ν = 0); d32 = 0 keeps the free
#: curvature one-dimensional, so a line clamp adds no anticlastic boundary layer
BEAM_PVDF = {"young": 2e9, "poisson": 0.0, "density": 1780.0, "d31": D31, "d32": 0.0,
             "rel_permittivity": 12.0}


def bimorph(length=0.1, width=0.005, total=1e-3, mesh=(10, 2), volts=1.0, steps=1,
            material=BEAM_PVDF, parallel=False):
    """A cantilevered two-layer bimorph under ``volts``: series (opposite poling, V/2 per
    layer) or parallel (same poling, the outer faces against the middle: +V and −V)."""
    top = {"name": "top", "material": material, "thickness": total / 2,
           "poling": "up" if parallel else "down"}
    phi = (volts, -volts) if parallel else (volts / 2, volts / 2)
    return {
        "plate": {"length": length, "width": width, "mesh": list(mesh)},
        "layer": [{"name": "bot", "material": material, "thickness": total / 2}, top],
        "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
        "load": [{"kind": "voltage", "layer": "bot", "value": phi[0]},
                 {"kind": "voltage", "layer": "top", "value": phi[1]}],
        "static": {"steps": steps},
        "probe": [{"name": f"x{round(x * 1000)}", "at": {"x": x, "y": width / 2},
                   "quantities": ["ux", "uz"]} for x in (0.02, 0.04, 0.06, 0.08, 0.1)],
    }


def solve(data: dict, **kw):
    problem = Problem(load_scene_dict(data), **kw)
    result = solve_static(problem)
    assert result.converged, result.message
    return problem, result.steps[-1].x


def test_bimorph_deflection_line_is_the_closed_form():
    """δ(x) = 3 d31 V x²/(2H²) (FORMULATION §13): 3.30e-7 m at the tip at 1 V. Cubic
    Hermite elements hold a parabola exactly, so the only error is the geometric
    nonlinearity ((δ/L)² ~ 1e-11) and the Newton tolerance."""
    problem, x = solve(bimorph())
    probes = problem.probe_values(x)
    for name, values in probes.items():
        at = int(name[1:]) * 1e-3
        expected = 3 * D31 * 1.0 * at**2 / (2 * 1e-3**2)
        assert values["uz"] == pytest.approx(-expected, rel=1e-7)  # voltage up bends down
    assert probes["x100"]["uz"] == pytest.approx(-3.30e-7, rel=1e-9)
    assert problem.plan.effects == ("membrane", "bending", "piezo", "dielectric")
    assert "membrane_bending" not in problem.plan.effects  # symmetric stack: B = 0


def test_packaged_bimorph_actuator_tip():
    """The shipped scene (d31 = d32, FORMULATION §17): the clamp stops the transverse
    curvature along x = 0, a boundary layer that moves the mid-line by about W²/(4L²)
    = 6e-4 of the beam value, hence the looser tolerance than with d32 = 0."""
    scene = load_scene_file("bimorph-actuator")
    problem = Problem(scene)
    x = solve_static(problem).steps[-1].x
    tip = problem.probe_values(x)["tip"]["uz"]
    assert abs(tip) == pytest.approx(3.30e-7, rel=1.5e-3)


def test_series_and_parallel_give_the_same_curvature_per_volt_per_layer():
    """FORMULATION §14: a series bimorph puts V/2 on each layer, a parallel one V; the
    curvature per volt across one layer is the same, 6 d31/H² (so parallel bends twice
    as much per terminal volt)."""
    probe = "x100"
    p_s, x_s = solve(bimorph(volts=1.0))
    p_p, x_p = solve(bimorph(volts=1.0, parallel=True))
    tip_s = p_s.probe_values(x_s)[probe]["uz"]
    tip_p = p_p.probe_values(x_p)[probe]["uz"]
    assert tip_p / 1.0 == pytest.approx(tip_s / 0.5, rel=1e-9)
    kappa_per_layer_volt = 6 * D31 / 1e-3**2
    assert -2 * tip_p / 0.1**2 == pytest.approx(kappa_per_layer_volt, rel=1e-7)


@pytest.mark.parametrize("reference", ["bottom", "mid", "top", 0.3e-4])
def test_unimorph_curvature_is_timoshenkos(reference):
    """A piezo layer on an elastic substrate: Timoshenko's bimetal curvature with the free
    strain Λ = d31 V/h_p (FORMULATION §13), whatever surface is the reference (the
    kinematics move with it, the curvature does not). Small voltage: κL ~ 1e-6."""
    e_s, h_s, e_p, h_p, volts, length = 4e9, 100e-6, 2e9, 28e-6, 10.0, 0.02
    data = {
        "plate": {"length": length, "width": 0.004, "mesh": [8, 2], "reference": reference},
        "layer": [{"name": "pet", "material": {"young": e_s, "poisson": 0.0}, "thickness": h_s},
                  {"name": "film", "material": BEAM_PVDF, "thickness": h_p}],
        "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
        "load": [{"kind": "voltage", "value": volts}],
        "probe": [{"name": "tip", "at": {"x": length, "y": 0.002}}],
    }
    problem, x = solve(data)
    assert "membrane_bending" in problem.plan.effects  # asymmetric stack: B ≠ 0
    # the field E3 = −φ/h_p along +n: free strain Λ = d31 E3 (the film shortens, it curls up)
    strain = D31 * (-volts / h_p)
    kappa = (6 * e_s * e_p * h_s * h_p * (h_s + h_p) * strain /
             (e_s**2 * h_s**4 + 4 * e_s * e_p * h_s**3 * h_p + 6 * e_s * e_p * h_s**2 * h_p**2
              + 4 * e_s * e_p * h_s * h_p**3 + e_p**2 * h_p**4))
    tip = problem.probe_values(x)["tip"]["uz"]
    assert tip == pytest.approx(-kappa * length**2 / 2, rel=1e-5)


def test_bimorph_rolls_into_an_exact_circle():
    """A free-ended bimorph strip (d32 = 0, ν = 0) keeps zero membrane strain and uniform
    curvature κ = 3 d31 V/H² at any size: a half turn puts the tip at (0, −2/κ) from the
    clamp, a full turn back at the clamp, every node on the circle (FORMULATION §13).
    Large rotation with load stepping, two elements across (FORMULATION §12)."""
    length, total = 0.1, 1e-3
    kappa = 2 * math.pi / length  # a full turn at the last step
    volts = kappa * total**2 / (3 * D31)
    data = bimorph(length=length, width=0.01, mesh=(16, 2), volts=volts, steps=24)
    problem = Problem(load_scene_dict(data))
    result = solve_static(problem)
    assert result.converged and result.cuts == 0
    for step in result.steps:
        k = kappa * step.factor
        radius = 1 / k
        r = problem.nodal(step.x)[0][:, :3]
        # the circle in the x–z plane through the clamp, tangent to x there, centre below
        distance = np.hypot(r[:, 0], r[:, 2] + radius)
        assert np.max(np.abs(distance - radius)) < 5e-4 * length
        assert np.max(np.abs(r[:, 1] - problem.mesh.reference_coordinates()[:, 1])) < 1e-12
    half = next(s for s in result.steps if s.factor == pytest.approx(0.5))
    tip = problem.probe_values(half.x)["x100"]
    assert tip["ux"] == pytest.approx(-length, rel=1e-4)
    assert tip["uz"] == pytest.approx(-2 * length / math.pi, rel=1e-4)
    full = problem.probe_values(result.steps[-1].x)["x100"]
    assert full["ux"] == pytest.approx(-length, rel=1e-3)
    assert abs(full["uz"]) < 1e-4 * length


@pytest.mark.parametrize("angle", [0.0, 90.0, 30.0])
def test_orthotropic_ply_free_strain_rotates_with_its_angle(angle):
    """One centred MFC P2 ply under a voltage, held by a point clamp (statically
    determinate: no stress): its strain is the free strain d̄ E3 rotated by the ply angle,
    ε_xx = d31 c² + d32 s², ε_yy = d31 s² + d32 c², γ_xy = 2 (d31 − d32) s c (times E3),
    with the clamp's r_x·e_y = 0 putting all of γ into r_y."""
    length, width, h, volts = 0.04, 0.02, 0.3e-3, 100.0
    data = {
        "plate": {"length": length, "width": width, "mesh": [2, 2]},
        "layer": [{"name": "mfc", "material": "mfc-p2", "thickness": h, "angle": angle}],
        "bc": [{"at": {"x": 0.0, "y": 0.0}, "fix": "clamp"}],
        "load": [{"kind": "voltage", "value": volts}],
        "probe": [{"name": "a", "at": {"x": length, "y": 0.0}},
                  {"name": "b", "at": {"x": 0.0, "y": width}}],
    }
    problem, x = solve(data)
    assert problem.section.is_laminate  # orthotropic: the laminate kernels
    d31, d32, field = -1.7e-10, -1.0e-10, -volts / h
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    exx, eyy = (d31 * c * c + d32 * s * s) * field, (d31 * s * s + d32 * c * c) * field
    gxy = 2 * (d31 - d32) * s * c * field
    # the kernels' strain is Green–Lagrange: r_x = (a, 0, 0), r_y = (b, c, 0) with
    # a² = 1 + 2 ε_xx, a b = γ_xy, b² + c² = 1 + 2 ε_yy (exact for a uniform strain)
    a = math.sqrt(1 + 2 * exx)
    b = gxy / a
    c_ = math.sqrt(1 + 2 * eyy - b * b)
    probes = problem.probe_values(x)
    scale = abs(d31 * field) * length
    assert probes["a"]["ux"] == pytest.approx((a - 1) * length, abs=1e-6 * scale)
    assert probes["b"]["uy"] == pytest.approx((c_ - 1) * width, abs=1e-6 * scale)
    assert probes["b"]["ux"] == pytest.approx(b * width, abs=1e-6 * scale)
    assert abs(probes["a"]["uz"]) < 1e-9 * scale  # centred single ply: no bending


def test_one_centred_layer_runs_todays_kernels_with_todays_numbers():
    """A [[layer]] stack of one isotropic layer on the mid-surface is the single-layer
    plate: same kernels, same unknowns, the same state to round-off."""
    base = scene_to_dict(load_scene_file("paper-4.3", ["plate.mesh=[4,4]"]))
    stacked = copy.deepcopy(base)
    material = stacked.pop("material")
    thickness = stacked["plate"].pop("thickness")
    stacked["layer"] = [{"name": "film", "material": material, "thickness": thickness}]
    p0, x0 = solve(base)
    p1, x1 = solve(stacked)
    assert p1.element_kernels == p0.element_kernels
    assert p1.dofs.components == p0.dofs.components
    assert np.max(np.abs(x1 - x0)) <= 1e-14 * np.max(np.abs(x0))


def _random_state(problem: Problem, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = problem.reference_state()
    x += 1e-3 * rng.standard_normal(x.size) * np.where(problem.is_electric_dof, 100.0,
                                                       problem.mesh.length)
    return x


THREE_LAYERS = {
    "plate": {"length": 0.03, "width": 0.02, "mesh": [2, 2], "reference": "bottom"},
    "layer": [{"name": "a", "material": "pzt5a", "thickness": 0.2e-3},
              {"name": "shim", "material": "brass", "thickness": 0.1e-3},
              {"name": "b", "material": "pvdf", "thickness": 0.1e-3, "poling": "down"},
              {"name": "c", "material": "mfc-p2", "thickness": 0.2e-3, "angle": 20.0}],
    "bc": [{"at": {"x": 0.0}, "fix": "clamp"}, {"at": {"x": 0.03, "y": 0.0}, "fix": ["phi:b"]}],
    "load": [{"kind": "surface_charge", "layer": "a", "value": 1e-4}],
}


def test_fused_laminate_kernels_equal_the_calls_one_by_one():
    """Three piezoelectric layers: laminate_coupled2 on the bottom two and the per-layer
    kernels for the third, scattered by index, against every kernel called on its own."""
    scene = load_scene_dict(THREE_LAYERS)
    fused, single = Problem(scene), Problem(scene, fused=False)
    assert fused.element_kernels[0] == "laminate_coupled2"
    assert "laminate_coupled2" not in single.element_kernels
    x = _random_state(fused)
    scales = fused.load_scales(1.0)
    r_f, k_f = fused.residual_and_jacobian(x, np.zeros(0), scales)
    r_s, k_s = single.residual_and_jacobian(x, np.zeros(0), scales)
    assert np.max(np.abs(r_f - r_s)) <= 1e-10 * np.max(np.abs(r_s))
    assert abs(k_f - k_s).max() <= 1e-10 * abs(k_s).max()


def test_laminate_jacobian_is_the_derivative_of_the_residual():
    """Central differences of the residual over a few free unknowns of each field."""
    problem = Problem(load_scene_dict(THREE_LAYERS), fused=False)
    x = _random_state(problem, 1)
    scales = problem.load_scales(1.0)
    _, jac = problem.residual_and_jacobian(x, np.zeros(0), scales)
    jac = jac.toarray()
    rng = np.random.default_rng(2)
    for j in rng.choice(problem.free.size, 12, replace=False):
        h = 1e-6 * (100.0 if problem.free_is_electric[j] else problem.mesh.length)
        plus, minus = x.copy(), x.copy()
        plus[problem.free[j]] += h
        minus[problem.free[j]] -= h
        r_p, _ = problem.residual_and_jacobian(plus, np.zeros(0), scales, want_k=False)
        r_m, _ = problem.residual_and_jacobian(minus, np.zeros(0), scales, want_k=False)
        column = (r_p - r_m) / (2 * h)
        assert np.max(np.abs(column - jac[:, j])) <= 1e-5 * np.max(np.abs(jac[:, j])) + 1e-8


def test_planner_explains_the_section():
    scene = load_scene_dict(THREE_LAYERS)
    plan = plan_effects(scene)
    assert "membrane_bending" in plan.effects
    assert "asymmetric" in plan.reasons["membrane_bending"]
    assert plan.section is not None
    lines = plan.section.describe()
    assert any("membrane–bending coupling on" in line for line in lines)
    problem = Problem(scene)
    assert problem.dofs.fields == ("mechanical", "electric:a", "electric:b", "electric:c")
    # phi:b grounded at one corner node: its value and no derivative (a single node)
    node = problem.mesh.select_nodes(scene.bcs[1].at, "at")
    assert problem.constraints.fixed[problem.dofs.dofs(node, "phi:b")].all()
    assert not problem.constraints.fixed[problem.dofs.dofs(node, "phi:a")].any()


def _stack(**changes):
    data = copy.deepcopy(THREE_LAYERS)
    for key, value in changes.items():
        target = data
        *path, last = key.split(".")
        for part in path:
            target = target[int(part)] if part.isdigit() else target[part]
        if value is None:
            target.pop(last)
        else:
            target[last] = value
    return data


@pytest.mark.parametrize(("changes", "key", "words"), [
    ({"layer.1.thickness": 0.0}, "layer.1.thickness", "not positive"),
    ({"layer.1.thickness": -1e-4}, "layer.1.thickness", "not positive"),
    ({"layer.1.poling": "up"}, "layer.1.poling", "elastic"),
    ({"layer.0.angle": 10.0}, "layer.0.angle", "isotropic"),
    ({"plate.thickness": 1e-3}, "plate.thickness", "sum of the layers"),
    ({"material": "pvdf"}, "material", "the layers carry the materials"),
    ({"layer.2.name": "a"}, "layer.2.name", "duplicate"),
    ({"layer.0.poling": "sideways"}, "layer.0.poling", "sideways"),
    ({"plate.reference": 1.0}, "plate.reference", "outside the stack"),
    ({"load.0.layer": None}, "load.0.layer", "must name one"),
    ({"load.0.layer": "shim"}, "load.0.layer", "not a piezoelectric layer"),
    ({"layer.3.material": {"young1": 1e9, "young2": 1e9, "shear12": 1e8, "poisson12": 0.3,
                           "d31": 1e-10}}, "layer.3.material.rel_permittivity", "missing"),
])
def test_bad_stacks_are_named(changes, key, words):
    with pytest.raises(SceneError) as err:
        load_scene_dict(_stack(**changes))
    assert err.value.key == key
    assert words in str(err.value)


def test_an_orthotropic_material_needs_a_stack():
    data = {"material": "mfc-p2", "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3,
                                            "mesh": [1, 1]}}
    with pytest.raises(SceneError, match="needs a \\[\\[layer\\]\\] stack") as err:
        load_scene_dict(data)
    assert err.value.key == "material"


def test_a_potential_probe_must_name_its_layer():
    data = _stack()
    data["probe"] = [{"name": "p", "at": {"x": 0.03, "y": 0.0}, "quantities": ["phi"]}]
    with pytest.raises(SceneError, match="phi:a, phi:b, phi:c"):
        load_scene_dict(data)
    data["probe"][0]["quantities"] = ["phi:c", "uz"]
    scene = load_scene_dict(data)
    assert scene.probes[0].quantities == ("phi:c", "uz")


def test_a_stack_round_trips_and_builds_through_the_api():
    import piezoancf as pz

    scene = load_scene_dict(THREE_LAYERS)
    assert load_scene_dict(scene_to_dict(scene)) == scene
    model = pz.Model("stack")
    plate = model.add_plate(size=(0.03, 0.02), mesh=(2, 2), reference="bottom")
    for layer in THREE_LAYERS["layer"]:
        model.add_layer(layer["material"], layer["thickness"], name=layer["name"],
                        poling=layer.get("poling"), angle=layer.get("angle"))
    model.clamp(plate.edge(x=0.0))
    model.fix(plate.node(0.03, 0.0), ["phi:b"])
    model.add_load(pz.loads.SurfaceCharge(1e-4, layer="a"))
    built = model.to_scene()
    assert (built.layers, built.plate, built.bcs, built.loads) == \
        (scene.layers, scene.plate, scene.bcs, scene.loads)
    with pytest.raises(SceneError, match="no stack"):
        one = pz.Model("one")
        one.add_plate(size=(0.1, 0.1), thickness=1e-3, mesh=(1, 1), material="pvdf")
        one.add_layer("pvdf", 1e-3)


def test_mfc_p1_d33_ply_strains_along_its_fibres():
    """An MFC P1 ply (d33 mode): the field runs along the fibres, E1 = −φ/pitch, so the
    free strain is d33 E1 along them and d31 E1 across (FORMULATION §13), here at 90°:
    along y and along x."""
    length, width, h, pitch, volts, d33, d31 = 0.04, 0.02, 0.3e-3, 0.5e-3, 50.0, 4.6e-10, -2.1e-10
    ply = {"young1": 30.336e9, "young2": 15.857e9, "shear12": 5.515e9, "poisson12": 0.31,
           "d31": d31, "d33": d33, "rel_permittivity": 1500.0, "mode": "d33", "pitch": pitch}
    data = {
        "plate": {"length": length, "width": width, "mesh": [2, 2]},
        "layer": [{"name": "p1", "material": ply, "thickness": h, "angle": 90.0}],
        "bc": [{"at": {"x": 0.0, "y": 0.0}, "fix": "clamp"}],
        "load": [{"kind": "voltage", "value": volts}],
        "probe": [{"name": "a", "at": {"x": length, "y": 0.0}},
                  {"name": "b", "at": {"x": 0.0, "y": width}}],
    }
    problem, x = solve(data)
    field = -volts / pitch
    probes = problem.probe_values(x)
    # Green–Lagrange strain: a stretch sqrt(1 + 2 ε) - 1 (no shear at 90°)
    assert probes["b"]["uy"] == pytest.approx((math.sqrt(1 + 2 * d33 * field) - 1) * width,
                                              rel=1e-6)
    assert probes["a"]["ux"] == pytest.approx((math.sqrt(1 + 2 * d31 * field) - 1) * length,
                                              rel=1e-6)


def test_bimorph_first_mode_is_euler_bernoullis():
    """A layered section through the modal analysis: the bimorph cantilever (ν = 0, its
    layers' potentials held by the voltage loads) has its first bending mode at
    Euler–Bernoulli's λ1²/(2π) √(EI/(ρA)) / L² = 17.1232 Hz (λ1 = 1.8751040687), with the
    stack's mass per area Σ ρ_k h_k and D = E H³/12."""
    from piezoancf.solvers.modal import solve_modal

    scene = load_scene_file("bimorph-actuator", ["analysis=modal", "modal.modes=1",
                                                 "modal.circuit=short"])
    result = solve_modal(Problem(scene))
    lam, young, total, rho, length = 1.8751040687, 2e9, 1e-3, 1780.0, 0.1
    beam = lam**2 / (2 * math.pi) * math.sqrt(young * total**2 / (12 * rho)) / length**2
    assert result.frequencies["short"][0] == pytest.approx(beam, rel=2e-4)
