"""Static solver against closed forms and independent routes (FORMULATION §4, §5, §10, §11).

Every expected value below is derived here from the formulation (or from textbook beam
theory), never read off the code: each test says where its number comes from.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezoancf.fem.assembly import Problem
from piezoancf.scene.materials import PVDF
from piezoancf.scene.schema import load_scene_dict, load_scene_file
from piezoancf.solvers.static import solve_static

L_PATCH = 0.1  # the paper's PVDF patch: 0.1 m x 0.1 m x 1 mm (FORMULATION §11)
H_PATCH = 1e-3


def solve(scene: dict | object, backend: str | None = None):
    scene = load_scene_dict(scene) if isinstance(scene, dict) else scene
    problem = Problem(scene, backend=backend)
    result = solve_static(problem)
    assert result.converged
    return problem, result, result.steps[-1].x


def nodal_strains(problem: Problem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Green–Lagrange membrane strain at every node from the nodal slopes (FORMULATION §2)."""
    mech, _ = problem.nodal(x)
    rx, ry = mech[:, 3:6], mech[:, 6:9]
    return 0.5 * (np.sum(rx * rx, 1) - 1.0), 0.5 * (np.sum(ry * ry, 1) - 1.0), np.sum(rx * ry, 1)


def patch(load: list[dict], bcs: list[dict], mesh=(4, 4), steps: int = 1, **extra) -> dict:
    scene = {"material": "pvdf",
             "plate": {"length": L_PATCH, "width": L_PATCH, "thickness": H_PATCH,
                       "mesh": list(mesh)},
             "bc": bcs, "load": load, "static": {"steps": steps}}
    scene.update(extra)
    return scene


# A free plate held against in-plane rigid motion only: corner (0,0) pinned (position),
# corner (L,0) held in y (no rotation about z). No slope is fixed, so any uniform strain
# is admissible and the plate can be stress free.
FREE_HOLD = [{"at": {"x": 0.0, "y": 0.0}, "fix": ["ux", "uy", "uz"]},
             {"at": {"x": L_PATCH, "y": 0.0}, "fix": ["uy"]}]


# ----------------------------------------------------------------------------- §10.1
@pytest.mark.parametrize("q", [1e-4, 1e-2])
def test_free_plate_uniform_charge_is_stress_free(q):
    """§10.1: σ = 0 ⇒ D_z = χ^T Ẽ_z = −q, ε0 = d̄ Ẽ_z, φ = −h Ẽ_z, at every node."""
    problem, _, x = solve(patch([{"kind": "surface_charge", "value": q}], FREE_HOLD))
    ez = -q / PVDF.chi_T  # Ẽ_z, from Gauss's law with zero stress (strain form of §4)
    exx, eyy, gxy = nodal_strains(problem, x)
    np.testing.assert_allclose(exx, PVDF.d31 * ez, rtol=1e-9)
    np.testing.assert_allclose(eyy, PVDF.d32 * ez, rtol=1e-9)
    assert np.max(np.abs(gxy)) <= 1e-9 * abs(PVDF.d31 * ez)
    _, elec = problem.nodal(x)
    np.testing.assert_allclose(elec[:, 0], -H_PATCH * ez, rtol=1e-9)
    # the gradients vanish: |φ_x| L small against φ
    assert np.max(np.abs(elec[:, 1:])) * L_PATCH <= 1e-9 * abs(H_PATCH * ez)
    # FORMULATION §10.1 quotes ε0_xx ≈ −2.165e-3 at q = 0.01 C/m²
    assert PVDF.d31 * (-0.01 / PVDF.chi_T) == pytest.approx(-2.165e-3, rel=1e-3)

    # second route: stress free means the supports carry nothing. Scale: the force a
    # strain of the same size would need, E h L |ε|.
    scale = PVDF.young * H_PATCH * L_PATCH * abs(PVDF.d31 * ez)
    assert np.max(np.abs(problem.reactions())) <= 1e-9 * scale


