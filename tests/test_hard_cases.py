"""Hard cases stay numerically stable (issue 6, items 1–6): each a packaged ``hard-*`` scene.

Every expected value comes from a closed form or an independent route named in the test:
the exact circle of a pure end moment, the stress-free strain of a free charged plate
(FORMULATION §10.1), the elastica of an end-loaded cantilever (integrated here with
scipy), energy conservation (§8) and the joint's exact position. Each test prints what it
cost (``pytest -s``).
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from momentum import impulse_balance_error
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import piezoancf as pz
from piezoancf.errors import SolveError
from piezoancf.fem.assembly import Problem
from piezoancf.io.run import run_scene
from piezoancf.scene.materials import PVDF
from piezoancf.scene.schema import load_scene_dict, load_scene_file
from piezoancf.solvers.checks import gauss_normals, rigid_body_modes
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.static import solve_static

# the roll-up strip (hard-rollup.toml): L = 1, b = 0.1, h = 0.01, E = 1e7, nu = 0
L_STRIP, B_STRIP, E_STRIP = 1.0, 0.1, 1.0e7
EI = E_STRIP * B_STRIP * 0.01**3 / 12.0
M_TWO_TURNS = 4.0 * math.pi * EI / L_STRIP


def report(text: str) -> None:
    print(f"\n[hard case] {text}")


# ------------------------------------------------------------------ 1. roll-up
def rollup_errors(mesh: tuple[int, int], states: dict[float, np.ndarray] | None = None,
                  problems: list[Problem] | None = None
                  ) -> tuple[dict[float, float], object, float]:
    """Tip error (× L) against the exact circle R = EI/M at every full and half turn (and,
    with ``states``, the solution at each of them)."""
    problem = Problem(load_scene_file("hard-rollup", [f"plate.mesh=[{mesh[0]},{mesh[1]}]"]))
    if problems is not None:
        problems.append(problem)
    errors: dict[float, float] = {}

    def on_step(step) -> None:
        turns = 2.0 * step.factor  # M = 4 pi EI/L at factor 1: two turns
        if abs(2.0 * turns - round(2.0 * turns)) > 1e-9:
            return  # only full and half turns
        radius = EI / (step.factor * M_TWO_TURNS)
        exact = np.array([radius * math.sin(L_STRIP / radius), 0.5 * B_STRIP,
                          radius * (1.0 - math.cos(L_STRIP / radius))])
        tip = problem.probe_values(step.x)["tip"]
        got = np.array([L_STRIP + tip["ux"], 0.5 * B_STRIP + tip["uy"], tip["uz"]])
        errors[round(turns, 6)] = float(np.linalg.norm(got - exact)) / L_STRIP
        if states is not None:
            states[round(turns, 6)] = step.x.copy()

    start = time.perf_counter()
    result = solve_static(problem, on_step=on_step)
    seconds = time.perf_counter() - start
    assert result.converged and sorted(errors) == [0.5, 1.0, 1.5, 2.0]
    report(f"roll-up {mesh[0]}x{mesh[1]}: {len(result.steps)} load steps, "
           f"{result.newton_iterations} Newton iterations, {result.cuts} cuts, {seconds:.2f} s; "
           "tip error / L at 1/2, 1, 3/2, 2 turns: "
           + ", ".join(f"{errors[t]:.2e}" for t in sorted(errors)))
    return errors, result, seconds


# measured largest tip error / L (at two turns): 16×2 2.36e-3, 32×2 3.86e-3 (refining
# along x makes the non-conforming element's kinks worse, see the 16×1 test)
@pytest.mark.parametrize("mesh, bound", [((16, 2), 7e-3), ((32, 2), 1e-2)])
def test_rollup_twice_around_within_one_percent(mesh, bound):
    """§10.4: M up to 4π EI/L rolls the strip twice around; tip within 1 % of L of the exact
    circle at every full and half turn (80 load steps)."""
    errors, _, _ = rollup_errors(mesh)
    assert max(errors.values()) <= bound, errors


def rollup_circle_state(problem: Problem, moment: float) -> np.ndarray:
    """The exact solution, a circle of radius EI/M, put on the mesh's nodal coordinates."""
    radius = EI / moment
    ref = problem.mesh.reference_coordinates()
    x = problem.reference_state().reshape(problem.mesh.n_nodes, -1).copy()
    phi = ref[:, 0] / radius
    x[:, 0:3] = np.c_[radius * np.sin(phi), ref[:, 1], radius * (1.0 - np.cos(phi))]
    x[:, 3:6] = np.c_[np.cos(phi), np.zeros_like(phi), np.sin(phi)]
    x[:, 6:9] = [0.0, 1.0, 0.0]
    return x.ravel()


