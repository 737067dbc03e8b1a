"""The in-plane model checks itself for out-of-plane stability (issue 13).

Dropping bending (and the out-of-plane unknowns) is exact only while the planar state is
stable. The expected thresholds below come from beam theory, not from the code: a strip
clamped at x = 0 under a compressive dead load P on its free edge x = L buckles at the Euler
load P_cr = π² E I / (4 L²), I = b h³ / 12 (ν = 0: the beam and the plate modulus agree;
with ν > 0 the strip lies between the beam, E, and the cylindrical-plate, E/(1 − ν²), value).
Held at both ends and actuated by a voltage, it buckles at 4 π² E I / L² of piezo stress.
Past buckling the plate model (bending on, a tiny imperfection) follows the elastica. With
the check disabled the failing cases pass (seen); with it always alarming, the passing ones
fail; with the piezo stress left out of the block, the voltage case and paper-4.1 fail.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import ellipk

import piezoancf as pz
from piezoancf.cli import EXIT_SOLVE_FAILED, main
from piezoancf.fem.assembly import OUT_OF_PLANE, Problem
from piezoancf.scene.materials import PVDF
from piezoancf.scene.schema import load_scene_dict
from piezoancf.solvers.checks import OutOfPlaneStability
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.static import solve_static

YOUNG, DENSITY = 1.0e7, 1000.0
LENGTH, WIDTH, THICK = 1.0, 0.1, 0.01
MESH = (16, 1)
INERTIA = WIDTH * THICK**3 / 12.0
# every mechanical coordinate at x = 0 (a definite clamp, whatever the "clamp" preset holds)
CLAMP_ALL = ["ux", "uy", "uz", "rx_x", "rx_y", "rx_z", "ry_x", "ry_y", "ry_z"]


def euler_traction(young: float) -> float:
    """Edge traction (Pa) of the Euler load π² E I / (4 L²) on the edge's area b h."""
    return math.pi**2 * young * INERTIA / (4.0 * LENGTH**2) / (WIDTH * THICK)


def strip(traction: tuple[float, float, float], material=None, steps: int = 1, **extra) -> dict:
    scene = {"material": material or {"young": YOUNG, "poisson": 0.0, "density": DENSITY},
             "plate": {"length": LENGTH, "width": WIDTH, "thickness": THICK, "mesh": list(MESH)},
             "bc": [{"at": {"x": 0.0}, "fix": CLAMP_ALL}],
             "load": [{"kind": "edge_traction", "at": {"x": LENGTH}, "traction": list(traction)}],
             "static": {"steps": steps},
             "probe": [{"name": "tip", "at": {"x": LENGTH, "y": WIDTH / 2},
                        "quantities": ["ux", "uz"]}]}
    scene.update(extra)
    return scene


def solve(scene: dict):
    problem = Problem(load_scene_dict(scene))
    finished = []
    result = solve_static(problem, on_step=finished.append)
    return problem, result, finished


# ----------------------------------------------------------------------------- statics
@pytest.mark.parametrize("factor", [0.98, 1.02])
def test_elastic_strip_fails_cleanly_just_above_the_euler_load(factor):
    """0.98 P_cr passes; 1.02 P_cr stops at the load step past P_cr (4 steps: 0.255, 0.51,
    0.765, 1.02 P_cr) with a SolveError naming it, the three stable steps finished."""
    scene = strip((-factor * euler_traction(YOUNG), 0.0, 0.0), steps=4)
    assert Problem(load_scene_dict(scene)).plan.in_plane
    if factor < 1.0:
        _, result, finished = solve(scene)
        assert result.converged and len(finished) == 4
        return
    finished = []
    with pytest.raises(pz.SolveError) as err:
        solve_static(Problem(load_scene_dict(scene)), on_step=finished.append)
    text = str(err.value)
    assert err.value.step.startswith("load step 4 ") and "buckl" in text
    assert "bending" in text and "imperfection" in text  # the fix is suggested
    assert [s.factor for s in finished] == pytest.approx([0.25, 0.5, 0.75])


