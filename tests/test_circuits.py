"""Resistors and capacitors in statics, dynamics and the frequency response (FORMULATION §14).

Expected values come from closed forms: the RC discharge ``V0 exp(−t/(R C_p))`` of a clamped
patch with ``C_p = χ̄33 A/h``, the charge sharing ``V = V_oc C_p/(C_p + C_L)`` of a loaded
electrode, the energy ``½ C_p V0²`` a discharge turns into heat, Euler–Bernoulli's bimorph
and its single-mode coupling; and from independent numerical routes: the time-domain steady
state against the frequency response, a nearly shorted resistor against a ground.
"""

from __future__ import annotations

import numpy as np
import pytest

from piezoancf.errors import SceneError, SolveError
from piezoancf.fem.assembly import Problem
from piezoancf.fem.constraints import Constraints
from piezoancf.scene.materials import get_material
from piezoancf.scene.schema import HarmonicSettings, ModalSettings, load_scene_dict, load_scene_file
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.harmonic import solve_harmonic
from piezoancf.solvers.modal import solve_modal
from piezoancf.solvers.static import solve_static

L, H = 0.01, 1e-4
V0 = 10.0
HELD = ["ux", "uy", "uz", "rx_x", "rx_y", "rx_z", "ry_x", "ry_y", "ry_z"]
C_P = get_material("pvdf").chi33_bar * L * L / H  # the blocked patch's capacitance


def clamped_patch(dt: float, t_end: float, rho_inf: float = 1.0, resistance: float = 1e6,
                  capacitance: float | None = None) -> dict:
    """A PVDF patch held at every node (no motion: the blocked capacitance C_p), charged to
    V0 and discharging through a resistor (and a capacitor in parallel)."""
    circuit = [{"kind": "ground", "between": ["bottom"]},
               {"kind": "resistor", "between": ["top", "ground"], "value": resistance,
                "initial_voltage": V0}]
    if capacitance is not None:
        circuit.append({"kind": "capacitor", "between": ["top", "ground"],
                        "value": capacitance})
    return {"analysis": "dynamic", "material": "pvdf",
            "plate": {"length": L, "width": L, "thickness": H, "mesh": [1, 1]},
            "bc": [{"at": {"x": [0.0, L]}, "fix": HELD}],
            "electrode": [{"name": "bottom", "faces": [0]}, {"name": "top", "faces": [1]}],
            "circuit": circuit, "output": {"energy": True},
            "dynamic": {"t_end": t_end, "dt": dt, "rho_inf": rho_inf}}


def discharge(data: dict) -> tuple[Problem, np.ndarray, np.ndarray, object]:
    problem = Problem(load_scene_dict(data))
    result = solve_dynamic(problem, progress=False)
    top = problem.dofs.global_dof("P:top")
    return problem, np.array(result.t), np.array([x[top] for x in result.x]), result


@pytest.mark.parametrize("rho_inf", [1.0, 0.8])
def test_rc_discharge_is_second_order(rho_inf):
    """V(t) against V0 exp(−t/τ), τ = R C_p: the error falls 4× per halving of dt."""
    tau = 1e6 * C_P
    errors = []
    for n in (10, 20, 40):
        _, t, v, _ = discharge(clamped_patch(tau / n, 2.0 * tau, rho_inf))
        errors.append(np.max(np.abs(v - V0 * np.exp(-t / tau))) / V0)
    assert errors[-1] < 1e-4
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 3.5 < coarse / fine < 4.5


def test_a_parallel_capacitor_slows_the_discharge():
    """R ‖ C_L: τ = R (C_p + C_L), from the same closed form."""
    tau = 1e6 * (C_P + 2.0 * C_P)
    _, t, v, _ = discharge(clamped_patch(tau / 80, tau, resistance=1e6,
                                         capacitance=2.0 * C_P))
    assert np.max(np.abs(v - V0 * np.exp(-t / tau))) / V0 < 2e-5


def test_the_discharge_turns_the_stored_energy_into_heat():
    """ρ∞ = 1: stored + dissipated stays ½ C_p V0² (the initial stored energy, closed
    form), and at the end nearly all of it is heat."""
    tau = 1e6 * C_P
    _, t, v, result = discharge(clamped_patch(tau / 40, 6.0 * tau))
    e0 = 0.5 * C_P * V0 ** 2
    stored = np.array(result.energy["electric"])
    heat = np.array(result.energy["dissipated"])
    assert stored[0] == pytest.approx(e0, rel=1e-9)
    assert np.max(np.abs(stored + heat - e0)) < 1e-9 * e0
    assert heat[-1] == pytest.approx(e0 * (1.0 - np.exp(-12.0)), rel=1e-3)