def rollup_potential(problem: Problem, x: np.ndarray, moment: float, turns: float) -> float:
    """Π = strain energy − M θ̄, θ̄ the mean rotation of r_x about −y along the loaded edge
    (linear between the edge nodes, as the load applies it), unwrapped to the branch
    nearest 2π·turns (the kernel's own value is wrapped to (−π, π])."""
    energies: dict[str, float] = {}
    problem.element_arrays(x, want_k=False, energies=energies)
    q, _ = problem.nodal(x)
    ref = problem.mesh.reference_coordinates()
    edge = np.flatnonzero(np.abs(ref[:, 0] - L_STRIP) < 1e-9)
    edge = edge[np.argsort(ref[edge, 1])]
    eta, weight = np.polynomial.legendre.leggauss(7)
    eta, weight = 0.5 * (eta + 1.0), 0.5 * weight
    expect = 2.0 * math.pi * turns
    theta = 0.0
    for a, b in zip(edge[:-1], edge[1:], strict=True):
        slope = (1.0 - eta)[:, None] * q[a, 3:6] + eta[:, None] * q[b, 3:6]
        angle = np.arctan2(slope[:, 2], slope[:, 0])
        angle += 2.0 * math.pi * np.round((expect - angle) / (2.0 * math.pi))
        theta += float(weight @ angle) * (ref[b, 1] - ref[a, 1]) / B_STRIP
    return energies["membrane"] + energies["bending"] - moment * theta


def test_rollup_single_element_wide_strip():
    """16×1: within 1 % up to 1.5 turns; at 2 turns the error is 1.23 % of L, above the 1 %
    issue 6 asks for. Not a solver failure: the computed state has a lower potential
    energy than the exact circle put on the same mesh (asserted below), so it is the
    discrete model's equilibrium. Measured (session 2): the error is the same for 80, 160,
    320 load steps and tolerance 1e-13, for 3×3 to 7×7 Gauss, and Newton started from the
    exact circle lands on the same state; refining along x makes it worse (32×1: 1.43 %,
    64×1: 1.45 %) and Π falls below the continuum's, which a conforming element cannot do.
    The element (FORMULATION §1, no r_xy coordinates) is non-conforming: r_x jumps across
    element boundaries x = const when r_y differs between the two edge lines, and with one
    element across the width the strip's cross-width curl (r_y,z ±0.0065 at one turn)
    buys such kinks at no bending cost (sum of kinks 0.095 rad on 16×1, 0.0098 on 16×2).
    Holding r_y = (0, 1, 0) removes them and gives 0.108 % at two turns, as 16×8 does.
    Two elements across (16×2: 0.23 %) meet 1 %; 16×1 cannot with this element."""
    states: dict[float, np.ndarray] = {}
    problems: list[Problem] = []
    errors, _, _ = rollup_errors((16, 1), states, problems)
    assert max(errors[t] for t in (0.5, 1.0, 1.5)) <= 1e-2, errors  # measured 6.3e-3
    assert errors[2.0] <= 1.3e-2, errors  # pinned so it cannot silently grow (1.24e-2)
    problem = problems[0]
    computed = rollup_potential(problem, states[2.0], M_TWO_TURNS, 2.0)
    circle = rollup_potential(problem, rollup_circle_state(problem, M_TWO_TURNS),
                              M_TWO_TURNS, 2.0)
    report(f"roll-up 16x1 at 2 turns: potential energy computed {computed:.5f} J, exact "
           f"circle on the mesh {circle:.5f} J, inextensible continuum "
           f"{-0.5 * M_TWO_TURNS**2 * L_STRIP / EI:.5f} J")
    assert computed < circle


# ------------------------------------------------------------------ 2. high charge
def min_area_stretch(problem: Problem, x: np.ndarray) -> float:
    return float(np.min(np.linalg.norm(gauss_normals(problem, x), axis=2)))


def nodal_min_stretch(problem: Problem, x: np.ndarray) -> float:
    """Smallest (r_x × r_y)·e_z over the nodes: > 0 unless the in-plane plate folded."""
    mech, _ = problem.nodal(x)
    return float(np.min(np.cross(mech[:, 3:6], mech[:, 6:9])[:, 2]))


