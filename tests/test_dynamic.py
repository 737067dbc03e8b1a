"""Generalized-α dynamics (runtime/solvers/genalpha.py, FORMULATION §7–8, §11).

Every expected value comes from a closed form or from an independent numerical route,
named in each test: eigen-analysis of (K, M) with scipy, a static solve, a much finer
time step, or the same physics modelled another way (a pin instead of a joint).
"""

from __future__ import annotations

import copy
import functools

import numpy as np
import pytest
import scipy.linalg as sla
import tomllib
from momentum import centre_accelerations, plate_mass

from piezoancf.errors import SolveError
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import DynamicSettings, load_scene_dict, load_scene_file, resolve_scene_path
from piezoancf.solvers.genalpha import (
    _Integrator,
    _NewtonFailed,
    _scaling,
    alpha_parameters,
    beta_prime,
    iteration_matrix,
    mass_matrix,
    solve_dynamic,
)
from piezoancf.solvers.newton import MAX_CUTS
from piezoancf.solvers.static import solve_static

# ----------------------------------------------------------------------------- helpers
ELASTIC = {"young": 1e7, "poisson": 0.0, "density": 1000.0}
STRIP = {"length": 1.0, "width": 0.1, "thickness": 0.01, "mesh": [8, 1]}
CLAMP = [{"at": {"x": 0.0}, "fix": "clamp"}]


