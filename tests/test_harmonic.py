"""Harmonic response (FORMULATION §16) against the static solver, beam theory and a dense
complex solve; each test says where its expected value comes from."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from piezoancf.errors import SceneError, SolveError
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_dict, scene_to_dict
from piezoancf.solvers.harmonic import excitation, solve_harmonic
from piezoancf.solvers.linearised import linearise
from piezoancf.solvers.static import solve_static

E, RHO, L, B, H = 2e9, 1780.0, 0.1, 0.01, 1e-3  # a PVDF-like strip, ν = 0: a beam exactly


def strip(analysis: str, mesh=(8, 2), force=1e-6, **extra) -> dict:
    """A cantilever strip (clamped at x = 0) with a dead force along z on its free edge and
    a probe there. With ν = 0 the plate's deflection does not vary across the strip, so it
    is the Euler–Bernoulli beam's."""
    scene = {"name": "strip", "analysis": analysis,
             "material": {"young": E, "poisson": 0.0, "density": RHO},
             "plate": {"length": L, "width": B, "thickness": H, "mesh": list(mesh)},
             "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
             "load": [{"kind": "edge_force", "at": {"x": L}, "force": [0.0, 0.0, force]}],
             "probe": [{"name": "tip", "at": {"x": L, "y": B / 2}, "quantities": ["uz"]}]}
    scene.update(extra)
    return scene


def static_probe(scene: dict) -> dict[str, dict[str, float]]:
    problem = Problem(load_scene_dict(scene))
    result = solve_static(problem)
    return problem.probe_values(result.steps[-1].x)


def test_far_below_resonance_is_the_static_response():
    """At 1 mHz (first mode near 17 Hz: (f/f1)² ≈ 3e-9) the response to a small force is
    the static solver's deflection under the same force (independent route: Newton on the
    nonlinear equilibrium; 1 µN keeps the deflection in its linear range), in phase."""
    harmonic = solve_harmonic(Problem(load_scene_dict(
        strip("harmonic", harmonic={"frequencies": [1e-3]}))))
    static = static_probe(strip("static"))["tip"]["uz"]
    uz = harmonic.probes["tip"]["uz"][0]
    assert uz.real == pytest.approx(static, rel=1e-6)
    assert abs(uz.imag) < 1e-6 * abs(static)


def test_voltage_amplitude_enters_as_prescribed_potential():
    """A voltage load's amplitude prescribes the electrode potentials; its right-hand side is
    −K_free,prescribed X_p. Independent route: the static solver, which holds the same
    potentials in Newton (1 V, in-plane model; the free strain d31 V/h is 2.3e-8)."""
    scene = {"name": "patch", "material": "pvdf",
             "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": [3, 3]},
             "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
             "load": [{"kind": "voltage", "value": 1.0, "region": {"x": [0.05, 0.1]}}],
             "probe": [{"name": "A", "at": {"x": 0.1, "y": 0.1}, "quantities": ["ux", "uy"]}],
             "effects": ["membrane", "piezo", "dielectric", "inertia"]}
    harmonic = solve_harmonic(Problem(load_scene_dict(
        {**scene, "analysis": "harmonic", "harmonic": {"frequencies": [1e-3]}})))
    static = static_probe({**scene, "effects": ["membrane", "piezo", "dielectric"]})["A"]
    for q in ("ux", "uy"):
        assert harmonic.probes["A"][q][0].real == pytest.approx(static[q], rel=1e-6)


def test_resonance_peak_with_rayleigh_damping():
    """At the beam's first natural frequency f1 = 1.8751² / (2π L²) √(EI/ρA), with
    stiffness-proportional damping β = 2ζ/ω1 (ζ1 = 1 %), the tip amplitude over the static
    deflection is 0.9707/(2ζ): the first mode's share of a cantilever's static tip
    deflection under a tip force is 3 · 4 / 1.8751⁴ = 0.9707 (Euler–Bernoulli modes), and
    the higher modes, in phase with the force, add 3 % in quadrature (1e-6 of it)."""
    zeta = 0.01
    area, inertia = B * H, B * H**3 / 12
    omega1 = 1.8751**2 / L**2 * math.sqrt(E * inertia / (RHO * area))
    scene = strip("harmonic", harmonic={"frequencies": [omega1 / (2 * math.pi)]},
                  damping={"beta": 2 * zeta / omega1})
    peak = abs(solve_harmonic(Problem(load_scene_dict(scene))).probes["tip"]["uz"][0])
    static = 1e-6 * L**3 / (3 * E * inertia)  # F L³ / 3EI
    assert static_probe(strip("static"))["tip"]["uz"] == pytest.approx(static, rel=1e-3)
    share = 3 * 4 / 1.8751**4
    assert peak * 2 * zeta / static == pytest.approx(share, rel=1e-3)