def free_patch(q: float, steps: int = 10) -> dict:
    """4.1's patch held against in-plane rigid motion only (a pin and a roller): stress free."""
    return {"material": "pvdf",
            "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": [4, 4]},
            "bc": [{"at": {"x": 0.0, "y": 0.0}, "fix": ["ux", "uy", "uz"]},
                   {"at": {"x": 0.1, "y": 0.0}, "fix": ["uy"]}],
            "load": [{"kind": "surface_charge", "value": q}], "static": {"steps": steps},
            "output": {"plots": False},
            "probe": [{"name": "A", "at": {"x": 0.1, "y": 0.1}, "quantities": ["ux", "uy"]}]}


@pytest.mark.parametrize("q", [1.0, 2.0])
def test_very_high_charge_free_plate_matches_green_lagrange_closed_form(q):
    """§10.1 at large q: ε_xx = d31 Ẽ_z exactly (Ẽ_z = −q/χ^T), so the free corner moves by
    u_x = L (sqrt(1 + 2 ε_xx) − 1): stretch 0.75 at q = 1, 0.37 at q = 2."""
    problem = Problem(load_scene_dict(free_patch(q)))
    result = solve_static(problem)
    x = result.steps[-1].x
    ez = -q / PVDF.chi_T
    a = problem.probe_values(x)["A"]
    # the state is affine, so exact on any mesh: measured ≤ 8.5e-12 (Newton's last step)
    assert a["ux"] == pytest.approx(0.1 * (math.sqrt(1 + 2 * PVDF.d31 * ez) - 1), rel=1e-10)
    assert a["uy"] == pytest.approx(0.1 * (math.sqrt(1 + 2 * PVDF.d32 * ez) - 1), rel=1e-10)
    report(f"free patch q = {q}: stretch {math.sqrt(1 + 2 * PVDF.d31 * ez):.3f}, "
           f"{result.newton_iterations} Newton iterations, {result.cuts} cuts")


@pytest.mark.parametrize("q", [1.0, 2.0])
def test_paper_41_at_very_high_charge_converges_unfolded(q, tmp_path):
    """4.1 (corner clamp) at q = 1 and 2 C/m² (hard-high-charge is q = 2): converges, no
    NaN, and, as the corner clamp holds position and orientation only (§12), the plate is
    the free plate of §10.1: every Gauss point's and node's area stretch is the closed form
    sqrt((1 + 2 d31 Ẽ_z)(1 + 2 d32 Ẽ_z)) (0.73 at q = 1, 0.34 at q = 2), unfolded."""
    scene = load_scene_file("hard-high-charge", [f"load.0.value={q}"])
    summary = run_scene(scene, tmp_path / "run")
    assert summary["solver"]["converged"]
    x = pz.Result.load(tmp_path / "run").state
    problem = Problem(scene)
    assert np.all(np.isfinite(x))
    ez = -q / PVDF.chi_T
    exact = math.sqrt((1 + 2 * PVDF.d31 * ez) * (1 + 2 * PVDF.d32 * ez))
    stretch = np.linalg.norm(gauss_normals(problem, x), axis=2)
    # measured ≤ 8e-15 off at every Gauss point and node (Newton converged to round-off)
    np.testing.assert_allclose(stretch, exact, rtol=1e-11)
    assert nodal_min_stretch(problem, x) == pytest.approx(exact, rel=1e-11)
    report(f"4.1 q = {q}: {summary['solver']['newton_iterations']} Newton iterations, "
           f"min area stretch {min_area_stretch(problem, x):.3f}")


Q_INVERSION = PVDF.chi_T / (2.0 * PVDF.d31)  # ε_xx = −1/2: stretch 0 (2.31 C/m²)