def crossings(t: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Zero crossings of a sampled signal (linear interpolation between samples)."""
    i = np.flatnonzero(np.sign(s[:-1]) != np.sign(s[1:]))
    return t[i] - s[i] * (t[i + 1] - t[i]) / (s[i + 1] - s[i])


def period(t: np.ndarray, s: np.ndarray) -> float:
    c = crossings(t, s)
    assert c.size >= 3, "too few zero crossings to measure a period"
    return 2.0 * (c[-1] - c[0]) / (c.size - 1)


def free_k_m(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Dense K (electric unknowns condensed) and M over the free mechanical unknowns at the
    reference state; scenes here have no multipliers."""
    assert problem.n_mult == 0
    x = problem.reference_state()
    scales = problem.load_scales(0.0, 0.0)
    problem.prescribed(x, scales)
    _, jac = problem.residual_and_jacobian(x, np.zeros(0), scales)
    k = jac.toarray()
    e = problem.free_is_electric
    if e.any():
        k = k[~e][:, ~e] - k[~e][:, e] @ np.linalg.solve(k[e][:, e], k[e][:, ~e])
    mech = problem.free[~e]
    m = mass_matrix(problem)[mech][:, mech].toarray()
    return k, m


@functools.cache
def cantilever():
    """Elastic strip clamped at x = 0: the static tip-load deflection and the eigenmodes."""
    static = Problem(load_scene_dict({
        "material": ELASTIC, "plate": STRIP, "bc": CLAMP,
        "load": [{"kind": "edge_force", "at": {"x": 1.0}, "force": [0.0, 0.0, -1e-5]}]}))
    x_static = solve_static(static).steps[-1].x
    dyn = Problem(load_scene_dict({
        "analysis": "dynamic", "material": ELASTIC, "plate": STRIP, "bc": CLAMP,
        # no loads in the release: ask for bending explicitly (else the in-plane model)
        "effects": ["membrane", "bending", "inertia"],
        "probe": [{"name": "tip", "at": {"x": 1.0, "y": 0.05}, "quantities": ["uz"]}],
        "dynamic": {"t_end": 1.0, "dt": 0.1, "rho_inf": 1.0},
        "output": {"energy": True}}))
    assert dyn.n_full == static.n_full and np.array_equal(dyn.free, static.free)
    k, m = free_k_m(dyn)
    w2, modes = sla.eigh(k, m)
    return dyn, x_static, np.sqrt(np.abs(w2)), modes, m


def modal(problem: Problem, m: np.ndarray, mode: np.ndarray, xs, vs):
    """Modal coordinate η = φᵀ M (x − x_ref) and its rate, over the free unknowns."""
    x_ref = problem.reference_state()[problem.free]
    eta = np.array([mode @ m @ (x[problem.free] - x_ref) for x in xs])
    deta = np.array([mode @ m @ v[problem.free] for v in vs])
    return eta, deta


def pendulum(mesh=(2, 2), pin: bool = False, material="pvdf", length=0.3, dt=1e-3,
             t_end=0.02, rho_inf=1.0) -> Problem:
    corner = {"x": 0.0, "y": 0.0}
    data = {
        "analysis": "dynamic", "material": material,
        "plate": {"length": length, "width": length, "thickness": 1e-3, "mesh": list(mesh)},
        "load": [{"kind": "gravity", "g": [0.0, 0.0, -9.81]}],
        "dynamic": {"t_end": t_end, "dt": dt, "rho_inf": rho_inf},
        "output": {"energy": True},
    }
    if pin:
        data["bc"] = [{"at": corner, "fix": "pin"}]
    else:
        data["joint"] = [{"kind": "spherical", "at": corner}]
    return Problem(load_scene_dict(data))


# ----------------------------------------------------------------------------- parameters
@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 1.0])
def test_alpha_parameters_arnold_bruls(rho: float) -> None:
    """§7 closed forms; ρ∞ = 1 is the trapezoidal rule, and the amplification matrix of
    u'' + ω²u = 0 has spectral radius ρ∞ as ωh → ∞ (Chung–Hulbert/Arnold–Brüls)."""
    am, af, gamma, beta = alpha_parameters(rho)
    assert gamma == pytest.approx(0.5 - am + af)
    assert beta == pytest.approx(0.25 * (gamma + 0.5) ** 2)
    if rho == 1.0:
        assert (am, af, gamma, beta) == pytest.approx((0.5, 0.5, 0.5, 0.25))
    # amplification matrix on (q, h v, h² v̇, h² a) for ω h = 1e6
    omega_h = 1e6
    # unknowns at n+1: q, hv, h²v̇, h²a ; equations: Newmark ×2, α relation, equation of motion
    lhs = np.array([[1, 0, 0, -beta], [0, 1, 0, -gamma], [0, 0, -(1 - af), 1 - am],
                    [omega_h**2, 0, 1, 0]], dtype=float)
    rhs = np.array([[1, 1, 0, 0.5 - beta], [0, 1, 0, 1 - gamma], [0, 0, af, -am],
                    [0, 0, 0, 0]], dtype=float)
    amp = np.linalg.solve(lhs, rhs)
    # measured |ρ(A) − ρ∞| ≤ 1.0e-4 at ω h = 1e6 (0 for ρ∞ = 1)
    assert np.max(np.abs(np.linalg.eigvals(amp))) == pytest.approx(rho, abs=3e-4)