def test_against_dense_complex_solve():
    """(−ω²M + iωC + K) X = F on a 2×2 mesh by numpy's dense complex solve, C = α M + β K0
    with K0 the mechanical block written out here; below, near and above the first mode."""
    scene = strip("harmonic", mesh=(2, 2),
                  harmonic={"frequencies": [5.0, 17.0, 60.0]}, damping={"alpha": 2.0,
                                                                        "beta": 1e-4})
    problem = Problem(load_scene_dict(scene))
    result = solve_harmonic(problem)
    lin = linearise(problem, "reference")
    k, m = lin.stiffness.toarray(), lin.mass.toarray()
    mech = ~lin.electric
    k0 = np.where(np.outer(mech, mech), k, 0.0)
    c = 2.0 * m + 1e-4 * k0
    f, _ = excitation(problem, lin, (0,))
    for i, freq in enumerate(result.frequencies):
        w = 2 * np.pi * freq
        x = np.linalg.solve(-w**2 * m + 1j * w * c + k, f)
        np.testing.assert_allclose(result.response[i], lin.full(x), rtol=1e-8,
                                   atol=1e-8 * np.abs(x).max())


def test_about_static_and_run(tmp_path):
    """About a tensioned state (excite names the driving load, the other one makes the
    state): the response is still the static one far below resonance, and the tension
    (which raises the frequencies) lowers the low-frequency deflection: f² ∝ stiffness. A
    run writes summary.json frequency_response, frequency_response.npz and bode.png."""
    from piezoancf.io.run import run_scene

    scene = strip("harmonic", harmonic={"frequencies": [1e-3, 10.0], "about": "static",
                                        "excite": [0]})
    scene["load"].append({"kind": "edge_force", "at": {"x": L}, "force": [2.0, 0.0, 0.0]})
    summary = run_scene(load_scene_dict(scene), tmp_path)
    response = json.loads((tmp_path / "summary.json").read_text())["frequency_response"]
    assert response == summary["frequency_response"]
    assert response["f"] == [1e-3, 10.0]
    tensioned = response["probes"]["tip"]["uz"]["abs"][0]
    both = strip("static")
    both["load"].append(scene["load"][1])
    tension_only = {**both, "load": [scene["load"][1]]}
    expected = static_probe(both)["tip"]["uz"] - static_probe(tension_only)["tip"]["uz"]
    assert tensioned == pytest.approx(expected, rel=1e-4)
    assert tensioned < 0.9 * 1e-6 * L**3 / (3 * E * B * H**3 / 12)
    for name in ("frequency_response.npz", "bode.png", "results.h5"):
        assert (tmp_path / name).exists(), name


def test_harmonic_scene_keys():
    """Frequencies as a range; round trip; one SceneError per bad input."""
    scene = load_scene_dict(strip("harmonic", harmonic={
        "frequencies": {"start": 10.0, "stop": 20.0, "count": 5}}, damping={"beta": 1e-5}))
    assert scene.harmonic.frequencies == (10.0, 12.5, 15.0, 17.5, 20.0)
    assert load_scene_dict(scene_to_dict(scene)) == scene
    bad = [({"harmonic": {"frequencies": []}}, "harmonic.frequencies"),
           ({"harmonic": {"frequencies": [-1.0]}}, "harmonic.frequencies"),
           ({"harmonic": {"frequencies": {"start": 5.0, "stop": 1.0, "count": 3}}},
            "harmonic.frequencies.stop"),
           ({"harmonic": {"frequencies": [1.0], "excite": [3]}}, "harmonic.excite"),
           ({"harmonic": {"frequencies": [1.0], "about": "static"}}, "harmonic.excite"),
           ({"harmonic": {"frequencies": [1.0]}, "damping": {"beta": -1.0}}, "damping.beta"),
           ({}, "harmonic")]
    for extra, key in bad:
        data = {**strip("harmonic"), **extra}
        with pytest.raises(SceneError) as info:
            load_scene_dict(data)
        assert info.value.key == key, str(info.value)
    with pytest.raises(SceneError, match="load"):
        load_scene_dict({**strip("harmonic", harmonic={"frequencies": [1.0]}), "load": []})