def test_pvdf_strip_threshold_lies_between_beam_and_plate_euler_loads():
    """PVDF (ν = 0.29, open circuit: piezo + dielectric on): the narrow strip buckles between
    the beam (E) and the cylindrical-plate (E/(1 − ν²)) Euler load. The in-plane stress of
    the edge load is statically determinate (−P/b), so the piezo stiffening cannot move it."""
    beam = euler_traction(PVDF.young)
    plate = euler_traction(PVDF.young / (1.0 - PVDF.poisson**2))
    problem, result, _ = solve(strip((-0.98 * beam, 0.0, 0.0), material="pvdf"))
    assert result.converged and {"piezo", "dielectric"} <= set(problem.plan.effects)
    with pytest.raises(pz.SolveError, match="buckl"):
        solve(strip((-1.02 * plate, 0.0, 0.0), material="pvdf"))


def test_piezo_actuated_strip_held_at_both_ends_buckles_at_the_euler_voltage():
    """A strip held at x = 0 and x = L, full electrodes at voltage V (ν = 0, PVDF's d31):
    the free strain d31 V / h is held, so N = −E h d31 V / h (all of it from the piezo
    stress: the membrane strain stays zero), and the clamped–clamped Euler load
    4 π² E I / L² is reached at |V| = π² h³ / (3 L² d31). One sign of V stretches, the
    other compresses: at ±0.98 V_cr both pass, at ±1.02 V_cr exactly one buckles."""
    material = {"young": PVDF.young, "poisson": 0.0, "d31": PVDF.d31, "d32": PVDF.d32,
                "rel_permittivity": PVDF.rel_permittivity}
    v_cr = math.pi**2 * THICK**3 / (3.0 * LENGTH**2 * PVDF.d31)

    def buckles(voltage: float) -> bool:
        scene = strip((0.0, 0.0, 0.0), material=material,
                      bc=[{"at": {"x": x}, "fix": CLAMP_ALL} for x in (0.0, LENGTH)],
                      load=[{"kind": "voltage", "value": voltage, "region": "all"}],
                      probe=[])
        try:
            solve(scene)
        except pz.SolveError as err:
            assert "buckl" in str(err)
            return True
        return False

    assert not buckles(0.98 * v_cr) and not buckles(-0.98 * v_cr)
    assert buckles(1.02 * v_cr) != buckles(-1.02 * v_cr)


def test_with_bending_and_an_imperfection_the_strip_really_buckles():
    """The plate model on the same strip (bending on, a tiny out-of-plane edge load ε P):
    below P_cr the tip deflection is the beam-column's, w / w_lin = 3 (tan u − u) / u³ with
    u = (π/2) sqrt(P/P_cr) and w_lin = ε P L³ / (3 E I); at 1.25 P_cr it is thousands of
    times w_lin, on the elastica: w / L = 2 k / (L sqrt(P/EI)), P / P_cr = (2 K(k²) / π)²."""
    eps = 1e-4
    w_lin = eps * euler_traction(YOUNG) * THICK * WIDTH * LENGTH**3 / (3.0 * YOUNG * INERTIA)
    effects = ["membrane", "bending"]
    for ratio, steps in ((0.5, 1), (1.25, 5)):
        sigma = ratio * euler_traction(YOUNG)
        scene = strip((-sigma, 0.0, eps * euler_traction(YOUNG)), steps=steps, effects=effects)
        problem, result, _ = solve(scene)
        assert not problem.plan.in_plane
        w = problem.probe_values(result.steps[-1].x)["tip"]["uz"]
        u = 0.5 * math.pi * math.sqrt(ratio)
        if ratio < 1.0:
            assert w / w_lin == pytest.approx(3.0 * (math.tan(u) - u) / u**3, rel=0.02)
            continue
        k = brentq(lambda k, r=ratio: (2.0 * ellipk(k * k) / math.pi) ** 2 - r, 1e-6, 0.999)
        assert w > 1e3 * w_lin
        assert w / LENGTH == pytest.approx(2.0 * k / u, rel=0.02)  # L sqrt(P/EI) = u