def test_a_nearly_shorted_resistor_tends_to_the_short_circuit():
    """R C_p ≪ dt (1e-4 of it): stable, and the bimorph under base excitation moves as with
    its top electrode grounded (to the relative size of R C_p ω)."""
    def run(circuit: dict) -> np.ndarray:
        overrides = ["plate.mesh=[2, 1]", "dynamic.t_end=0.01", "dynamic.dt=2.5e-4",
                     "dynamic.rho_inf=0.8"]
        scene = load_scene_file("harvester-bimorph", overrides)
        data = _as_dict(scene)
        data["circuit"] = [data["circuit"][0], circuit]
        problem = Problem(load_scene_dict(data))
        result = solve_dynamic(problem, progress=False)
        return np.array([p["tip"]["uz"] for p in result.probes])

    shorted = run({"kind": "ground", "between": ["top"]})
    tiny = run({"kind": "resistor", "between": ["top", "ground"], "value": 1e-3})
    assert np.max(np.abs(tiny - shorted)) <= 1e-5 * np.max(np.abs(shorted))


def test_a_load_capacitor_shares_the_charge_in_statics():
    """A floating top electrode under a bending load, with a capacitor C_L to ground:
    V = V_oc C_p/(C_p + C_L), with V_oc and C_p = −Q_sc/V_oc from the open and shorted
    solves of the same load (a resistor to ground is the short)."""
    base = {"material": "pvdf",
            "plate": {"length": 0.05, "width": 0.01, "thickness": 1e-3, "mesh": [4, 1]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "edge_traction", "at": {"x": 0.05},
                      "traction": [0.0, 0.0, 2e4]}],
            "electrode": [{"name": "bottom", "faces": [0]}, {"name": "top", "faces": [1]}]}

    def terminals(extra: list[dict]) -> dict:
        problem = Problem(load_scene_dict({**base, "circuit": [
            {"kind": "ground", "between": ["bottom"]}, *extra]}))
        x = solve_static(problem).steps[-1].x
        return problem.terminals(x)["top"]

    v_oc = terminals([])["V"]
    q_sc = terminals([{"kind": "resistor", "between": ["top", "ground"], "value": 1e3}])["Q"]
    c_p = -q_sc / v_oc
    c_load = 3.0 * c_p
    loaded = terminals([{"kind": "capacitor", "between": ["top", "ground"],
                         "value": c_load}])
    assert abs(v_oc) > 1e-3
    assert loaded["V"] == pytest.approx(v_oc * c_p / (c_p + c_load), rel=1e-6)
    # the terminal's charge is the plate's own: the capacitor's C_L V on the other side
    assert loaded["Q"] == pytest.approx(-c_load * loaded["V"], rel=1e-6)


def _as_dict(scene) -> dict:
    from piezoancf.scene.schema import scene_to_dict

    return scene_to_dict(scene)


# ---------------------------------------------------------------------- the harvester
HP, HS, WIDTH, LENGTH = 0.26e-3, 0.14e-3, 0.0318, 0.0508
E_P, E_S, RHO_P, RHO_S, D31 = 61e9, 105e9, 7750.0, 9000.0, -171e-12


def euler_bernoulli() -> tuple[float, float]:
    """The series bimorph's first short- and open-circuit frequencies (Hz): the cantilever
    mode with EI and m of the stack, and the single-mode coupling of a series bimorph,
    ω_oc² = ω_sc² + χ²/C_s, χ = ē31 b (h_c² − h_b²)/(2 h_p) φ'(L) with the mass-normalised
    mode φ, C_s = χ̄33 b L/(2 h_p) (the layers in series)."""
    lam = 1.8751040687119611
    hb, hc = HS / 2, HS / 2 + HP
    ei = WIDTH * (E_S * HS ** 3 / 12 + 2 * E_P * (hc ** 3 - hb ** 3) / 3)
    m = WIDTH * (RHO_S * HS + 2 * RHO_P * HP)
    w_sc = lam ** 2 * np.sqrt(ei / (m * LENGTH ** 4))
    sigma = (np.cosh(lam) + np.cos(lam)) / (np.sinh(lam) + np.sin(lam))
    slope = lam / LENGTH / np.sqrt(m * LENGTH) * (
        np.sinh(lam) + np.sin(lam) - sigma * (np.cosh(lam) - np.cos(lam)))
    chi33 = 1700 * 8.8541878128e-12 - D31 ** 2 * E_P  # at constant in-plane strain, ν = 0
    coupling = D31 * E_P * WIDTH * (hc ** 2 - hb ** 2) / (2 * HP) * slope
    c_series = chi33 * WIDTH * LENGTH / (2 * HP)
    w_oc = np.sqrt(w_sc ** 2 + coupling ** 2 / c_series)
    return w_sc / (2 * np.pi), w_oc / (2 * np.pi)