# ----------------------------------------------------------------------------- 1. period
def test_cantilever_period_matches_eigenvalue_and_converges_like_dt2() -> None:
    """Free vibration after releasing the static tip-load deflection (ρ∞ = 1).

    Expected: T1 = 2π/ω1 from scipy's eigh of (K, M) at the reference state. The tip uz
    period matches within 2 %; the period of the first modal coordinate (M-orthogonal
    projection, which removes the higher modes a tip load also excites) has an error
    shrinking like dt² (ratio > 3 on halving dt) and equal to the trapezoidal rule's closed
    form T_h/T = (ωh/2)/arctan(ωh/2) (ρ∞ = 1 is the trapezoidal rule on a linear system).
    """
    dyn, x_static, omega, modes, m = cantilever()
    t1 = 2 * np.pi / omega[0]
    # closed form for a slender cantilever: ω1 = 1.8751² √(EI/(ρA L⁴)), plate ν = 0
    ei = ELASTIC["young"] * STRIP["width"] * STRIP["thickness"] ** 3 / 12
    rho_a = ELASTIC["density"] * STRIP["width"] * STRIP["thickness"]
    # measured −2.2e-6 (the 8-element mesh's discretization error)
    assert omega[0] == pytest.approx(1.87510407**2 * np.sqrt(ei / rho_a), rel=7e-6)
    errors = []
    for n in (16, 32):
        h = t1 / n
        res = solve_dynamic(dyn, DynamicSettings(t_end=2 * t1, dt=h, rho_inf=1.0),
                            progress=False, x0=x_static)
        t = np.array(res.t)
        tip = np.array([p["tip"]["uz"] for p in res.probes])
        eta, _ = modal(dyn, m, modes[:, 0], res.x, res.v)
        # measured 9.6e-3 (n = 16), 4.1e-3 (n = 32): the higher modes in the tip signal
        assert period(t, tip) == pytest.approx(t1, rel=0.02)
        err = period(t, eta) / t1 - 1.0
        half = omega[0] * h / 2
        # measured 1.8e-3 (n = 16), 2.9e-3 (n = 32) relative to the closed form
        assert err == pytest.approx(half / np.arctan(half) - 1.0, rel=0.01)
        errors.append(err)
    # closed form ≈ (ω h)²/12: ratio 4 on halving dt; measured 3.97
    assert 3.8 < errors[0] / errors[1] < 4.1, f"period errors {errors}"


# ----------------------------------------------------------------------------- 3. damping
def test_rho_inf_damps_unresolved_mode_and_rho_one_conserves() -> None:
    """Initial state: static deflection plus a high mode with ω h ≫ 1 (from eigh of (K, M)).

    Closed form: the spectral radius at ω h → ∞ is ρ∞, so with ρ∞ = 0 the high mode's
    energy vanishes within a few steps, and the total energy drops by (at least ~) that
    mode's energy; with ρ∞ = 1 (trapezoidal, linear regime) both the mode's energy and the
    total energy are conserved."""
    dyn, x_static, omega, modes, m = cantilever()
    t1 = 2 * np.pi / omega[0]
    h = t1 / 16
    k = int(np.searchsorted(omega, 200.0 / h))  # a mode with ω h ≈ 200
    assert omega[k] * h > 100
    x0 = x_static.copy()
    e_static = dyn.energies(x_static)["elastic"]
    x0[dyn.free] += modes[:, k] * np.sqrt(2 * e_static) / omega[k]  # as much energy again
    def high_energy(xs, vs):
        eta, deta = modal(dyn, m, modes[:, k], xs, vs)
        return 0.5 * (deta**2 + omega[k] ** 2 * eta**2)

    e_high0 = high_energy([x0], [np.zeros_like(x0)])[0]
    out = {}
    for rho in (0.0, 1.0):
        # checks off: with ρ∞ < 1 the first step overshoots on this unresolved mode (1300×
        # the initial energy at ρ∞ = 0, gone by the second step), which is what a run's
        # energy audit flags (test_energy_audit_*); this test studies the integrator itself,
        # so with full Newton (modified Newton's refreshes follow the machine's measured
        # costs, and its answers differ at the Newton tolerance's level)
        res = solve_dynamic(dyn, DynamicSettings(t_end=20 * h, dt=h, rho_inf=rho),
                            progress=False, x0=x0, checks=False, newton="full")
        total = np.array(res.energy["total"])
        out[rho] = (total, high_energy(res.x, res.v))
    total1, high1 = out[1.0]
    total0, high0 = out[0.0]
    e0 = total1[0]
    # half of the energy is in mode k (measured 5.6e-8 off: the static state's own mode-k part)
    assert e_high0 == pytest.approx(0.5 * e0, rel=2e-7)
    # measured 5.1e-7 (modified Newton: 4.2e-7 to 7.4e-7 over refresh costs of 0 to 1000
    # iterations): the Newton tolerance's level on this 4e-10 J vibration (increments
    # ≤ 1e-10 of the strip's length) and the strip's geometric nonlinearity
    assert np.max(np.abs(total1 - e0)) < 1.5e-6 * e0, "rho_inf = 1 must conserve energy"
    assert np.max(np.abs(high1 - e_high0)) < 1.3e-6 * e_high0  # measured 4.3e-7
    # measured 1.5e-25 after 20 steps: the mode's amplitude at the Newton tolerance (4e-13)
    assert high0[-1] < 1e-24 * e_high0, "rho_inf = 0 must annihilate the unresolved mode"
    # the whole high mode is lost, and ρ∞ = 0 damps the resolved modes a little too
    # (measured loss 1.264 e_high0)
    assert 1.0 * e_high0 < e0 - total0[-1] < 1.3 * e_high0