def test_undamped_resonance_is_a_clear_error():
    """Exactly at an undamped resonance the dynamic stiffness is singular: a SolveError that
    names the frequency (not garbage)."""
    lin_scene = strip("modal", modal={"modes": 1, "circuit": "short"})
    from piezoancf.solvers.modal import solve_modal

    f1 = float(solve_modal(Problem(load_scene_dict(lin_scene))).frequencies["short"][0])
    scene = strip("harmonic", harmonic={"frequencies": [f1]})
    try:
        result = solve_harmonic(Problem(load_scene_dict(scene)))
    except SolveError as exc:
        assert "Hz" in str(exc)
    else:  # round-off may leave it regular: then the response must be huge, not garbage
        assert abs(result.probes["tip"]["uz"][0]) > 1e3 * 1e-6 * L**3 / (3 * E * B * H**3 / 12)


def test_model_api_matches_the_scene():
    """Model.solve_harmonic is the scene's harmonic analysis (frequencies and damping given
    as arguments)."""
    from piezoancf.scene.model import Material, Model, loads

    model = Model(name="api")
    plate = model.add_plate(size=(L, B), thickness=H, mesh=(8, 2),
                            material=Material(young=E, poisson=0.0, density=RHO))
    model.clamp(plate.edge(x=0.0))
    model.add_load(loads.EdgeForce(plate.edge(x=L), (0.0, 0.0, 1e-6)))
    model.add_probe("tip", L, B / 2, quantities=("uz",))
    result = model.solve_harmonic(frequencies=[5.0, 20.0], beta=1e-4)
    scene = strip("harmonic", harmonic={"frequencies": [5.0, 20.0]}, damping={"beta": 1e-4})
    expected = solve_harmonic(Problem(load_scene_dict(scene)))
    np.testing.assert_allclose(result.probes["tip"]["uz"], expected.probes["tip"]["uz"],
                               rtol=1e-12)


def test_bench_records():
    """The bench's modal and harmonic cases run (timings are reported, not asserted)."""
    from piezoancf.tools.bench import linearised_records

    records = linearised_records(mesh=2, modes=2, repeats=1, verbose=False, sweep=5)
    assert {r["case"] for r in records} == {"linearise", "short", "open", "harmonic_set_up",
                                            "harmonic_first", "harmonic_frequency",
                                            "sweep_reduced", "sweep_direct"}
    direct = next(r for r in records if r["case"] == "sweep_direct")
    assert direct["factorized"] == 5 and direct["projected"] == 0


def test_reduced_sweep_equals_a_factorization_per_frequency():
    """The reduced sweep (each frequency projected onto the solutions found so far and kept
    when its backward error is ≤ 1e-12, else factorized) against method = "direct" (a
    factorization per frequency): a strip swept through its first three modes, and the
    harvester with its resistor (the (i/ω)G admittance) through its first; the responses
    agree to 1e-7 relative at every frequency, and the sweep factorized far fewer times
    than it has frequencies (the mechanism works, it is not the direct path in disguise)."""
    from piezoancf.scene.schema import HarmonicSettings, load_scene_file

    cases = [(Problem(load_scene_dict(strip("harmonic", harmonic={"frequencies": [1.0]},
                                            damping={"alpha": 1.0, "beta": 1e-5}))),
              np.linspace(2.0, 400.0, 60)),
             (Problem(load_scene_file("harvester-bimorph", ["analysis=\"harmonic\"",
                                                           "plate.mesh=[4, 1]"])),
              np.linspace(60.0, 180.0, 60))]
    for problem, freqs in cases:
        out = {}
        for method in ("reduced", "direct"):
            out[method] = solve_harmonic(problem, HarmonicSettings(
                frequencies=tuple(freqs), method=method))
        reduced, direct = out["reduced"], out["direct"]
        assert direct.counts == {"factorized": freqs.size, "projected": 0}
        assert reduced.counts["factorized"] < freqs.size // 4, reduced.counts
        assert reduced.counts["factorized"] + reduced.counts["projected"] == freqs.size
        diff = np.linalg.norm(reduced.response - direct.response, axis=1)
        assert np.all(diff <= 1e-7 * np.linalg.norm(direct.response, axis=1))