@pytest.mark.parametrize("scene_of", ["free", "clamped"])
@pytest.mark.parametrize("factor", [1.04, 1.3])
def test_beyond_material_inversion_stops_with_element_and_load(scene_of, factor, tmp_path):
    """Past q = χ^T/(2 d31) no stretched state exists; without a check Newton converges to a
    collapsed plate (area stretch 1e-16, measured). The run must stop with a SolveError that
    names the element and the load level — or end in an unfolded state — and never leave a
    NaN or a folded plate as a result."""
    q = factor * Q_INVERSION
    scene = (load_scene_dict(free_patch(q)) if scene_of == "free"
             else load_scene_file("hard-high-charge", [f"load.0.value={q}"]))
    out = tmp_path / "run"
    problem = Problem(scene)
    try:
        run_scene(scene, out)
    except SolveError as exc:
        text = str(exc)
        assert "element " in text and "load factor" in text and "surface_charge value" in text
        assert "inverted" in text or "collapsed" in text
        summary = json.loads((out / "summary.json").read_text())
        assert summary["solver"]["converged"] is False and summary["solver"]["message"] == text
        # the finished steps may be kept as results, marked as a run that did not converge
        assert not (out / "results.h5").exists() or \
            pz.Result.load(out).stats["converged"] is False
        report(f"{scene_of} q = {q:.3f} (inversion at {Q_INVERSION:.3f}): {text}")
    else:  # pragma: no cover - the physics says this cannot happen; keep the check honest
        x = pz.Result.load(out).state
        assert min_area_stretch(problem, x) > 1e-3 and nodal_min_stretch(problem, x) > 0
    for path in (out / "steps").glob("step_*.npz"):  # every finished step is sound
        x = np.load(path)["x"]
        assert np.all(np.isfinite(x)) and min_area_stretch(problem, x) > 1e-3


# ------------------------------------------------------------------ 3. thin plates
def elastica_tip(alpha: float = 1.0) -> tuple[float, float]:
    """End-loaded cantilever (Bisshopp–Drucker): θ'' = −α cos θ, θ(0) = 0, θ'(1) = 0."""
    def shoot(k0: float):
        return solve_ivp(lambda s, y: [y[1], -alpha * math.cos(y[0]), math.cos(y[0]),
                                       math.sin(y[0])], (0.0, 1.0), [0.0, k0, 0.0, 0.0],
                         rtol=1e-12, atol=1e-12)
    sol = shoot(brentq(lambda k: shoot(k).y[1, -1], 0.1, 1.0))
    return float(sol.y[2, -1]), float(sol.y[3, -1])


#: load-step halvings allowed; 1e-4 needs 17-18 with static.RESIDUAL_GROWTH_LIMIT = 1e3 (the
#: first Newton step of a thin plate raises the residual ~2.7e4×; none with a limit of 1e8)
THIN_MAX_CUTS = {1e-2: 0, 1e-3: 0, 1e-4: 0}
#: tip error / L against the elastica, measured 3.7e-5, 8.0e-4, 1.07e-3: at a fixed mesh the
#: error grows with L/h (likely membrane locking; not a solver tolerance, Newton converges)
THIN_TIP_ERROR = {1e-2: 1.1e-4, 1e-3: 2.4e-3, 1e-4: 3.2e-3}


def test_very_thin_plates_converge_at_every_load_step():
    """h/L = 1e-2, 1e-3, 1e-4 with P L²/EI = 1 (force ∝ h³): the same elastica tip
    (0.9436, 0.3017)·L; Newton converges at every load step; the condition number of the
    scaled Newton matrix grows like (L/h)² (membrane/bending stiffness 12 (L/h)²)."""
    tip_x, tip_z = elastica_tip()
    conds, lines = {}, []
    for h in (1e-2, 1e-3, 1e-4):
        force = E_STRIP * B_STRIP * h**3 / 12.0 / L_STRIP**2
        # h = 1e-4 is the packaged scene as it ships: its own force must be P L²/EI = 1
        overrides = [] if h == 1e-4 else [f"plate.thickness={h}", f"load.0.force=[0,0,{force!r}]"]
        problem = Problem(load_scene_file("hard-thin-plate", overrides))
        assert problem.scene.plate.thickness == h
        assert problem.scene.loads[0].force[2] == pytest.approx(force, rel=1e-12)
        start = time.perf_counter()
        result = solve_static(problem)
        seconds = time.perf_counter() - start
        assert result.converged and result.cuts <= THIN_MAX_CUTS[h], (h, result.cuts)
        its = [s.iterations for s in result.steps]
        # (≤ static.max_iterations = 30 holds for any converged step; the real bound:)
        assert max(its) <= 12, (h, its)  # measured at most 6, 8, 9 for h/L = 1e-2, 1e-3, 1e-4
        x = result.steps[-1].x
        tip = problem.probe_values(x)["tip"]
        err = math.hypot(L_STRIP + tip["ux"] - tip_x * L_STRIP, tip["uz"] - tip_z * L_STRIP)
        assert err <= THIN_TIP_ERROR[h] * L_STRIP, (h, err)
        _, jac = problem.residual_and_jacobian(x, result.steps[-1].lam, problem.load_scales(1.0))
        k = jac.toarray()
        d = 1.0 / np.sqrt(np.abs(np.diag(k)))
        conds[h] = (np.linalg.cond(k), np.linalg.cond(d[:, None] * k * d[None, :]))
        lines.append(f"h/L = {h:g}: {len(result.steps)} load steps, {result.cuts} cuts, "
                     f"iterations per step {min(its)}..{max(its)} (total "
                     f"{result.newton_iterations}), {seconds:.2f} s, tip error {err:.1e} L, "
                     f"cond {conds[h][0]:.1e} (scaled {conds[h][1]:.1e})")
    report("thin plates:\n  " + "\n  ".join(lines))
    ratio = conds[1e-4][1] / conds[1e-2][1]
    assert 9.5e3 <= ratio <= 1.05e4, ratio  # (1e-2/1e-4)^2 = 1e4; measured 1.0104e4