# ----------------------------------------------------------------------------- 2. order
def test_second_order_convergence_coupled_with_joint() -> None:
    """Coupled plate (electric unknowns, open circuit) on a spherical joint at a corner,
    driven by a smooth surface charge q(t) = Q(1 − cos 2πft) (zero value and slope at t = 0).

    The model material is PVDF's piezoelectric constants with a soft, heavy body
    (E = 2e7 Pa, ρ = 1.78e6 kg/m³): the whole spectrum of the 2×2 mesh is then within reach
    of the time steps, so the solution is smooth on the step scale (with real PVDF the
    membrane modes, ~1e5 rad/s, are unresolved at any affordable dt and no order can be
    observed). Reference: the same problem with dt/8 of the finest step (T/512). The
    observed order of the final-time error is ≥ 1.8 for positions and potentials.
    """
    q, f, t_end, rho = 0.05, 10.0, 0.02, 0.9
    material = {"young": 2e7, "poisson": 0.29, "density": 1.78e6, "d31": 23e-12,
                "d32": 3e-12, "d33": -33e-12, "rel_permittivity": 12}
    problem = Problem(load_scene_dict({
        "analysis": "dynamic", "material": material,
        "effects": ["membrane", "bending", "piezo", "dielectric", "inertia"],
        "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": [2, 2]},
        "joint": [{"kind": "spherical", "at": {"x": 0.0, "y": 0.0}}],
        "load": [{"kind": "surface_charge", "value": q, "region": "all"},
                 {"kind": "surface_charge", "amplitude": q, "frequency": f,
                  "phase": -np.pi / 2, "region": "all"}],
        "probe": [{"name": "C", "at": {"x": 0.1, "y": 0.1}, "quantities": ["ux", "phi"]}],
        "dynamic": {"t_end": t_end, "dt": t_end / 8, "rho_inf": rho}}))
    counts = problem.unknown_counts()
    assert counts["electrical"] > 0 and counts["multipliers"] == 3
    ref = solve_dynamic(problem, DynamicSettings(t_end, t_end / 512, rho), progress=False)
    mech = problem.free[~problem.free_is_electric]
    elec = problem.free[problem.free_is_electric]
    x_ref = ref.x[-1]
    u_scale = np.max(np.abs(x_ref[mech] - problem.reference_state()[mech]))
    err_q, err_phi = [], []
    for n in (16, 32, 64):
        res = solve_dynamic(problem, DynamicSettings(t_end, t_end / n, rho), progress=False)
        assert res.t[-1] == pytest.approx(t_end)
        err_q.append(np.max(np.abs(res.x[-1][mech] - x_ref[mech])) / u_scale)
        err_phi.append(np.max(np.abs(res.x[-1][elec] - x_ref[elec])))
    order_q = np.log2(np.array(err_q[:-1]) / np.array(err_q[1:]))
    order_phi = np.log2(np.array(err_phi[:-1]) / np.array(err_phi[1:]))
    msg = f"errors q {err_q}, phi {err_phi}; orders q {order_q}, phi {order_phi}"
    # measured orders 1.93, 2.03 (q) and 1.93, 2.04 (φ); final error 4.5e-4
    assert np.all((order_q >= 1.8) & (order_q <= 2.2)), msg
    assert np.all((order_phi >= 1.8) & (order_phi <= 2.2)), msg
    assert err_q[-1] < 1e-3, msg