def test_free_plate_large_charge_green_lagrange():
    """§10.1 at q = 1 C/m²: ½((1 + u_x')² − 1) = ε0_xx with u_x' from the nodal slope r_x."""
    q = 1.0
    problem, _, x = solve(patch([{"kind": "surface_charge", "value": q}], FREE_HOLD, steps=10))
    ez = -q / PVDF.chi_T
    mech, elec = problem.nodal(x)
    ux_prime = mech[:, 3] - 1.0  # d(u_x)/dX = r_x·e_x − 1
    uy_prime = mech[:, 7] - 1.0
    np.testing.assert_allclose(0.5 * ((1 + ux_prime) ** 2 - 1), PVDF.d31 * ez, rtol=1e-9)
    np.testing.assert_allclose(0.5 * ((1 + uy_prime) ** 2 - 1), PVDF.d32 * ez, rtol=1e-9)
    # large strain (|ε| ≈ 0.22): the linear strain u_x' differs from ε0_xx by > 10 %
    assert abs(ux_prime[0] - PVDF.d31 * ez) > 0.1 * abs(PVDF.d31 * ez)
    # no rotation and no shear: the slopes stay along the axes
    assert np.max(np.abs(mech[:, [4, 5, 6, 8]])) <= 1e-9
    np.testing.assert_allclose(elec[:, 0], -H_PATCH * ez, rtol=1e-9)


# ----------------------------------------------------------------------------- §10.2
@pytest.mark.parametrize("sigma", [1.0e3, 5.0e4])
def test_open_circuit_uniaxial_stress(sigma):
    """§10.2, open circuit, uniaxial stress σ on x = L, D_z = 0.

    Closed form (derived here from §4): with D_z = ē·ε + χ̄33 Ẽ_z = 0,
    Ẽ_z = −(ē31 ε_xx + ē32 ε_yy)/χ̄33 and σ_PK2 = (c̄ + ē ēᵀ/χ̄33) ε (stiffened constants);
    uniaxial S = [S, 0, 0] gives ε = C_D⁻¹ S; φ = −h Ẽ_z = h (ē31 ε_xx + ē32 ε_yy)/χ̄33.
    The dead traction is nominal (first Piola–Kirchhoff): P_xx = λ_x S_xx with
    λ_x = |r_x|, so S = σ/λ_x (exact at any σ).

    Independent second route, the strain–charge form: ε_xx = S/E + d31 E_z,
    ε_yy = −ν S/E + d32 E_z, D_z = d31 S + χ^T E_z = 0 ⇒ φ = h d31 S/χ^T.
    """
    m = PVDF
    # x = 0 held in x only: ux and its tangential derivative ry_x = ∂u_x/∂y (ux ≡ 0 along
    # the whole edge, not only at the nodes: with ry_x free the Hermite edge interpolant
    # lets u_x bulge between nodes and the uniform state is not an equilibrium). Neither
    # constrains a strain; one node held in y removes the last rigid motion.
    bcs = [{"at": {"x": 0.0}, "fix": ["ux", "ry_x"]},
           {"at": {"x": 0.0, "y": 0.0}, "fix": ["uy"]}]
    load = [{"kind": "edge_traction", "at": {"x": L_PATCH}, "traction": [sigma, 0.0, 0.0]}]
    problem, _, x = solve(patch(load, bcs, mesh=(3, 3)))
    assert problem.plan.electric  # piezoelectric and open circuit: stiffened
    exx, eyy, gxy = nodal_strains(problem, x)
    stretch = np.sqrt(1.0 + 2.0 * exx.mean())
    s = sigma / stretch

    e = np.array([m.e31, m.e32, 0.0])
    c_d = m.plane_stress_stiffness() + np.outer(e, e) / m.chi33_bar
    eps = np.linalg.solve(c_d, [s, 0.0, 0.0])
    phi_closed = H_PATCH * (m.e31 * eps[0] + m.e32 * eps[1]) / m.chi33_bar

    np.testing.assert_allclose(exx, eps[0], rtol=1e-6)
    np.testing.assert_allclose(eyy, eps[1], rtol=1e-6)
    assert np.max(np.abs(gxy)) <= 1e-6 * abs(eps[0])
    _, elec = problem.nodal(x)
    np.testing.assert_allclose(elec[:, 0], phi_closed, rtol=1e-6)

    # strain–charge route (no ē, no χ̄ involved)
    ez = -m.d31 * s / m.chi_T
    assert eps[0] == pytest.approx(s / m.young + m.d31 * ez, rel=1e-9)
    assert eps[1] == pytest.approx(-m.poisson * s / m.young + m.d32 * ez, rel=1e-9)
    np.testing.assert_allclose(elec[:, 0], H_PATCH * m.d31 * s / m.chi_T, rtol=1e-6)


# ----------------------------------------------------------------------------- strips
E_STRIP, L_STRIP, B_STRIP, H_STRIP = 1.0e7, 1.0, 0.1, 0.01
EI = E_STRIP * B_STRIP * H_STRIP**3 / 12.0


