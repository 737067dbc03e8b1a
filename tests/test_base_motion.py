"""Base excitation (FORMULATION §15): the supports accelerate, the results are relative.

In relative coordinates the base's acceleration a_b along e is the dead inertial force
−ρh a_b e, exactly at large deformation: independent routes are the gravity load
g = −a_b e (the same force through another path), the static solver at a frequency far
below the first mode, and the energy audit with the base's work booked.
"""

from __future__ import annotations

import numpy as np
import pytest

from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_dict
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.static import solve_static


def cantilever(load: dict, analysis: str = "static", **extra) -> dict:
    data = {"analysis": analysis, "material": "pvdf",
            "plate": {"length": 0.1, "width": 0.02, "thickness": 1e-3, "mesh": [4, 2]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}], "load": [load],
            "probe": [{"name": "tip", "at": {"x": 0.1, "y": 0.01}}]}
    data.update(extra)
    return data


BASE = {"kind": "base_acceleration", "direction": [0.0, 0.0, 2.0], "value": 30.0}
GRAVITY = {"kind": "gravity", "g": [0.0, 0.0, -30.0]}


def test_a_constant_base_acceleration_is_the_inertial_load():
    """Statics, beyond small deflection (the tip drops 4 % of L): the base accelerating up
    at 30 m/s² is gravity of 30 m/s² down."""
    p_b = Problem(load_scene_dict(cantilever(BASE, static={"steps": 4})))
    p_g = Problem(load_scene_dict(cantilever(GRAVITY, static={"steps": 4})))
    x_b, x_g = (solve_static(p).steps[-1].x for p in (p_b, p_g))
    # the same force up to round-off, so the same state to the Newton tolerance (1e-10 of
    # each field's scale: positions, and the open-circuit potential of hundreds of volts)
    electric = p_b.is_electric_dof
    assert np.max(np.abs(x_b - x_g)[~electric]) <= 1e-9 * np.max(np.abs(x_g[~electric]))
    assert np.max(np.abs(x_b - x_g)[electric]) <= 1e-9 * np.max(np.abs(x_g[electric]))
    assert p_b.probe_values(x_b)["tip"]["uz"] < -3e-3


def test_a_free_plate_follows_the_base_rigidly():
    """Nothing holds the plate: relative to a base accelerating as a = A sin(ωt) from rest,
    it moves rigidly by −u_b(t) = −A (ωt − sin ωt)/ω², undeformed. ρ∞ = 1: the energy
    audit passes only with the base's work booked (the kinetic energy grows from 0)."""
    amplitude, frequency = 5.0, 20.0
    omega = 2 * np.pi * frequency
    sine = {"kind": "base_acceleration", "direction": [0.0, 0.0, 1.0], "amplitude": amplitude,
            "frequency": frequency}
    dynamic = {"t_end": 0.05, "dt": 2.5e-4, "rho_inf": 1.0}
    data = cantilever(sine, "dynamic", dynamic=dynamic, bc=[])
    problem = Problem(load_scene_dict(data))
    result = solve_dynamic(problem, problem.scene.dynamic)
    assert result.converged, result.message
    t = result.t[-1]
    expected = -amplitude * (omega * t - np.sin(omega * t)) / omega**2
    tip = result.probes[-1]["tip"]
    assert tip["uz"] == pytest.approx(expected, rel=1e-4)
    q = problem.nodal(result.x[-1])[0]
    uz = q[:, 2] - problem.mesh.reference_coordinates()[:, 2]
    assert np.ptp(uz) < 1e-9 * abs(expected)  # rigid: every node the same
    assert abs(tip["ux"]) < 1e-12


def test_bad_base_acceleration_is_named():
    with pytest.raises(SceneError) as err:
        load_scene_dict(cantilever({**BASE, "direction": [0.0, 0.0, 0.0]}))
    assert err.value.key == "load.0.direction"
    with pytest.raises(SceneError) as err:
        load_scene_dict(cantilever({"kind": "base_acceleration", "direction": [0, 0, 1],
                                    "amplitude": 1.0, "frequency": 10.0}))
    assert err.value.key == "load.0.amplitude"
    with pytest.raises(SceneError) as err:
        load_scene_dict(cantilever(BASE, material={"young": 2e9, "poisson": 0.3}))
    assert err.value.key == "material.density"


def test_harmonic_base_excitation_far_below_resonance_is_static():
    """The frequency response to a base acceleration amplitude at 0.1 Hz (the first mode
    is near 17 Hz: the dynamic correction (f/f1)² is 3e-5) equals the static response to
    the same (small: linear) inertial load, through the static solver."""
    from piezoancf.solvers.harmonic import solve_harmonic

    base = {"kind": "base_acceleration", "direction": [0.0, 0.0, 1.0], "value": 1e-3}
    harmonic = Problem(load_scene_dict(cantilever(base, "harmonic",
                                                  harmonic={"frequencies": [0.1]})))
    response = solve_harmonic(harmonic)
    static = Problem(load_scene_dict(cantilever(base)))
    tip = static.probe_values(solve_static(static).steps[-1].x)["tip"]["uz"]
    amplitude = response.probes["tip"]["uz"][0]
    assert amplitude.real == pytest.approx(tip, rel=1e-4)
    assert abs(amplitude.imag) < 1e-9 * abs(tip)  # no damping: in phase