# ------------------------------------------------------------------ 4-5. pendulums
def pendulum_run(name: str, overrides: list[str]):
    problem = Problem(load_scene_file(name, overrides))
    start = time.perf_counter()
    result = solve_dynamic(problem, progress=False)
    seconds = time.perf_counter() - start
    m = problem.material.density * problem.scene.plate.thickness * problem.mesh.length \
        * problem.mesh.width
    mgl = m * 9.81 * max(problem.mesh.length, problem.mesh.width)  # §8's scale: m g L
    total = np.array(result.energy["total"])
    growth = float(np.max(total - np.minimum.accumulate(total))) / mgl  # any rise, any time
    drift = max(float(np.max(np.abs(x[problem.joint_dofs] - problem.joint_targets)))
                for x in result.x)
    finite = all(np.all(np.isfinite(x)) for x in result.x)
    return problem, result, seconds, growth, drift, finite, mgl


# largest energy rise / m g L, measured 1.15e-5 (cloth) and 1.30e-4 (PVDF), the same to
# 1e-12 with the superlu and banded solvers (ρ∞ = 0.9 dissipates; the rise is the
# nonlinear iteration's, at the fastest swing); the joint's impulse against the plate's
# momentum, measured 2.7e-7 (cloth) and 9.8e-5 (PVDF) of max |P|
@pytest.mark.parametrize("name, overrides, growth_max, impulse_max, why", [
    ("hard-cloth-pendulum", ["plate.mesh=[4,4]"], 3.5e-5, 8e-7,
     "full 0.3 s at dt = 1e-3 on a 4x4 mesh (6x6 is the packaged scene; 4x4 keeps the "
     "cloth-like drape, 0.4 s)"),
    ("hard-pvdf-pendulum", ["plate.mesh=[3,3]", "dynamic.t_end=1.0", "dynamic.dt=2e-3",
                            "dynamic.output_every=1"], 4e-4, 3e-4,
     "the first second (the fall and the first swing back, where kinetic energy peaks) "
     "on a 3x3 mesh at dt = 2e-3; the packaged 10 s, 6x6, dt = 1e-3 run takes ~10 min"),
])
def test_pendulum_no_blow_up_energy_drift(name, overrides, growth_max, impulse_max, why):
    """§8, §11: no blow-up, total energy never rises by more than ``growth_max`` m g L at
    any time (ρ∞ = 0.9 only removes energy), joint position error at round-off, and the
    multipliers are the joint's force: the momentum balance of the whole plate,
    P(t) − P(0) = m g t − ∫ λ dt (P = m v_cm from the velocity field, ∫ by the trapezoidal
    rule: O(h²) off the α-method's own quadrature), within ``impulse_max`` of max |P|. (λ_n
    itself against m a_cm from differences: test_dynamic, ρ∞ = 1; here the PVDF plate's
    unresolved membrane modes make λ_n ring, 26 % of max |λ| at dt = 2e-3, measured.)"""
    problem, result, seconds, growth, drift, finite, mgl = pendulum_run(name, overrides)
    report(f"{name} ({why}): {result.steps} steps, {result.newton_iterations} Newton "
           f"iterations (max {result.max_iterations}/step), {result.cuts} cuts, {seconds:.2f} s;"
           f" largest energy rise {growth:.1e} m g L, joint drift {drift:.1e} m, "
           f"peak kinetic {max(result.energy['kinetic']):.3g} J")
    assert result.converged and finite
    assert growth <= growth_max
    # Φ is linear in q: Newton holds it to round-off (measured ≤ 3e-28 m, the joint is at 0)
    assert drift <= 1e-14
    assert max(result.energy["kinetic"]) > 0.5 * mgl  # it did swing (measured 0.63, 0.71)
    error, p_max = impulse_balance_error(problem, result.t, result.v, result.lam,
                                         [0.0, 0.0, -9.81])
    assert error <= impulse_max * p_max, f"impulse balance off by {error / p_max:.2e} of |P|"