def test_failed_run_keeps_the_stable_steps_on_disk_and_exits_3(tmp_path: Path, capsys):
    sigma = 1.25 * euler_traction(YOUNG)
    scene = tmp_path / "buckle.toml"
    scene.write_text(f"""
name = "buckle"
analysis = "static"
material = {{ young = {YOUNG}, poisson = 0.0 }}

[plate]
length = {LENGTH}
width = {WIDTH}
thickness = {THICK}
mesh = [{MESH[0]}, {MESH[1]}]

[[bc]]
at = {{ x = 0.0 }}
fix = {json.dumps(CLAMP_ALL)}

[[load]]
kind = "edge_traction"
at = {{ x = {LENGTH} }}
traction = [{-sigma}, 0.0, 0.0]

[static]
steps = 2

[output]
plots = false
""")
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out)]) == EXIT_SOLVE_FAILED
    assert "load step 2" in capsys.readouterr().err  # 0.625 P_cr stable, 1.25 P_cr not
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"]["converged"] is False and summary["solver"]["load_steps"] == 1
    assert "buckl" in summary["solver"]["message"]
    assert len(list((out / "steps").glob("step_*.npz"))) == 1
    kept = pz.Result.load(out)  # the stable step, as a result marked not converged
    assert kept.n_steps == 1 and list(kept.load_factors) == [0.5]
    assert kept.stats["converged"] is False


@pytest.mark.parametrize("name", ["paper-4.1", "paper-4.2"])
def test_no_false_alarm_on_the_packaged_in_plane_scenes(name):
    problem = Problem(pz.load_scene(name).to_scene())
    assert problem.plan.in_plane
    result = solve_static(problem)  # raises if the check fires
    assert result.converged
    assert OutOfPlaneStability(problem).stable(result.steps[-1].x)


def test_out_of_plane_block_decouples_at_the_planar_state():
    """What makes the out-of-plane block alone decide: at the planar state of paper-4.1
    (charge driven, electric unknowns on) the full coupled kernel's Hessian has no entry
    between an out-of-plane coordinate and an in-plane or electric unknown."""
    problem = Problem(pz.load_scene("paper-4.1").to_scene())
    x = solve_static(problem).steps[-1].x
    k = problem.backend["coupled"].element(problem.rule.tab, problem.rule.wq,
                                           problem.params["coupled"], x[problem.mech_dofs],
                                           x[problem.elec_dofs], False, True)[2]
    z = (9 * np.arange(4)[:, None] + np.array(OUT_OF_PLANE)).ravel()
    other = np.setdiff1d(np.arange(48), z)
    coupling = np.abs(k[:, z][:, :, other]).max()
    assert coupling <= 1e-12 * np.abs(k).max()
    assert np.abs(k[:, z][:, :, z]).max() > 1e-6 * np.abs(k).max()  # the block itself is not


def test_explain_states_the_check(capsys):
    assert main(["explain", "paper-4.2"]) == 0
    assert "checked for out-of-plane stability after every solve" in capsys.readouterr().out


# ----------------------------------------------------------------------------- dynamics
@pytest.mark.parametrize("ratio", [0.4, 0.6, 1.25])
def test_dynamic_sudden_compression_is_checked_as_the_stress_wave_runs(ratio):
    """A compressive edge load applied suddenly at t = 0 (a dead load): the stress wave
    (c = sqrt(E/ρ)) compresses the strip behind its front to the static level, reaches the
    clamp at t = L/c and comes back doubled, so the compression peaks at twice the static
    level by t = 2 L/c. At 0.4 P_cr (peak 0.8 P_cr) every output step is stable. At 0.6 P_cr
    the strip is stable until the reflection (t > L/c), unstable by 2 L/c (1.2 P_cr). At
    1.25 P_cr it is unstable by t = L/c (the whole strip at 1.25 P_cr)."""
    wave = LENGTH / math.sqrt(YOUNG / DENSITY)  # L / c = 0.01 s
    scene = load_scene_dict(strip((-ratio * euler_traction(YOUNG), 0.0, 0.0),
                                  analysis="dynamic",
                                  dynamic={"t_end": 4 * wave, "dt": wave / 20, "rho_inf": 0.8}))
    problem = Problem(scene)
    assert problem.plan.in_plane
    if ratio < 0.5:
        assert solve_dynamic(problem, progress=False).converged
        return
    with pytest.raises(pz.SolveError, match="buckl") as err:
        solve_dynamic(problem, progress=False)
    t_fail = float(err.value.step.split("t = ")[1].split(" s")[0])
    earliest, latest = (wave, 2.0 * wave) if ratio < 1.0 else (0.0, wave)
    assert earliest < t_fail <= latest * (1.0 + 1e-9)