def harvester_modes(mesh: str):
    scene = load_scene_file("harvester-bimorph", ["analysis=\"modal\"", f"plate.mesh={mesh}"])
    return solve_modal(Problem(scene))


def test_harvester_frequencies_against_euler_bernoulli():
    """f_sc against Euler–Bernoulli (the plate with ν = 0 is the beam once the width is
    resolved: 113.75, 114.33, 114.363 Hz with 1, 2, 4 elements across). f_oc against the
    single-mode formula, which is an upper bound (the open-circuit stiffness's Rayleigh
    quotient at the short-circuit mode; the other modes lower it) and close to it; so k_eff²
    ≈ 2 Δf/f, which magnifies f_oc's 1.5e-3 to 4.5 %."""
    f_sc, f_oc = euler_bernoulli()
    modes = harvester_modes("[8, 4]")
    short, open_ = modes.frequencies["short"][0], modes.frequencies["open"][0]
    assert short == pytest.approx(f_sc, rel=1e-4)
    assert f_oc * (1 - 2e-3) < open_ < f_oc
    k2 = (f_oc ** 2 - f_sc ** 2) / f_oc ** 2
    assert modes.k_eff[0] ** 2 == pytest.approx(k2, rel=6e-2)


def test_the_voltage_peak_moves_from_short_to_open_as_r_grows():
    """The frequency response over R: a small load's voltage (R times a current, which is
    ∝ the velocity) peaks at f_sc, a large one's (∝ the displacement) at f_oc lowered by the
    damping to f √(1 − 2ζ²), ζ = β ω/2 (Rayleigh's β); every load's peak lies between them,
    rising with R."""
    modes = harvester_modes("[8, 1]")
    beta = load_scene_file("harvester-bimorph").damping.beta

    def damped(f: float) -> float:
        return f * np.sqrt(1.0 - 2.0 * (beta * np.pi * f) ** 2)

    f_sc, f_oc = modes.frequencies["short"][0], damped(modes.frequencies["open"][0])
    freqs = tuple(np.linspace(f_sc - 2.0, f_oc + 2.0, 161))
    step = freqs[1] - freqs[0]
    peaks = []
    for r in (1e2, 1e4, 1e5, 1e7):
        scene = load_scene_file("harvester-bimorph", ["analysis=\"harmonic\"",
                                                      "plate.mesh=[8, 1]",
                                                      f"circuit.1.value={r}"])
        result = solve_harmonic(Problem(scene), HarmonicSettings(frequencies=freqs))
        peaks.append(freqs[int(np.argmax(np.abs(result.terminals["top"])))])
    assert abs(peaks[0] - f_sc) <= step
    assert abs(peaks[-1] - f_oc) <= step
    assert all(f_sc - step <= p <= f_oc + step for p in peaks)
    assert peaks == sorted(peaks)