# ----------------------------------------------------------------------------- 4. energy
def test_pendulum_energy_conserved_rho_one() -> None:
    """paper-4.4 (PVDF pendulum, open circuit) on a 3×3 mesh for 0.3 s, dt = 1e-3, ρ∞ = 1.

    FORMULATION §8: T + V_g + U + U_e is conserved (no dissipation, fixed joint); with V_g
    from the initial position the initial total is 0. Drift scale: m g L (weight × plate
    size), here 0.4715 J. Bound: 7e-5 m g L (measured 2.40e-5, the same to 1e-12 with the
    superlu and banded solvers), and the motion is not trivial (the kinetic energy reaches
    > 50 % of m g L; measured 0.71)."""
    scene = load_scene_file("paper-4.4", ["plate.mesh=[3,3]", "dynamic.t_end=0.3"])
    problem = Problem(scene)
    res = solve_dynamic(problem, progress=False)
    plate, mat = scene.plate, scene.material
    mgl = mat.density * plate.thickness * plate.length * plate.width * 9.81 * plate.length
    total = np.array(res.energy["total"])
    assert res.energy["gravity"][0] == 0.0
    assert abs(total[0]) < 1e-12 * mgl
    assert max(res.energy["kinetic"]) > 0.5 * mgl
    drift = np.max(np.abs(total - total[0])) / mgl
    assert drift < 7e-5, f"energy drift {drift:.3e} of m g L = {mgl:.4f} J"
    # the probe and energies are recorded at every output step
    assert len(res.t) == len(res.probes) == len(total) == 301
    assert set(res.energy) == {"kinetic", "gravity", "elastic", "electric", "total"}


# ----------------------------------------------------------------------------- 5. 4.3
def test_paper_4_3_quasi_static_amplitude() -> None:
    """paper-4.3: 10 Hz is far below the lowest in-plane eigenfrequency (eigh of (K, M) of
    the in-plane model), so the response is quasi-static: the u_x amplitude at A equals the
    static solution at 10 kV (solve_static of the same scene made static) within 2.5e-4,
    about 3× the dynamic amplification 1/(1 − (f/f1)²) − 1 = 8e-5 (closed form, single
    mode)."""
    path = resolve_scene_path("paper-4.3")
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    dyn = Problem(load_scene_dict(data))
    assert dyn.plan.in_plane
    k, m = free_k_m(dyn)
    f1 = np.sqrt(sla.eigh(k, m, eigvals_only=True, subset_by_index=[0, 0])[0]) / (2 * np.pi)
    f_drive = data["load"][0]["frequency"]
    assert f1 > 100 * f_drive, f"lowest in-plane eigenfrequency {f1:.1f} Hz"  # 1114 Hz
    assert 1 / (1 - (f_drive / f1) ** 2) - 1 < 1e-4  # 8.05e-5

    static_data = copy.deepcopy(data)
    static_data["analysis"] = "static"
    del static_data["dynamic"]
    static_data["load"][0] = {"kind": "voltage", "value": data["load"][0]["amplitude"],
                              "region": "all"}
    static = Problem(load_scene_dict(static_data))
    x_static = solve_static(static).steps[-1].x
    ux_static = static.probe_values(x_static)["A"]["ux"]

    res = solve_dynamic(dyn, progress=False)
    ux = np.array([p["A"]["ux"] for p in res.probes])
    # measured 1.1e-5: within ~3× the single-mode amplification (8.05e-5)
    assert np.max(np.abs(ux)) == pytest.approx(abs(ux_static), rel=2.5e-4)
    t = np.array(res.t)
    at_peak = ux[np.argmin(np.abs(t - 0.025))]  # V = +10 kV at t = 1/(4 f)
    assert at_peak == pytest.approx(ux_static, rel=6e-4)  # measured −1.9e-4