def strip(load: dict, steps: int = 1) -> dict:
    return {"material": {"young": E_STRIP, "poisson": 0.0},
            "plate": {"length": L_STRIP, "width": B_STRIP, "thickness": H_STRIP,
                      "mesh": [16, 1]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}], "load": [load],
            "static": {"steps": steps},
            "probe": [{"name": "tip", "at": {"x": L_STRIP, "y": 0.5 * B_STRIP},
                       "quantities": ["ux", "uy", "uz"]}]}


def test_cantilever_small_tip_load_euler_bernoulli():
    """§10.3: w = P L³/(3 E I), ν = 0; P chosen for w = 1e-4 L (geometrically linear)."""
    w_target = 1e-4 * L_STRIP
    force = 3.0 * EI * w_target / L_STRIP**3
    problem, _, x = solve(strip({"kind": "edge_force", "at": {"x": L_STRIP},
                                 "force": [0.0, 0.0, force]}))
    assert "bending" in problem.plan.effects and not problem.plan.in_plane
    tip = problem.probe_values(x)["tip"]
    assert tip["uz"] == pytest.approx(force * L_STRIP**3 / (3.0 * EI), rel=1e-2)
    assert abs(tip["uy"]) <= 1e-9 * w_target


@pytest.mark.parametrize("turns, steps", [(0.5, 20), (1.0, 40)])
def test_cantilever_end_moment_rolls_into_circle(turns, steps):
    """§10.4: an end moment M bends the strip into a circle of radius R = EI/M (exact).

    Axis [0, −1, 0]: by the right-hand rule a moment about −y turns e_x toward +e_z, so
    the strip rolls up toward +z. Tip (reference x = L) at (R sin(L/R), 0, R(1 − cos(L/R))).
    M = π EI/L closes half a circle, M = 2π EI/L the full circle.
    """
    moment = 2.0 * math.pi * turns * EI / L_STRIP
    problem, result, x = solve(strip({"kind": "edge_moment", "at": {"x": L_STRIP},
                                      "moment": moment, "axis": [0.0, -1.0, 0.0]}, steps))
    radius = EI / moment
    expected = np.array([radius * math.sin(L_STRIP / radius), 0.0,
                         radius * (1.0 - math.cos(L_STRIP / radius))])
    tip = problem.probe_values(x)["tip"]
    position = np.array([L_STRIP + tip["ux"], 0.5 * B_STRIP + tip["uy"], tip["uz"]])
    expected[1] = 0.5 * B_STRIP
    assert np.linalg.norm(position - expected) <= 1e-2 * L_STRIP
    # the tip went round: its end slope r_x points along the circle's tangent
    mech, _ = problem.nodal(x)
    tip_nodes = np.flatnonzero(np.isclose(problem.mesh.nodes[:, 0], L_STRIP))
    theta = L_STRIP / radius
    tangent = np.array([math.cos(theta), 0.0, math.sin(theta)])
    for node in tip_nodes:
        rx = mech[node, 3:6]
        assert np.linalg.norm(rx / np.linalg.norm(rx) - tangent) <= 2e-2
    assert len(result.steps) >= steps


# ----------------------------------------------------------------------------- §11 4.1
@pytest.mark.parametrize("n", [1, 2, 3, 4, 6, 8, 12, 16, 24])
def test_paper_41_equals_the_free_plate_on_every_mesh(n):
    """4.1 (FORMULATION §10.1, §12): the corner clamp holds position and orientation only,
    a statically determinate support, so the patch deforms as a free one: stress free,
    ε0_xx = d31 Ẽ_z, ε0_yy = d32 Ẽ_z with Ẽ_z = −q/χ^T, an affine displacement that every
    mesh represents exactly. u_x, u_y at A and B equal the closed form to the Newton
    tolerance (increments ≤ 1e-10 × the plate size), φ = −h Ẽ_z to the same accuracy."""
    problem, _, x = solve(load_scene_file("paper-4.1", [f"plate.mesh=[{n},{n}]"]))
    q = 0.01
    field = -q / PVDF.chi_T
    stretch = np.sqrt(1.0 + 2.0 * np.array([PVDF.d31, PVDF.d32]) * field) - 1.0
    values = problem.probe_values(x)
    for name, at in (("A", (0.1, 0.1)), ("B", (0.1, 0.05))):
        expected = np.array(at) * stretch
        got = np.array([values[name]["ux"], values[name]["uy"]])
        assert np.max(np.abs(got - expected)) <= 1e-10 * L_PATCH, (name, got, expected)
        assert values[name]["phi"] == pytest.approx(-H_PATCH * field, rel=1e-8)