def test_the_time_domain_steady_state_is_the_frequency_response():
    """Base excitation at f_sc from rest, R = 1e5 Ω, ζ1 = 0.1 (to reach the steady state in
    a few periods): the amplitude of the top electrode's voltage and of the tip over the
    last whole periods against the harmonic solution (ρ∞ = 1, 35 steps a period)."""
    f = 114.3
    overrides = ["plate.mesh=[2, 1]", "damping.beta=2.785e-4", "dynamic.t_end=0.12",
                 "dynamic.dt=2.5e-4"]
    problem = Problem(load_scene_file("harvester-bimorph", overrides))
    result = solve_dynamic(problem, progress=False)
    t = np.array(result.t)
    top = problem.dofs.global_dof("P:top")
    window = t >= t[-1] - 3.0 / f - 1e-12
    basis = np.c_[np.sin(2 * np.pi * f * t[window]), np.cos(2 * np.pi * f * t[window]),
                  np.ones(window.sum())]

    def amplitude(y: np.ndarray) -> float:
        c = np.linalg.lstsq(basis, y[window], rcond=None)[0]
        return float(np.hypot(c[0], c[1]))

    v = amplitude(np.array([x[top] for x in result.x]))
    tip = amplitude(np.array([p["tip"]["uz"] for p in result.probes]))
    harmonic = solve_harmonic(Problem(load_scene_file(
        "harvester-bimorph", ["analysis=\"harmonic\"", *overrides[:2]])),
        HarmonicSettings(frequencies=(f,)))
    assert v == pytest.approx(abs(harmonic.terminals["top"][0]), rel=1e-2)
    assert tip == pytest.approx(abs(harmonic.probes["tip"]["uz"][0]), rel=1e-2)
    # and the power into the resistor, |V|²/(2R)
    assert harmonic.power["top"][0] == pytest.approx(
        abs(harmonic.terminals["top"][0]) ** 2 / 2e5, rel=1e-12)