# ----------------------------------------------------------------------------- 6. scaling
def test_newton_bounded_for_tiny_steps_and_scaling_keeps_condition() -> None:
    """Pendulum with the multiplier joint: Newton converges in a bounded number of
    iterations for dt from 1e-2 down to 1e-7 (no cuts). Condition numbers of the dense
    iteration matrix (mechanical 1×1 pendulum): unscaled they grow like dt⁻⁴ (Bottasso et
    al. 2008: (q,q) block ~ 1/h², Φ_q ~ 1), the scaled ones stay bounded."""
    problem = pendulum(mesh=(2, 2))
    modified_iterations: list[int] = []
    for dt in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
        # full Newton: the bound is about the iteration matrix, not the reuse policy
        res = solve_dynamic(problem, DynamicSettings(t_end=3 * dt, dt=dt, rho_inf=0.9),
                            progress=False, newton="full")
        assert res.converged and res.cuts == 0
        assert res.max_iterations <= 6, f"dt = {dt:g}: {res.step_iterations}"
        modified = solve_dynamic(problem, DynamicSettings(t_end=3 * dt, dt=dt, rho_inf=0.9),
                                 progress=False)
        assert modified.converged and modified.cuts == 0
        modified_iterations.append(modified.max_iterations)
        # both variants converge to the same states, to the Newton tolerance (increments
        # ≤ 1e-10 of the plate size: the bound; measured ≤ 1.9e-12 of it, at dt = 1e-2)
        np.testing.assert_allclose(problem.nodal(modified.x[-1])[0], problem.nodal(res.x[-1])[0],
                                   rtol=0, atol=1e-10 * 0.3)
    # the scaled iteration matrix keeps modified Newton as cheap at 1e-7 as at 1e-2
    assert modified_iterations[-1] <= modified_iterations[0], modified_iterations

    mech = pendulum(mesh=(1, 1), material={"young": 2e9, "poisson": 0.29, "density": 1780})
    x = mech.reference_state()
    lam = np.zeros(mech.n_mult)
    scales = mech.load_scales(1.0, 0.0)
    dts = np.array([1e-5, 1e-6, 1e-7])
    raw, scaled = [], []
    for dt in dts:
        bp = beta_prime(1.0, dt)
        raw.append(np.linalg.cond(iteration_matrix(mech, x, lam, scales, bp, False).toarray()))
        scaled.append(np.linalg.cond(iteration_matrix(mech, x, lam, scales, bp).toarray()))
    slope = -np.polyfit(np.log(dts), np.log(raw), 1)[0]
    msg = f"dt {dts}: unscaled cond {np.array(raw)}, scaled cond {np.array(scaled)}"
    assert 3.9 < slope < 4.1, msg  # measured 4.001 (kept wider: SVD of cond ~1e25, below)
    # measured 7.83e5 at every dt (ratio 1 + 1.7e-5); raw / scaled 1.2e19 at 1e-7
    assert max(scaled) < 2.5e6 and max(scaled) / min(scaled) < 1.0001, msg
    # ~100× margin: the SVD of a matrix with cond ~1e25 depends on the LAPACK build
    assert raw[-1] > 1e17 * scaled[-1], msg