def test_paper_42_clamp_potential_converges_to_plane_stress():
    """4.2 (FORMULATION §12): the line clamp holds u = v = 0 and leaves the strain at the
    wall free, so the open-circuit potential in the middle of the clamped edge converges
    under refinement (the old all-coordinate clamp drove it to 0). Its limit is that of an
    independent 2D plane-stress model (tests/plane_stress.py: 9-node elements, open-circuit
    stiffness, local Gauss's law φ = h ē·ε/χ̄33), to the model difference: the plate keeps
    the in-plane dielectric terms, of relative size (h/L)²."""
    from plane_stress import clamped_patch_under_traction

    phi = []
    for n in (3, 6, 12, 24):
        problem, _, x = solve(load_scene_file("paper-4.2", [f"plate.mesh=[{n},{n}]"]))
        phi.append(problem.probe_values(x)["C"]["phi"])
    changes = np.abs(np.diff(phi))
    assert np.all(changes[1:] < 0.5 * changes[:-1]), phi  # measured: 0.081, 0.0037, 0.0008
    # the reduced constants of FORMULATION §4 from the datasheet values
    m = PVDF
    E, nu = m.young, m.poisson
    stiffness = E / (1 - nu**2) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    e = E / (1 - nu**2) * np.array([m.d31 + nu * m.d32, m.d32 + nu * m.d31, 0.0])
    chi33 = m.rel_permittivity * 8.8541878128e-12 - (m.d31 * e[0] + m.d32 * e[1])
    open_circuit = stiffness + np.outer(e, e) / chi33
    strain = clamped_patch_under_traction(open_circuit, L_PATCH, L_PATCH, 1e4, 32)
    reference = H_PATCH * e @ strain(0.0, 0.05) / chi33  # 2.1007 V
    # the finest mesh and the 2D model agree to 0.25 % (measured), far below the 3.8 %
    # of the coarse mesh's error
    assert phi[-1] == pytest.approx(reference, rel=5e-3)
    assert abs(phi[0] - reference) > 5 * abs(phi[-1] - reference)


# ----------------------------------------------------------------------------- pruning
def clamped_patch_under_traction(material, extra_loads=(), effects=None) -> dict:
    scene = {"material": material,
             "plate": {"length": L_PATCH, "width": L_PATCH, "thickness": H_PATCH,
                       "mesh": [4, 4]},
             "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
             "load": [{"kind": "edge_traction", "at": {"x": L_PATCH},
                       "traction": [2.0e4, 5.0e3, 0.0]}, *extra_loads],
             "probe": [{"name": "A", "at": {"x": L_PATCH, "y": L_PATCH},
                        "quantities": ["ux", "uy"]}]}
    if effects is not None:
        scene["effects"] = effects
    return scene


def test_elastic_scene_has_no_electric_unknowns():
    """No electric ingredient and an elastic material: the plan has no electric field."""
    elastic = {"young": PVDF.young, "poisson": PVDF.poisson}
    problem = Problem(load_scene_dict(clamped_patch_under_traction(elastic)))
    assert not problem.plan.electric
    assert "piezo" not in problem.plan.effects and "dielectric" not in problem.plan.effects
    assert problem.unknown_counts()["electrical"] == 0
    assert problem.ndpn == 9


def test_short_circuit_equals_no_electric_field():
    """Full electrodes at V = 0 (φ ≡ 0, so Ẽ ≡ 0 and H_pe = 0): the same displacements as
    the purely mechanical plate (effects = ["membrane"]), to round-off."""
    shorted = clamped_patch_under_traction(
        "pvdf", [{"kind": "voltage", "value": 0.0, "region": "all"}])
    p_short, _, x_short = solve(shorted)
    assert p_short.plan.electric
    assert p_short.unknown_counts()["electrical"] == 0  # all potentials prescribed
    p_mech, _, x_mech = solve(clamped_patch_under_traction("pvdf", effects=["membrane"]))
    assert not p_mech.plan.electric
    m_short, e_short = p_short.nodal(x_short)
    m_mech, _ = p_mech.nodal(x_mech)
    np.testing.assert_allclose(m_short, m_mech, rtol=0, atol=1e-14 * L_PATCH)
    assert np.all(e_short == 0.0)
    # and the open-circuit plate is stiffer (the electric field is really doing something)
    p_open, _, x_open = solve(clamped_patch_under_traction("pvdf"))
    u_open = p_open.probe_values(x_open)["A"]["ux"]
    u_short = p_short.probe_values(x_short)["A"]["ux"]
    assert 0 < u_open < u_short * (1 - 1e-4)