def test_a_resistor_between_two_electrodes_is_refused_in_statics():
    data = {"material": "pvdf", "plate": {"length": 0.05, "width": 0.01, "thickness": 1e-3,
                                          "mesh": [2, 1]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
            "electrode": [{"name": "bottom", "faces": [0]}, {"name": "top", "faces": [1]}],
            "circuit": [{"kind": "ground", "between": ["bottom"]},
                        {"kind": "capacitor", "between": ["top", "ground"], "value": 1e-9},
                        {"kind": "resistor", "between": ["top", "bottom"], "value": 1e3}]}
    with pytest.raises(SceneError) as err:
        Problem(load_scene_dict(data))
    assert err.value.key == "circuit.2.between" and "short" in str(err.value)


def test_a_large_amplitude_harvester_balances_its_energy():
    """Hard case: the bimorph released from a tip deflection of L/5 (geometric hardening)
    into its resistor, ρ∞ = 1, no damping. The resistor takes out about a sixth of the
    energy in one period; kinetic + elastic + electric + dissipated stays at its initial
    value to 1 % (the integrator's error at 70 steps a period: 2e-3 measured), where
    leaving the dissipation out would miss by that sixth."""
    base = _as_dict(load_scene_file("harvester-bimorph", ["plate.mesh=[2, 1]"]))
    static = {k: v for k, v in base.items() if k not in ("dynamic", "harmonic", "damping")}
    static.update(analysis="static", static={"steps": 5}, load=[
        {"kind": "edge_traction", "at": {"x": LENGTH}, "traction": [0.0, 0.0, 6e5]}])
    held = Problem(load_scene_dict(static))
    x0 = solve_static(held).steps[-1].x
    assert held.probe_values(x0)["tip"]["uz"] > LENGTH / 5
    free = {k: v for k, v in base.items() if k not in ("harmonic", "damping")}
    free.update(load=[], output={"energy": True},
                dynamic={"t_end": 0.01, "dt": 1.25e-4, "rho_inf": 1.0})
    result = solve_dynamic(Problem(load_scene_dict(free)), x0=x0, progress=False)
    energy = {k: np.array(v) for k, v in result.energy.items()}
    balance = energy["total"] + energy["dissipated"]
    assert energy["dissipated"][-1] > 0.1 * balance[0]
    assert np.max(np.abs(balance - balance[0])) < 1e-2 * balance[0]


def test_the_coupled_step_with_a_resistor_is_second_order():
    """The harvester under base excitation into 30 kΩ (ρ∞ = 0.8): the top electrode's
    voltage and the tip at t = 4 ms change 4× less with each halving of dt (differences of
    successive solutions: the error of a second-order step)."""
    values = []
    for dt in (1e-4, 5e-5, 2.5e-5):
        problem = Problem(load_scene_file("harvester-bimorph", [
            "plate.mesh=[2, 1]", "dynamic.t_end=0.004", f"dynamic.dt={dt}",
            "dynamic.rho_inf=0.8", "circuit.1.value=3e4"]))
        result = solve_dynamic(problem, progress=False)
        values.append([result.x[-1][problem.dofs.global_dof("P:top")],
                       result.probes[-1]["tip"]["uz"]])
    steps = np.abs(np.diff(np.array(values), axis=0))
    ratio = steps[0] / steps[1]
    assert np.all((ratio > 3.5) & (ratio < 4.5)), ratio


def test_modes_as_wired_with_a_load_capacitor_lie_between_short_and_open():
    """As wired with a capacitor C_L across the harvester: C_L → 0 is the open circuit and
    C_L → ∞ the short one (each to 1e-6), and a C_L near the bimorph's own capacitance puts
    the first mode in between (the single-mode formula: f² = f_sc² + (f_oc² − f_sc²) C_s/(C_s
    + C_L), to its 1e-3). A resistor as wired is refused: its modes are complex."""
    def first(circuit: str, load: float | None = None) -> float:
        overrides = ["analysis=\"modal\"", "plate.mesh=[2, 1]", "modal.modes=1",
                     f"modal.circuit=\"{circuit}\"", "output.plots=false"]
        if load is not None:
            overrides += ["circuit.1.kind=\"capacitor\"", f"circuit.1.value={load}"]
        return solve_modal(Problem(load_scene_file("harvester-bimorph", overrides))
                           ).frequencies[circuit][0]

    f_sc, f_oc = first("short"), first("open")
    assert first("as-wired", 1e-15) == pytest.approx(f_oc, rel=1e-6)
    assert first("as-wired", 1.0) == pytest.approx(f_sc, rel=1e-6)
    chi33 = 1700 * 8.8541878128e-12 - D31 ** 2 * E_P
    c_series = chi33 * WIDTH * LENGTH / (2 * HP)
    f = first("as-wired", c_series)
    assert f_sc < f < f_oc
    assert f ** 2 == pytest.approx(f_sc ** 2 + 0.5 * (f_oc ** 2 - f_sc ** 2), rel=1e-3)
    with pytest.raises(SceneError) as err:
        first("as-wired")
    assert err.value.key == "circuit.1"


def test_a_resumed_run_with_a_resistor_is_bit_for_bit():
    """A checkpoint carries the resistors' charges and the initial conductor charges: the
    harvester resumed from its middle checkpoint ends in the uninterrupted run's state."""
    overrides = ["plate.mesh=[2, 1]", "dynamic.t_end=0.004", "dynamic.dt=2e-4"]
    problem = Problem(load_scene_file("harvester-bimorph", overrides))
    checkpoints = []
    whole = solve_dynamic(problem, progress=False, on_checkpoint=checkpoints.append,
                          checkpoint_every=5)
    middle = checkpoints[1]
    assert middle.circuit.size > 0 and np.any(middle.circuit != 0.0)
    again = solve_dynamic(Problem(load_scene_file("harvester-bimorph", overrides)),
                          progress=False, resume=middle, on_checkpoint=lambda ck: None,
                          checkpoint_every=5)  # the same checkpoints drop the same factorizations
    assert np.array_equal(again.x[-1], whole.x[-1])


def _driven_bimorph(circuit: list[dict], t_end: float = 0.02) -> Problem:
    """The harvester (2×1) at rest, no load and no damping, driven by ``circuit``; ρ∞ = 1."""
    data = _as_dict(load_scene_file("harvester-bimorph", ["plate.mesh=[2, 1]"]))
    data["circuit"] = circuit
    data.update(load=[], output={"energy": True},
                dynamic={"t_end": t_end, "dt": 1.25e-4, "rho_inf": 1.0})
    for key in ("harmonic", "damping"):
        data.pop(key)
    return Problem(load_scene_dict(data))


SINE = {"amplitude": 10.0, "frequency": 114.3}


def test_a_sine_source_drives_the_bimorph_and_its_work_is_booked(monkeypatch):
    """A 10 V sine source at the short-circuit resonance, ρ∞ = 1, no damping: the motion
    grows (its elastic energy over the last period is 10× that of the first) and every step
    passes the energy audit, which fails when the source's work ∫ V dQ is not booked (its
    reaction taken as 0)."""
    circuit = [{"kind": "ground", "between": ["bottom"]},
               {"kind": "voltage", "between": ["top", "ground"], **SINE}]
    result = solve_dynamic(_driven_bimorph(circuit), progress=False)
    elastic = np.array(result.energy["elastic"])
    assert result.converged and elastic[-40:].max() > 10 * elastic[:20].max() > 0
    monkeypatch.setattr(Constraints, "reduced_force", lambda self, force, dofs:
                        np.zeros(len(dofs)))
    with pytest.raises(SolveError, match="energy audit"):
        solve_dynamic(_driven_bimorph(circuit), progress=False)


def test_a_sine_source_between_electrodes_is_booked_by_the_energy_audit(monkeypatch):
    """The same 10 V sine between the outer electrodes, the shim grounded: top and bottom
    float together (top = bottom + V). The motion grows as with the source to ground, the
    charges of the floating pair cancel at every output step (charge conservation), and
    every step passes the energy audit, which fails when the source's work (through its
    offset, ``Constraints.offset_forces``) is not booked."""
    circuit = [{"kind": "ground", "between": ["shim"]},
               {"kind": "voltage", "between": ["top", "bottom"], **SINE}]
    problem = _driven_bimorph(circuit)
    result = solve_dynamic(problem, progress=False)
    elastic = np.array(result.energy["elastic"])
    assert result.converged and elastic[-40:].max() > 10 * elastic[:20].max() > 0
    charges = [problem.terminals(x, problem.load_scales(1.0, t))
               for t, x in zip(result.t, result.x, strict=True)]
    q_top = np.array([c["top"]["Q"] for c in charges])
    q_bottom = np.array([c["bottom"]["Q"] for c in charges])
    volts = np.array([c["top"]["V"] - c["bottom"]["V"] for c in charges])
    np.testing.assert_allclose(volts, 10.0 * np.sin(2 * np.pi * 114.3 * np.array(result.t)),
                               rtol=0, atol=1e-12)
    # to the Newton tolerance (measured 7e-10)
    assert np.max(np.abs(q_top + q_bottom)) < 1e-8 * np.max(np.abs(q_top))
    monkeypatch.setattr(Constraints, "offset_forces", lambda self, force:
                        np.zeros(len(self.offset_keys)))
    with pytest.raises(SolveError, match="energy audit"):
        solve_dynamic(_driven_bimorph(circuit), progress=False)


def test_a_resistor_on_a_conductor_a_source_holds_reaches_its_master():
    """A resistor from the top electrode to ground, the source between top and bottom:
    written as top = bottom + V (the resistor on the conductor that follows: its current
    reaches the bottom's row through the ties) and as bottom = top − V (the resistor on the
    unknown itself), the same circuit. Independent route: the two runs agree (to the Newton
    tolerance) and each passes the energy audit with the resistor's heat."""
    runs = []
    for between, amplitude in ((["top", "bottom"], 10.0), (["bottom", "top"], -10.0)):
        problem = _driven_bimorph([
            {"kind": "ground", "between": ["shim"]},
            {"kind": "voltage", "between": between, "amplitude": amplitude,
             "frequency": 114.3},
            {"kind": "resistor", "between": ["top", "ground"], "value": 3e4}], t_end=0.01)
        result = solve_dynamic(problem, progress=False)
        assert result.converged and result.energy["dissipated"][-1] > 0
        runs.append(np.array(result.x))
    top = problem.dofs.global_dof("P:top")
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-9 * np.max(np.abs(runs[1][:, top]))


def test_a_source_between_electrodes_is_a_short_for_small_signals():
    """Modes and frequency response: a source between the outer electrodes holds their
    difference, so for small signals they are one conductor. Independent route: the
    parallel-poled harvester with one electrode on both outer faces (faces = [0, 3]), a
    load capacitor (modes as wired and open) or resistor (harmonic, excited by the base
    alone) from top to ground: the same frequencies, voltages, tip and power (1e-9)."""
    def scene(analysis: str, joined: bool, element: dict) -> Problem:
        data = _as_dict(load_scene_file("harvester-bimorph", [
            "plate.mesh=[2, 1]", f"analysis=\"{analysis}\"", "modal.modes=2"]))
        data["layer"][2]["poling"] = "up"
        circuit = [{"kind": "ground", "between": ["shim"]},
                   {**element, "between": ["top", "ground"]}]
        if joined:
            data["electrode"] = [{"name": "top", "faces": [0, 3]},
                                 {"name": "shim", "faces": [1, 2]}]
        else:
            circuit.append({"kind": "voltage", "between": ["top", "bottom"], "value": 3.0})
        data["circuit"] = circuit
        return Problem(load_scene_dict(data))

    capacitor = {"kind": "capacitor", "value": 3e-8}
    for condition in ("open", "as-wired"):
        wired, joined = (solve_modal(scene("modal", j, capacitor), ModalSettings(
            modes=2, circuit=condition)).frequencies[condition] for j in (False, True))
        np.testing.assert_allclose(wired, joined, rtol=1e-9)
    resistor = {"kind": "resistor", "value": 3e4}
    # the base excitation alone (load 0): the source, held at its 3 V, does not move
    freqs = HarmonicSettings(frequencies=(100.0, 114.3, 120.0), excite=(0,))
    wired, joined = (solve_harmonic(scene("harmonic", j, resistor), freqs)
                     for j in (False, True))
    assert np.min(np.abs(joined.terminals["top"])) > 0.1
    for a, b in ((wired.terminals["top"], joined.terminals["top"]),
                 (wired.terminals["bottom"], joined.terminals["top"]),
                 (wired.probes["tip"]["uz"], joined.probes["tip"]["uz"]),
                 (wired.power["top"], joined.power["top"])):
        np.testing.assert_allclose(a, b, rtol=1e-9)


def actuator(analysis: str, circuits: list[dict], **extra) -> Problem:
    """The harvester's series bimorph as an actuator: no base motion, driven through its
    electrodes by ``circuits``; 4×1 mesh."""
    data = _as_dict(load_scene_file("harvester-bimorph", ["plate.mesh=[4, 1]"]))
    data.pop("load")
    data.update({"analysis": analysis, "circuit": circuits, **extra})
    if analysis == "static":
        for key in ("harmonic", "modal", "dynamic", "damping"):
            data.pop(key, None)
    return Problem(load_scene_dict(data))


def test_a_voltage_source_drives_a_harmonic_response():
    """A source excites a harmonic analysis like a load: its value is the amplitude (phase
    0), a sine's amplitude · e^{i(phase − π/2)}. Independent routes: far below the first
    mode (0.01 Hz) the tip amplitude of 1 V to ground on the top electrode is the static
    solver's tip under the same source (Newton on the equilibrium, bottom grounded, shim
    floating), in phase but for the damping's loss angle ωβ; a sine of 2 V at phase 0.3 is 2 e^{i(0.3 − π/2)} times the
    constant source's response at every frequency; the same 1 V between top and bottom
    (bottom grounded) is the source to ground; and excite naming a ground is refused."""
    ground = {"kind": "ground", "between": ["bottom"]}
    one_volt = {"kind": "voltage", "between": ["top"], "value": 1.0}
    problem = actuator("static", [ground, one_volt])
    tip_static = problem.probe_values(solve_static(problem).steps[-1].x)["tip"]["uz"]
    assert abs(tip_static) > 1e-7  # d31-driven bending: micrometres per volt
    freqs = (0.01, 60.0, 114.0, 200.0)
    settings = HarmonicSettings(frequencies=freqs)
    constant = solve_harmonic(actuator("harmonic", [ground, one_volt]), settings)
    uz = constant.probes["tip"]["uz"]
    assert uz[0].real == pytest.approx(tip_static, rel=1e-6)
    # in phase but for the Rayleigh loss angle: X = F/(K (1 + iωβ)) at low frequency
    beta = load_scene_file("harvester-bimorph").damping.beta
    assert uz[0].imag == pytest.approx(-2 * np.pi * 0.01 * beta * uz[0].real, rel=1e-3)
    np.testing.assert_allclose(constant.terminals["top"], 1.0, rtol=1e-12)
    sine = {"kind": "voltage", "between": ["top"], "amplitude": 2.0, "frequency": 100.0,
            "phase": 0.3}
    driven = solve_harmonic(actuator("harmonic", [ground, sine]), settings)
    np.testing.assert_allclose(driven.probes["tip"]["uz"],
                               2.0 * np.exp(1j * (0.3 - np.pi / 2)) * uz, rtol=1e-9)
    between = {"kind": "voltage", "between": ["top", "bottom"], "value": 1.0}
    across = solve_harmonic(actuator("harmonic", [ground, between]), settings)
    np.testing.assert_allclose(across.probes["tip"]["uz"], uz, rtol=1e-9)
    with pytest.raises(SceneError, match="harmonic.excite"):
        actuator("harmonic", [ground, one_volt],
                 harmonic={"frequencies": [10.0], "excite": ["circuit.0"]})  # a ground