def test_scaled_coupled_iteration_matrix_is_symmetric_and_solves_the_same() -> None:
    """The scaled Newton matrix S J S of a coupled pendulum with a joint (paper-4.4 at 3×3)
    is symmetric, so the symmetric factorizations take it (the one-sided Bottasso scaling,
    mechanical rows by 1/β', is not), and S (S J S)⁻¹ S r equals J⁻¹ r from a dense solve
    of the unscaled, Jacobi-scaled matrix."""
    problem = Problem(load_scene_file("paper-4.4", ["plate.mesh=[3,3]"]))
    assert problem.electric and problem.n_mult == 3
    scales = problem.load_scales(1.0, 0.0)
    x = problem.prescribed(problem.reference_state(), scales)
    x[problem.free] += 1e-4 * np.sin(np.arange(problem.free.size))
    lam = np.zeros(problem.n_mult)
    for dt in (1e-3, 1e-6):
        bp = beta_prime(0.9, dt)
        raw = iteration_matrix(problem, x, lam, scales, bp, scaled=False).toarray()
        scaled = iteration_matrix(problem, x, lam, scales, bp).toarray()
        assert np.max(np.abs(scaled - scaled.T)) <= 1e-14 * np.max(np.abs(scaled))
        row, col = _scaling(problem, bp)
        r = np.cos(np.arange(raw.shape[0]))
        got = col * np.linalg.solve(scaled, row * r)
        diag = np.abs(np.diag(raw))
        d = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))
        expected = d * np.linalg.solve(d[:, None] * raw * d[None, :], d * r)
        # round-off × cond (~1e15 for the dense matrices): measured 6.5e-13, 1.3e-13
        assert np.linalg.norm(got - expected) <= 1e-11 * np.linalg.norm(expected)


# ----------------------------------------------------------------------------- 7. pin
def test_joint_by_multiplier_equals_joint_by_elimination() -> None:
    """The pendulum with [[joint]] (Lagrange multipliers) and with a pinned corner
    ([[bc]] fix = "pin", elimination) are the same physics: positions agree to 1e-11 of
    the displacement, potentials to 1e-10 of |φ| (measured 2.9e-13 and 7.3e-12). Both
    with full Newton, which converges each step far below its tolerance: modified Newton
    stops within it, and where it refreshes follows its measured costs, so the two runs'
    Newton errors, within the tolerance each step, add up differently from run to run
    (measured 5e-9 to 1.6e-8 of |φ| after 30 steps).

    The multipliers are the joint's force on the plate's corner with a minus sign (the
    residual carries + λ at the joint's coordinates): summed over all position coordinates
    the internal forces cancel (translation invariance), so the momentum balance of the
    whole plate is m a_cm = m g − λ. Oracle: the centre of mass of the plate, integrated
    here from the position field by quadrature, differenced in time. With ρ∞ = 1
    (trapezoidal: x_{n+1} − 2 x_n + x_{n−1} = h² (v̇_{n+1} + 2 v̇_n + v̇_{n−1})/4, and at
    the consistent start from rest x_1 − x_0 = h² (v̇_0 + v̇_1)/4) this holds exactly for
    the stored λ, to round-off; the plain central difference gives λ_n within O(h²)."""
    t_end = 0.03
    joint = pendulum(t_end=t_end)
    a = solve_dynamic(joint, progress=False, newton="full")
    pinned = pendulum(t_end=t_end, pin=True)
    b = solve_dynamic(pinned, progress=False, newton="full")
    assert pinned.n_mult == 0
    (q_a, phi_a), (q_b, phi_b) = joint.nodal(a.x[-1]), pinned.nodal(b.x[-1])
    q_ref, _ = pinned.nodal(pinned.reference_state())
    disp = np.max(np.abs(q_b - q_ref))
    assert disp > 1e-2  # 0.035 m of fall at t = 0.03 s
    assert np.max(np.abs(q_a - q_b)) < 1e-11 * disp  # measured 2.9e-13
    assert np.max(np.abs(phi_a - phi_b)) < 1e-10 * np.max(np.abs(phi_b))  # measured 7.3e-12
    mass = plate_mass(joint)
    mgl = mass * 9.81 * joint.scene.plate.length
    # measured 2.0e-16 m g L
    assert np.allclose(a.energy["total"], b.energy["total"], rtol=0, atol=1e-14 * mgl)

    # the multipliers against the momentum balance of the centre of mass
    assert a.rho_inf == 1.0
    h, weight = a.dt, mass * np.array([0.0, 0.0, -9.81])  # gravity force m g
    lam = np.array(a.lam)
    xc, acc = centre_accelerations(joint, a.t, a.x)
    smoothed = (lam[2:] + 2.0 * lam[1:-1] + lam[:-2]) / 4.0
    start = 0.5 * (lam[0] + lam[1])
    start_expected = weight - 2.0 * mass * (xc[1] - xc[0]) / h**2
    g_force = mass * 9.81
    msg = f"λ {lam[:4]}, expected {(weight - mass * acc)[:3]}"
    # round-off: x_cm ≈ 0.15 m to ~1e-16 m, differenced over h² = 1e-6 s², gives ~4e-11 m g;
    # measured 8.9e-11 m g (interior) and 6.7e-11 m g (start); λ itself is ~0.1 m g
    assert np.max(np.abs(smoothed - (weight - mass * acc))) <= 1e-9 * g_force, msg
    assert np.max(np.abs(start - start_expected)) <= 1e-9 * g_force, msg
    # λ_n itself: the O(h²) of the central difference, measured 3.8e-3 of max |λ|
    assert np.max(np.abs(lam[1:-1] - (weight - mass * acc))) <= 1e-2 * np.max(np.abs(lam)), msg
    # the joint holds up a real share of the weight (λ_z < 0: its force on the plate is up)
    # and the share grows as the plate bends (measured −0.005 N at release, −0.15 N at 0.03 s)
    assert np.all(lam[1:, 2] < 0.0) and lam[-1, 2] < 10 * lam[0, 2] < 0.0, msg


