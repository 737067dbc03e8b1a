"""Electrodes, conductors and their circuit elements in statics (FORMULATION §14).

Expected values come from independent routes: the same potentials prescribed by a voltage
load, the charge of a surface-charge load (Q = ∫ q dA), the closed-form series/parallel
relations of a bimorph, and Gauss's law for a floating conductor; bad wiring is named.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_dict
from piezoancf.solvers.static import solve_static

L, H = 0.1, 1e-3
BEAM_PVDF = {"young": 2e9, "poisson": 0.0, "density": 1780.0, "d31": 22e-12, "d32": 0.0,
             "rel_permittivity": 12.0}


def patch(**extra) -> dict:
    """A PVDF patch clamped on x = 0 and pulled on x = L, electrodes on both faces."""
    data = {"material": "pvdf",
            "plate": {"length": L, "width": L, "thickness": H, "mesh": [3, 3]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "edge_traction", "at": {"x": L}, "traction": [2.0e4, 0.0, 0.0]}],
            "electrode": [{"name": "bottom", "faces": [0]}, {"name": "top", "faces": [1]}],
            "circuit": [{"kind": "ground", "between": ["bottom"]}]}
    data.update(extra)
    return data


def solve(data: dict):
    problem = Problem(load_scene_dict(data))
    result = solve_static(problem)
    assert result.converged, result.message
    x = result.steps[-1].x
    return problem, x, problem.terminals(x)


def test_a_voltage_source_equals_the_voltage_load():
    """Electrodes on both faces, the top one at 1 V against the grounded bottom: the same
    state as the voltage load of 1 V over the whole plate."""
    problem, x, terms = solve(patch(circuit=[
        {"kind": "ground", "between": ["bottom"]},
        {"kind": "voltage", "between": ["top", "ground"], "value": 1.0}]))
    direct = Problem(load_scene_dict({**patch(), "electrode": [], "circuit": [],
                                      "load": patch()["load"] + [{"kind": "voltage",
                                                                  "value": 1.0}]}))
    x_direct = solve_static(direct).steps[-1].x
    n = direct.dofs.nodal_size
    assert np.max(np.abs(x[:n] - x_direct)) <= 1e-12 * np.max(np.abs(x_direct))
    assert terms["top"]["V"] == 1.0 and terms["bottom"]["V"] == 0.0
    assert terms["top"]["Q"] == pytest.approx(-terms["bottom"]["Q"], rel=1e-9)


def test_the_charge_of_a_held_electrode_is_the_applied_charge():
    """FORMULATION §6/§14's sign check: a surface charge q on the bare plate, held by a
    point clamp (a free patch: example 4.1), induces a uniform potential V; holding the top
    electrode at that V instead, its charge is Q = q A (and the bottom's −q A)."""
    q = 1e-4
    free = {**patch(), "electrode": [], "circuit": [],
            "bc": [{"at": {"x": 0.0, "y": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "surface_charge", "value": q}]}
    p_free = Problem(load_scene_dict(free))
    x_free = solve_static(p_free).steps[-1].x
    phi = p_free.dofs.nodal(x_free, "electric")[:, 0]
    volts = float(np.mean(phi))
    assert np.ptp(phi) < 1e-9 * abs(volts)  # uniform: holding it changes nothing
    _, _, terms = solve(patch(load=[], bc=free["bc"], circuit=[
        {"kind": "ground", "between": ["bottom"]},
        {"kind": "voltage", "between": ["top"], "value": volts}]))
    assert terms["top"]["Q"] == pytest.approx(q * L * L, rel=1e-6)
    assert terms["bottom"]["Q"] == pytest.approx(-q * L * L, rel=1e-6)


def test_a_floating_electrode_carries_no_charge():
    """Open circuit: the top electrode floats; its potential makes its charge zero
    (Gauss's law over the electrode). Independent route: the charge is linear in the
    held potential, so two held solves (0 V, 1 V) give the potential of zero charge."""
    problem, x, terms = solve(patch())
    assert terms["top"]["V"] != 0.0
    # the floating potential is between the two Dirichlet answers: zero charge lies on the
    # line through (V, Q) of two held solves
    q_at = []
    for volts in (0.0, 1.0):
        _, _, held = solve(patch(circuit=[{"kind": "ground", "between": ["bottom"]},
                                          {"kind": "voltage", "between": ["top"],
                                           "value": volts}]))
        q_at.append(held["top"]["Q"])
    assert abs(terms["top"]["Q"]) < 1e-9 * abs(q_at[1] - q_at[0])
    v_zero = -q_at[0] / (q_at[1] - q_at[0])
    assert terms["top"]["V"] == pytest.approx(v_zero, rel=1e-6)


def bimorph(parallel: bool, volts: float = 1.0) -> dict:
    """Electroded bimorph cantilever: series (opposite poling, the shim floating, V between
    the outer faces) or parallel (same poling, the outer faces grounded together against the
    shim at V)."""
    return {
        "plate": {"length": L, "width": 0.005, "mesh": [8, 2]},
        "layer": [{"name": "lower", "material": BEAM_PVDF, "thickness": H / 2},
                  {"name": "upper", "material": BEAM_PVDF, "thickness": H / 2,
                   "poling": "up" if parallel else "down"}],
        "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
        "electrode": [{"name": "bottom", "faces": [0]}, {"name": "middle", "faces": [1]},
                      {"name": "top", "faces": [2]}],
        "circuit": ([{"kind": "ground", "between": ["bottom"]},
                     {"kind": "ground", "between": ["top"]},
                     {"kind": "voltage", "between": ["middle"], "value": volts}] if parallel
                    else [{"kind": "ground", "between": ["bottom"]},
                          {"kind": "voltage", "between": ["top"], "value": volts}]),
        "probe": [{"name": "tip", "at": {"x": L, "y": 0.0025}, "quantities": ["uz"]}],
    }


def test_series_and_parallel_wiring_through_electrodes():
    """Series: the floating middle electrode sits at V/2 with zero charge (equal layers),
    each layer sees V/2 and the tip is 3 d31 V L²/(2H²). Parallel: each layer sees V, twice
    the tip, and the middle terminal collects both layers' charge at twice the field: 4 ×
    the series terminal's charge (FORMULATION §14: C_p differs by 4)."""
    p_s, x_s, t_s = solve(bimorph(parallel=False))
    p_p, x_p, t_p = solve(bimorph(parallel=True))
    tip_s = p_s.probe_values(x_s)["tip"]["uz"]
    tip_p = p_p.probe_values(x_p)["tip"]["uz"]
    assert t_s["middle"]["V"] == pytest.approx(0.5, rel=1e-6)
    assert abs(t_s["middle"]["Q"]) < 1e-9 * abs(t_s["top"]["Q"])
    assert abs(tip_s) == pytest.approx(3 * 22e-12 * 1.0 * L**2 / (2 * H**2), rel=1e-6)
    assert tip_p == pytest.approx(2 * tip_s, rel=1e-9)
    # the blocked-free charge (cantilever, no external force): the terminals' charge ratio
    assert t_p["middle"]["Q"] == pytest.approx(-4 * t_s["bottom"]["Q"], rel=1e-6)


def test_a_shim_electrode_joins_its_two_faces():
    """faces = [1, 2] on an elastic middle layer: one conductor, one potential."""
    data = bimorph(parallel=False)
    data["layer"].insert(1, {"name": "shim", "material": "brass", "thickness": 0.1e-3})
    data["electrode"] = [{"name": "bottom", "faces": [0]}, {"name": "shim", "faces": [1, 2]},
                         {"name": "top", "faces": [3]}]
    problem, x, terms = solve(data)
    assert set(terms) == {"bottom", "shim", "top"}
    assert terms["shim"]["V"] == pytest.approx(0.5, rel=1e-6)  # symmetric stack


def test_touching_electrodes_are_one_conductor():
    data = patch(electrode=[{"name": "bottom", "faces": [0]},
                            {"name": "left", "faces": [1], "region": {"x": [0.0, 0.05]}},
                            {"name": "right", "faces": [1], "region": {"x": [0.03, 0.1]}}])
    problem, _, terms = solve(data)
    assert set(terms) == {"bottom", "left"}  # right touches left: named by the first
    assert problem.wiring.conductors[1].electrodes == ("left", "right")


def _bad(**changes):
    data = copy.deepcopy(patch())
    data.update(changes)
    return data


@pytest.mark.parametrize(("data", "key", "words"), [
    (_bad(electrode=[{"name": "bottom", "faces": [3]}]), "electrode.0.faces", "does not exist"),
    (_bad(circuit=[{"kind": "ground", "between": ["nope"]}]), "circuit.0.between",
     "not an electrode"),
    (_bad(circuit=[]), "circuit", "all float"),
    (_bad(electrode=[{"name": "bottom", "faces": [0]}], circuit=[]), "electrode.0",
     "enters no equation"),
    (_bad(circuit=[{"kind": "ground", "between": ["bottom"]},
                   {"kind": "resistor", "between": ["top", "ground"], "value": 0.0}]),
     "circuit.1.value", "not positive"),
    (_bad(circuit=[{"kind": "ground", "between": ["bottom"]},
                   {"kind": "capacitor", "between": ["top", "ground"], "value": -1e-9}]),
     "circuit.1.value", "not positive"),
    (_bad(circuit=[{"kind": "ground", "between": ["bottom"]},
                   {"kind": "resistor", "between": ["top", "bottom"], "value": 1e5}]),
     "circuit.1.between", "short"),
    (_bad(circuit=[{"kind": "ground", "between": ["bottom"]},
                   {"kind": "resistor", "between": ["top", "nope"], "value": 1e5}]),
     "circuit.1.between", "not an electrode"),
    (_bad(circuit=[{"kind": "ground", "between": ["bottom"]},
                   {"kind": "ground", "between": ["top", "bottom"]}]),
     "circuit.1.between", "would join"),
    (_bad(circuit=[{"kind": "ground", "between": ["bottom"]},
                   {"kind": "ground", "between": ["top"], "value": 1.0}]),
     "circuit.1.value", "has no value"),
    (_bad(circuit=[{"kind": "ground", "between": ["bottom"]},
                   {"kind": "ground", "between": ["bottom"]}]), "circuit.1.between",
     "already held"),
    (_bad(electrode=[{"name": "a", "faces": [0]}, {"name": "a", "faces": [1]}]),
     "electrode.1.name", "duplicate"),
    (_bad(material={"young": 2e9, "poisson": 0.3}), "electrode", "need a piezoelectric"),
    (_bad(load=patch()["load"] + [{"kind": "voltage", "value": 1.0}]), "load.1.region",
     "electrodes cover both faces"),
])
def test_bad_wiring_is_named(data, key, words):
    with pytest.raises(SceneError) as err:
        Problem(load_scene_dict(data))
    assert err.value.key == key
    assert words in str(err.value)


SERIES = [{"kind": "ground", "between": ["bottom"]},
          {"kind": "voltage", "between": ["top", "ground"], "value": 1.0}]


def test_a_source_between_electrodes_is_the_source_to_ground_it_amounts_to():
    """Independent route: the same potentials held against ground. One layer, bottom
    grounded, 1 V from bottom to top: the state of the top held at 1 V against ground (to
    1e-12), and the same charges. Written the other way round (the top grounded, −1 V from
    top to bottom) the layer sees the same difference: the same deformation and layer
    potential, both terminals 1 V lower."""
    wired = [{"kind": "ground", "between": ["bottom"]},
             {"kind": "voltage", "between": ["top", "bottom"], "value": 1.0}]
    reverse = [{"kind": "ground", "between": ["top"]},
               {"kind": "voltage", "between": ["bottom", "top"], "value": -1.0}]
    _, x, terms = solve(patch(circuit=wired))
    _, x_ground, ground = solve(patch(circuit=SERIES))
    problem, x_rev, rev = solve(patch(circuit=reverse))
    assert np.max(np.abs(x - x_ground)) <= 1e-12 * np.max(np.abs(x_ground))
    for name in ("top", "bottom"):
        assert terms[name]["V"] == ground[name]["V"]
        assert terms[name]["Q"] == pytest.approx(ground[name]["Q"], rel=1e-12)
        assert rev[name]["V"] == pytest.approx(ground[name]["V"] - 1.0, abs=1e-15)
        assert rev[name]["Q"] == pytest.approx(ground[name]["Q"], rel=1e-9)
    n = problem.dofs.nodal_size  # positions and the layer's potential difference
    assert np.max(np.abs(x_rev[:n] - x_ground[:n])) <= 1e-9 * np.max(np.abs(x_ground[:n]))


def test_a_series_bimorph_driven_across_its_outer_electrodes():
    """The series bimorph of ``bimorph``, 1 V from bottom to top, the middle floating: with
    the bottom grounded it is the scene that holds the top at 1 V against ground (state to
    1e-12). With the middle grounded instead, top and bottom float together: each layer
    sees V/2 (bottom at −V/2, top at +V/2, by the stack's symmetry), so the deformation and
    the charges are the grounded scene's (1e-9), and the two ends' charges cancel (charge
    conservation of the floating pair: Q_top + Q_bottom = 0)."""
    source = {"kind": "voltage", "between": ["top", "bottom"], "value": 1.0}
    _, x_ground, ground = solve(bimorph(parallel=False))
    _, x, terms = solve({**bimorph(parallel=False),
                         "circuit": [{"kind": "ground", "between": ["bottom"]}, source]})
    assert np.max(np.abs(x - x_ground)) <= 1e-12 * np.max(np.abs(x_ground))
    problem, x_mid, mid = solve({**bimorph(parallel=False),
                                 "circuit": [{"kind": "ground", "between": ["middle"]}, source]})
    assert mid["bottom"]["V"] == pytest.approx(-0.5, rel=1e-9)
    assert mid["top"]["V"] - mid["bottom"]["V"] == pytest.approx(1.0, rel=1e-14)
    tip, tip_ground = (problem.probe_values(y)["tip"]["uz"] for y in (x_mid, x_ground))
    assert tip == pytest.approx(tip_ground, rel=1e-9)
    scale = abs(ground["top"]["Q"])
    assert abs(mid["top"]["Q"] + mid["bottom"]["Q"]) < 1e-9 * scale
    for name in ("top", "bottom"):
        assert mid[name]["Q"] == pytest.approx(ground[name]["Q"], rel=1e-9)


def test_chained_sources_add_their_voltages():
    """Two sources in a chain, bottom → middle 0.3 V and middle → top 0.7 V, the bottom
    grounded: the same state as the middle and the top held at 0.3 V and 1 V against
    ground (closed form: the voltages add along the chain; 1e-12)."""
    chain = [{"kind": "ground", "between": ["bottom"]},
             {"kind": "voltage", "between": ["middle", "bottom"], "value": 0.3},
             {"kind": "voltage", "between": ["top", "middle"], "value": 0.7}]
    held = [{"kind": "ground", "between": ["bottom"]},
            {"kind": "voltage", "between": ["middle"], "value": 0.3},
            {"kind": "voltage", "between": ["top"], "value": 1.0}]
    _, x, terms = solve({**bimorph(parallel=False), "circuit": chain})
    _, x_held, _ = solve({**bimorph(parallel=False), "circuit": held})
    assert terms["top"]["V"] == pytest.approx(1.0, rel=1e-15)
    assert np.max(np.abs(x - x_held)) <= 1e-12 * np.max(np.abs(x_held))


@pytest.mark.parametrize(("circuit", "key", "words"), [
    ([{"kind": "ground", "between": ["bottom"]},
      {"kind": "voltage", "between": ["top", "ground"], "value": 1.0},
      {"kind": "voltage", "between": ["top", "bottom"], "value": 1.0}],
     "circuit.2.between", "closes a loop of voltage sources and grounds with circuit.0, "
     "circuit.1"),
    ([{"kind": "ground", "between": ["bottom"]},
      {"kind": "voltage", "between": ["top", "middle"], "value": 1.0},
      {"kind": "voltage", "between": ["middle", "bottom"], "value": 1.0},
      {"kind": "voltage", "between": ["bottom", "top"], "value": 1.0}],
     "circuit.3.between", "closes a loop of voltage sources and grounds with circuit.1, "
     "circuit.2"),
    ([{"kind": "ground", "between": ["bottom"]},
      {"kind": "voltage", "between": ["left", "right"], "value": 1.0}],
     "circuit.1.between", "are one conductor"),
    ([{"kind": "voltage", "between": ["top", "bottom"], "value": 1.0}], "circuit",
     "a voltage source between electrodes sets a difference"),
    ([{"kind": "voltage", "between": ["top", "bottom"], "value": 1.0},
      {"kind": "resistor", "between": ["top", "ground"], "value": 1e3},
      {"kind": "resistor", "between": ["bottom", "ground"], "value": 1e3}],
     "circuit.2.between", "a divider"),
])
def test_bad_sources_between_electrodes_are_named(circuit, key, words):
    """A loop of sources (through the ground or not), a source on one conductor, a group
    that sources join with nothing to ground, and in statics two resistors that would
    share a source's current: each one error naming the key."""
    data = {**bimorph(parallel=False), "circuit": circuit}
    data["electrode"] = [*data["electrode"][:2], {"name": "left", "faces": [2],
                                                  "region": {"x": [0.0, 0.06]}},
                         {"name": "right", "faces": [2], "region": {"x": [0.04, 0.1]}}] \
        if "left" in str(circuit) else data["electrode"]
    with pytest.raises(SceneError) as err:
        Problem(load_scene_dict(data))
    assert err.value.key == key
    assert words in str(err.value)


def test_wiring_through_the_python_api_and_the_scene_file_agree():
    import piezoancf as pz

    data = bimorph(parallel=False)
    model = pz.Model("wired")
    plate = model.add_plate(size=(L, 0.005), mesh=(8, 2))
    for layer in data["layer"]:
        model.add_layer(layer["material"], layer["thickness"], name=layer["name"],
                        poling=layer.get("poling"))
    model.clamp(plate.edge(x=0.0))
    for electrode in data["electrode"]:
        model.add_electrode(electrode["name"], electrode["faces"])
    model.add_circuit("ground", ["bottom"])
    model.add_circuit("voltage", ["top"], 1.0)
    scene = load_scene_dict(data)
    built = model.to_scene()
    assert (built.electrodes, built.circuits) == (scene.electrodes, scene.circuits)
    from piezoancf.scene.schema import scene_to_dict

    assert load_scene_dict(scene_to_dict(scene)) == scene


def test_dynamic_runs_report_terminal_histories(tmp_path):
    """A series bimorph driven by a constant source from rest (ρ∞ = 1): at every output
    step the charges balance (every tie weighs its two conductors +1 and −1, so no
    charge is created: Q_bottom + Q_middle + Q_top = 0), the floating middle carries none,
    the source holds its potential, and the current out of the terminal and its power are
    minus the central differences of the recorded charge and V·I."""
    import json

    from piezoancf.io.run import run_scene

    data = bimorph(parallel=False)
    data.update(analysis="dynamic", dynamic={"t_end": 0.01, "dt": 5e-4, "rho_inf": 1.0})
    run_scene(load_scene_dict(data), tmp_path / "run")
    terminals = json.loads((tmp_path / "run" / "summary.json").read_text())["terminals"]
    t = np.array(terminals["t"])
    q = {name: np.array(terminals[name]["Q"]) for name in ("bottom", "middle", "top")}
    scale = np.max(np.abs(q["top"]))
    assert scale > 0 and t.size == 21
    assert np.max(np.abs(q["bottom"] + q["middle"] + q["top"])) < 1e-9 * scale
    assert np.max(np.abs(q["middle"])) < 1e-9 * scale
    assert terminals["top"]["V"] == [1.0] * t.size
    current = np.array(terminals["top"]["current"])
    np.testing.assert_allclose(current[1:-1], -(q["top"][2:] - q["top"][:-2]) / (2 * 5e-4))
    np.testing.assert_allclose(terminals["top"]["power"], current * 1.0)


def test_harmonic_response_reports_a_floating_electrodes_voltage():
    """A bimorph sensor: bottom grounded, middle and top floating, a tip force amplitude.
    Far below the first mode (0.1 Hz against about 17 Hz) the top's voltage amplitude is
    the static open-circuit voltage of the same force (the static solver's terminal)."""
    from piezoancf.solvers.harmonic import solve_harmonic

    data = bimorph(parallel=False)
    data["circuit"] = [{"kind": "ground", "between": ["bottom"]}]
    data["load"] = [{"kind": "edge_force", "at": {"x": L}, "force": [0.0, 0.0, 1e-4]}]
    _, _, static = solve(data)
    harmonic = Problem(load_scene_dict({**data, "analysis": "harmonic",
                                        "harmonic": {"frequencies": [0.1]}}))
    result = solve_harmonic(harmonic)
    v = result.terminals["top"][0]
    assert abs(static["top"]["V"]) > 0
    assert v.real == pytest.approx(static["top"]["V"], rel=1e-4)
    summary = result.summary()["terminals"]["top"]["V"]
    assert summary["abs"][0] == pytest.approx(abs(v))