@pytest.mark.parametrize("name", ["paper-4.1", "paper-4.2"])
def test_in_plane_model_equals_full_plate_model(name):
    """The in-plane model (out-of-plane unknowns dropped) is exact for a flat plate under
    in-plane loads: the full plate model with those unknowns free gives the same result."""
    p_in, _, x_in = solve(load_scene_file(name))
    assert p_in.plan.in_plane
    full = load_scene_file(name, ['effects=["membrane","bending","piezo","dielectric"]'])
    p_full, _, x_full = solve(full)
    assert not p_full.plan.in_plane
    assert p_full.unknown_counts()["mechanical"] > p_in.unknown_counts()["mechanical"]
    m_in, e_in = p_in.nodal(x_in)
    m_full, e_full = p_full.nodal(x_full)
    u_scale = np.max(np.abs(m_in[:, :3] - p_in.mesh.reference_coordinates()[:, :3]))
    np.testing.assert_allclose(m_full, m_in, rtol=0, atol=1e-8 * u_scale)
    np.testing.assert_allclose(e_full, e_in, rtol=1e-8, atol=1e-8 * np.max(np.abs(e_in)))
    assert np.max(np.abs(m_full[:, [2, 5, 8]])) <= 1e-12 * L_PATCH


# ----------------------------------------------------------------------------- backends
def test_c_and_python_backends_agree_on_41():
    scene = load_scene_file("paper-4.1")
    p_c, _, x_c = solve(scene, backend="c")
    p_py, _, x_py = solve(scene, backend="python")
    assert p_c.backend.name == "c" and p_py.backend.name == "python"
    vc, vp = p_c.probe_values(x_c), p_py.probe_values(x_py)
    for probe in vc:
        for quantity, value in vc[probe].items():
            assert vp[probe][quantity] == pytest.approx(value, rel=1e-10), (probe, quantity)
    # whole state, each field against its own scale (the potential gradients φ_x, φ_y are
    # ~1e-3 of φ/L and are converged to the solver tolerance times |φ|, not to their size)
    m_c, e_c = p_c.nodal(x_c)
    m_py, e_py = p_py.nodal(x_py)
    np.testing.assert_allclose(m_py, m_c, rtol=0, atol=1e-10 * L_PATCH)
    np.testing.assert_allclose(e_py, e_c, rtol=0, atol=1e-10 * np.max(np.abs(e_c[:, 0])))
    # and at one and the same state the two backends' element forces and Jacobians agree
    f_c, k_c = p_c.element_arrays(x_c)
    f_py, k_py = p_py.element_arrays(x_c)
    # the membrane and piezo forces nearly cancel (σ ≈ 0 away from the clamp), so compare
    # against the size of either, E h L |ε0| (|ε0| = |d31| q/χ^T, §10.1), and the charge q L²
    q = 0.01
    f_scale = PVDF.young * H_PATCH * L_PATCH * abs(PVDF.d31) * q / PVDF.chi_T
    assert np.max(np.abs(f_py[:, :36] - f_c[:, :36])) <= 1e-12 * f_scale
    assert np.max(np.abs(f_py[:, 36:] - f_c[:, 36:])) <= 1e-12 * q * L_PATCH**2
    assert np.max(np.abs(k_py - k_c)) <= 1e-12 * np.max(np.abs(k_c))


def test_modified_newton_converges_to_the_full_newton_answer():
    """Both Newton variants stop at the same tolerance, so they agree to it (the reference
    is the full-Newton run; large rotation: the end-shear cantilever, tip ~0.67 L up)."""
    results = {}
    for newton in ("full", "modified"):
        scene = load_scene_dict({
            "name": "endshear", "material": {"young": 1.2e6, "poisson": 0.0},
            "plate": {"length": 10.0, "width": 1.0, "thickness": 0.1, "mesh": [16, 1]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "edge_force", "at": {"x": 10.0}, "force": [0.0, 0.0, 4.0]}],
            "probe": [{"name": "tip", "at": {"x": 10.0, "y": 0.5}}],
            "static": {"steps": 10, "newton": newton}})
        problem = Problem(scene)
        result = solve_static(problem)
        results[newton] = (problem.probe_values(result.steps[-1].x)["tip"], result)
    (full, full_run), (modified, modified_run) = results["full"], results["modified"]
    assert modified_run.converged and modified_run.cuts == 0
    for q in ("ux", "uz"):
        assert abs(modified[q] - full[q]) <= 1e-8 * 10.0, (q, modified[q], full[q])
    # modified Newton iterates more, each iteration mostly without a factorization
    assert modified_run.newton_iterations >= full_run.newton_iterations