# ----------------------------------------------------------------------------- failures
def test_step_cutting_recovers_to_the_grid(monkeypatch) -> None:
    """A step that fails is halved locally and the integration comes back to the grid;
    the solution agrees with the uncut one to the integrator's accuracy."""
    problem = pendulum(mesh=(2, 2), t_end=0.005)
    plain = solve_dynamic(problem, progress=False)
    original = _Integrator.step
    dt = problem.scene.dynamic.dt

    def flaky(self, state, t_new, h):
        if abs(t_new - 3 * dt) < 1e-12 and h > dt / 3:  # only a quarter step reaches 3 dt
            raise _NewtonFailed("injected failure")
        return original(self, state, t_new, h)

    monkeypatch.setattr(_Integrator, "step", flaky)
    cut = solve_dynamic(problem, progress=False)
    assert cut.cuts == 2 and cut.converged
    assert np.allclose(cut.t, plain.t, rtol=0, atol=1e-15)
    # each field against its own scale: positions to 8e-3 of the displacement (measured
    # 2.8e-3; the uncut run's own error against dt/4 is 1.6e-2), potentials to 2.5e-3 of
    # |φ| (measured 7.3e-4)
    (q_cut, phi_cut), (q_plain, phi_plain) = problem.nodal(cut.x[-1]), problem.nodal(plain.x[-1])
    disp = np.max(np.abs(q_plain - problem.nodal(problem.reference_state())[0]))
    assert np.max(np.abs(q_cut - q_plain)) < 8e-3 * disp
    assert np.max(np.abs(phi_cut - phi_plain)) < 2.5e-3 * np.max(np.abs(phi_plain))


def test_failure_raises_solve_error_after_passing_finished_steps(monkeypatch) -> None:
    problem = pendulum(mesh=(1, 1), t_end=0.01)
    original = _Integrator.step
    dt = problem.scene.dynamic.dt

    def broken(self, state, t_new, h):
        if t_new > 3 * dt + 1e-12:
            raise _NewtonFailed("injected failure")
        return original(self, state, t_new, h)

    monkeypatch.setattr(_Integrator, "step", broken)
    seen = []
    with pytest.raises(SolveError) as info:
        solve_dynamic(problem, on_step=seen.append, progress=False)
    assert [s.index for s in seen] == [0, 1, 2, 3]  # the consistent start, then each step
    assert "t = 0.003 s to 0.004 s" in str(info.value) and "injected failure" in str(info.value)
    assert f"{MAX_CUTS} halvings" in str(info.value)
    assert info.value.result.steps == 3