def test_taylor_terms_of_the_response_in_frequency():
    """The reduced sweep grows its basis by the response's Taylor coefficients in ω (from
    dˡA/dωˡ of K + iωC − ω²M + (i/ω)G). Independent route: the direct solve at ω + δ; the
    truncated series Σ_{j<4} y_j δʲ must miss it by O(δ⁴): halving δ divides the gap by
    about 16. The harvester with its resistor, so the G term's derivatives count."""
    from piezoancf.scene.schema import load_scene_file
    from piezoancf.solvers.harmonic import harmonic_matrices

    problem = Problem(load_scene_file("harvester-bimorph", ["analysis=\"harmonic\"",
                                                           "plate.mesh=[4, 1]"]))
    lin = linearise(problem, "reference")
    matrices = harmonic_matrices(problem, lin, problem.scene.damping)
    rhs, _ = excitation(problem, lin, tuple(range(len(problem.scene.loads))))
    b = (matrices.scale * rhs).astype(complex)
    omega = 2 * np.pi * 100.0
    y, inverse = matrices.direct(omega, b)
    terms = matrices.taylor_terms(omega, y, inverse, 4)
    gaps = []
    for delta in (2 * np.pi * 2.0, 2 * np.pi * 1.0):
        exact, _ = matrices.direct(omega + delta, b)
        series = sum(t * delta**j for j, t in enumerate(terms))
        gaps.append(np.linalg.norm(series - exact) / np.linalg.norm(exact))
    assert gaps[0] < 1e-3
    assert 12.0 < gaps[0] / gaps[1] < 20.0, gaps


def test_lightly_damped_resonance_is_solved():
    """At the first natural frequency with ζ1 = 1e-4 the response is 100× the 1 % case's:
    peak · 2ζ / static = 0.9707 (the first Euler–Bernoulli mode's share of the static tip
    deflection, as above). The solve is accepted by its backward error, not by a residual
    relative to the force alone, which round-off of eps ‖A‖ ‖X‖ exceeds at such a peak."""
    zeta = 1e-4
    area, inertia = B * H, B * H**3 / 12
    omega1 = 1.8751**2 / L**2 * math.sqrt(E * inertia / (RHO * area))
    for method in ("direct", "reduced"):
        scene = strip("harmonic", harmonic={"frequencies": [omega1 / (2 * math.pi)],
                                            "method": method},
                      damping={"beta": 2 * zeta / omega1})
        peak = abs(solve_harmonic(Problem(load_scene_dict(scene))).probes["tip"]["uz"][0])
        static = 1e-6 * L**3 / (3 * E * inertia)
        assert peak * 2 * zeta / static == pytest.approx(3 * 4 / 1.8751**4, rel=2e-3)


def test_excite_names_loads_and_voltage_sources():
    """[harmonic] excite takes load indices and "circuit.j" of voltage sources; anything
    else is one error naming the key."""
    base = strip("harmonic", harmonic={"frequencies": [5.0]})
    base["material"] = "pvdf"
    base["electrode"] = [{"name": "top", "faces": [1]}, {"name": "bottom", "faces": [0]}]
    base["circuit"] = [{"kind": "ground", "between": ["bottom"]},
                       {"kind": "voltage", "between": ["top"], "value": 1.0}]
    ok = load_scene_dict({**base, "harmonic": {"frequencies": [5.0],
                                               "excite": [0, "circuit.1"]}})
    assert ok.harmonic.excite == (0, "circuit.1")
    for bad in (["circuit.0"], ["circuit.7"], [0, 0], ["circuit.1", "circuit.1"], [3]):
        with pytest.raises(SceneError, match="harmonic.excite"):
            load_scene_dict({**base, "harmonic": {"frequencies": [5.0], "excite": bad}})