def test_pendulum_tiny_and_large_steps():
    """dt from 1e-7 to 1e-2, a few steps each: the scaled Newton matrix stays regular
    (Bottasso et al.), no NaN, the joint holds, and at small t the fall is the consistent
    start's uniform acceleration: u_z(3 dt) ∝ dt² across the tiny steps."""
    lines, uz = [], {}
    for dt in (1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2):
        n = 3 if dt < 1e-2 else 5
        problem, result, seconds, growth, drift, finite, _ = pendulum_run(
            "hard-pvdf-pendulum", ["plate.mesh=[3,3]", f"dynamic.dt={dt!r}",
                                   f"dynamic.t_end={n * dt!r}", "dynamic.output_every=1"])
        assert result.converged and result.steps == n and finite, dt
        # measured: no rise at all (0.0) and drift ≤ 5e-30 m at every dt
        assert drift <= 1e-14 and growth <= 1e-12, (dt, drift, growth)
        uz[dt] = result.probes[-1]["C"]["uz"]
        lines.append(f"dt = {dt:g}: {result.newton_iterations} Newton iterations, "
                     f"{result.cuts} cuts, {seconds:.2f} s, u_z(C) = {uz[dt]:.3e} m")
    report("pendulum time steps:\n  " + "\n  ".join(lines))
    # the departure from ∝ dt² is the O(t²) of the fall: measured 1.9e-8, 1.9e-6, 1.7e-4,
    # bounded by 5e-4 (big/1e-4)²
    for small, big in ((1e-7, 1e-6), (1e-6, 1e-5), (1e-5, 1e-4)):
        assert uz[big] / uz[small] == pytest.approx(100.0, rel=5e-4 * (big / 1e-4) ** 2), \
            (small, big)
    assert uz[1e-7] < 0.0


# ------------------------------------------------------------------ 6. not held
def test_plate_not_held_is_a_clear_rigid_body_error(tmp_path):
    """hard-free-plate (no bc, static): SolveError naming rigid-body motion (the in-plane
    model leaves translations x, y and the rotation about z), summary says so, no fields."""
    scene = load_scene_file("hard-free-plate")
    start = time.perf_counter()
    with pytest.raises(SolveError) as info:
        run_scene(scene, tmp_path / "free")
    text = str(info.value)
    report(f"free plate ({time.perf_counter() - start:.2f} s): {text}")
    assert "rigid-body motion" in text
    assert "translation along x, translation along y, rotation about z" in text
    summary = json.loads((tmp_path / "free" / "summary.json").read_text())
    assert summary["solver"]["converged"] is False and "rigid-body motion" in \
        summary["solver"]["message"]
    assert not (tmp_path / "free" / "results.h5").exists()  # no step finished


@pytest.mark.parametrize("bcs, joints, expected", [
    ([], [], ["translation along x", "translation along y", "translation along z",
              "rotation about x", "rotation about y", "rotation about z"]),
    ([{"at": {"x": 0.5, "y": 0.1}, "fix": "pin"}], [], ["3 rotations about a held point"]),
    ([{"at": {"x": 0.5, "y": 0.1}, "fix": "pin"}, {"at": {"x": 1.0, "y": 0.1}, "fix": "pin"}],
     [], ["1 rotation about a held point"]),
    ([], [{"kind": "spherical", "at": {"x": 0.0, "y": 0.0}}],
     ["rotation about x", "rotation about y", "rotation about z"]),
    ([{"at": {"x": 0.0}, "fix": "clamp"}], [], []),
    ([{"at": {"x": 0.0}, "fix": "pin"}], [], ["rotation about y"]),  # a hinge along x = 0
])
def test_rigid_body_modes_named(bcs, joints, expected):
    """The unheld motions of a 3-D plate (bending on): combinations (rotation about a pinned
    point) are found, and a clamped edge holds everything."""
    scene = load_scene_dict({
        "material": {"young": 1e7, "poisson": 0.3},
        "plate": {"length": 1.0, "width": 0.1, "thickness": 0.01, "mesh": [4, 1]},
        "bc": bcs, "joint": joints,
        "load": [{"kind": "edge_force", "at": {"x": 1.0}, "force": [0.0, 0.0, 1e-3]}]})
    assert rigid_body_modes(Problem(scene)) == expected
