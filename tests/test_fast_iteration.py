"""A dynamic step's single calls into the C helpers against the general numpy routes they
replace: a Newton iteration's residual and move (``pz_residual``, ``pz_newmark_move``: the
same residuals, states, units and stopping decisions, and the same dynamic runs) and the
per-step element check (``pz_gauss_normals``, ``pz_inverted_points``)."""

from __future__ import annotations

import numpy as np
import pytest

from piezoancf.fem import kernels
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_dict, load_scene_file
from piezoancf.solvers import genalpha, newton
from piezoancf.solvers.genalpha import solve_dynamic


def c_helpers_or_skip() -> None:
    if kernels.c_helpers() is None:
        pytest.skip("the C helpers are not built: the numpy routes only")


def pendulum(mesh: tuple[int, int] = (3, 3), t_end: float = 0.02) -> Problem:
    """A steel plate pendulum on a spherical joint (mechanical only)."""
    data = {
        "analysis": "dynamic",
        "material": {"young": 1e6, "poisson": 0.3, "density": 7810.0},
        "plate": {"length": 0.3, "width": 0.3, "thickness": 0.01, "mesh": list(mesh)},
        "load": [{"kind": "gravity", "g": [0.0, 0.0, -9.81]}],
        "joint": [{"kind": "spherical", "at": {"x": 0.0, "y": 0.0}}],
        "dynamic": {"t_end": t_end, "dt": 1e-3, "rho_inf": 0.9},
    }
    return Problem(load_scene_dict(data))


def coupled_pendulum(t_end: float = 0.02) -> Problem:
    """paper-4.4 at 3×3: the coupled kernel, the potentials as unknowns, a joint."""
    return Problem(load_scene_file("paper-4.4", ["plate.mesh=[3, 3]",
                                                 f"dynamic.t_end={t_end}"]))


def harvester(t_end: float = 0.01) -> Problem:
    """harvester-bimorph: a laminate kernel over two potential fields, electrodes (ties),
    Rayleigh damping and a resistor (the circuit's charge), base excitation."""
    return Problem(load_scene_file("harvester-bimorph", [f"dynamic.t_end={t_end}"]))


def deformed_state(problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A state away from the reference (every free coordinate moved, potentials of a few
    volts), multipliers and a v̇ that are not zero."""
    rng = np.random.default_rng(7)
    x = problem.reference_state()
    moved = rng.normal(size=problem.free.size)
    x[problem.free] += np.where(problem.free_is_electric, 3.0 * moved, 1e-3 * moved)
    lam = rng.normal(size=problem.n_mult)
    vdot = rng.normal(size=problem.n_full)
    return x, lam, vdot


@pytest.mark.parametrize("make", [pendulum, coupled_pendulum, harvester],
                         ids=["mechanical", "coupled", "tied"])
def test_residual_in_one_call_is_the_general_route(make) -> None:
    """R and the full force vector by ``pz_residual`` against the general route (numpy's
    gather, the kernel wrapper, the force sum, the loads in Python), with and without the
    inertia, at a deformed state: equal to round-off."""
    c_helpers_or_skip()
    problem = make()
    assert problem._fast_residual is not None
    x, lam, vdot = deformed_state(problem)
    scales = problem.load_scales(1.0, 0.0)
    for inertia in (None, vdot):
        fast, _ = problem.residual_and_jacobian(x, lam, scales, want_k=False, inertia=inertia)
        fast_full = problem._last_full_force
        kept, problem._fast_residual = problem._fast_residual, None
        general, _ = problem.residual_and_jacobian(x, lam, scales, want_k=False,
                                                   inertia=inertia)
        problem._fast_residual = kept
        size = np.max(np.abs(general))
        assert np.max(np.abs(fast - general)) <= 1e-13 * size
        assert np.max(np.abs(fast_full - problem._last_full_force)) <= 1e-13 * size


def bimorph() -> Problem:
    """The series PVDF bimorph: one laminate kernel over two potential fields (static)."""
    return Problem(load_scene_file("bimorph-actuator", []))


@pytest.mark.parametrize("make", [bimorph], ids=["laminate"])
def test_residual_in_one_call_on_a_laminate(make) -> None:
    """The same on a two-layer section's laminate kernel (e_E: both layers' potentials)."""
    test_residual_in_one_call_is_the_general_route(make)


@pytest.mark.parametrize("make", [pendulum, coupled_pendulum, bimorph, harvester],
                         ids=["mechanical", "coupled", "laminate", "device"])
def test_energies_in_one_call_are_the_kernels_one_by_one(make) -> None:
    """The energy audit's parts by ``pz_energies`` (e_P gathered once, every kernel's
    energy in one call) against each kernel called through its wrapper on the gathered
    coordinates, effect by effect, at a deformed state: equal to round-off (the sums'
    order differs), and the kernels' call counts the same."""
    c_helpers_or_skip()
    problem = make()
    assert problem._energy_plan is not None
    x, _, _ = deformed_state(problem)
    calls = {name: k.calls for name, k in problem.backend.kernels.items()}
    fast: dict[str, float] = {}
    problem.element_arrays(x, want_k=False, energies=fast)
    counted = {name: k.calls - calls[name] for name, k in problem.backend.kernels.items()}
    slow: dict[str, float] = {}
    ep = x[problem.mech_dofs]
    for call in problem.calls:
        w, _, _ = problem.backend[call.kernel].element(
            problem.rule.tab, problem.rule.wq, call.params, ep,
            problem._element_potentials(x, call, slice(None)), False, False)
        slow[call.effect] = slow.get(call.effect, 0.0) + float(np.sum(w))
    assert fast.keys() == slow.keys() and len(slow) >= 2
    scale = max(abs(v) for v in slow.values())
    for effect, value in slow.items():
        assert abs(fast[effect] - value) <= 1e-13 * scale, effect
    assert counted == {name: k.calls - calls[name] - counted[name]
                       for name, k in problem.backend.kernels.items()}
    # a non-finite coordinate: the same kernel and element named as the one-by-one route's
    dof = problem.mech_dofs[problem.mesh.n_elements - 1, 4]
    x[dof] = np.nan
    first = int(np.flatnonzero((problem.mech_dofs == dof).any(axis=1))[0])  # shared node
    with pytest.raises(kernels.KernelError) as fast_error:
        problem.element_arrays(x, want_k=False, energies={})
    with pytest.raises(kernels.KernelError) as slow_error:
        for call in problem.calls:
            problem.backend[call.kernel].element(
                problem.rule.tab, problem.rule.wq, call.params, x[problem.mech_dofs],
                problem._element_potentials(x, call, slice(None)), False, False)
    assert (fast_error.value.effect, fast_error.value.element) == \
        (slow_error.value.effect, slow_error.value.element) == \
        (problem.calls[0].kernel, first)


def test_residual_in_one_call_only_where_it_applies() -> None:
    """Problems the helper does not cover keep the general route: the numpy kernels, and
    an edge moment (a kernel on the edge elements besides the plate's)."""
    c_helpers_or_skip()
    assert pendulum()._fast_residual is not None
    assert Problem(load_scene_file("hard-rollup", []))._fast_residual is None
    data = {
        "analysis": "dynamic",
        "material": {"young": 1e6, "poisson": 0.3, "density": 7810.0},
        "plate": {"length": 0.3, "width": 0.3, "thickness": 0.01, "mesh": [2, 2]},
        "load": [{"kind": "gravity", "g": [0.0, 0.0, -9.81]}],
        "dynamic": {"t_end": 0.01, "dt": 1e-3},
    }
    assert Problem(load_scene_dict(data), "python")._fast_residual is None


@pytest.mark.parametrize("make", [pendulum, coupled_pendulum, harvester],
                         ids=["mechanical", "coupled", "tied"])
def test_newmark_move_in_one_call_is_the_numpy_route(make) -> None:
    """A step's move by ``pz_newmark_move`` against the numpy route: x, v, v̇, λ (the
    electrodes' tied potentials from their masters) and the fields' units at the new
    iterate (potentials by |φ|, multipliers by |λ|) to round-off, and the stopping test's
    decision the same on both sides of the tolerance."""
    c_helpers_or_skip()
    problem = make()
    integ = genalpha._Integrator(problem, 0.9, 1e-10, 20, genalpha.DynamicResult())
    assert integ.fast_move is not None
    x, lam, _ = deformed_state(problem)
    v = np.random.default_rng(3).normal(size=problem.n_full)
    h = 1e-3
    am, af, gamma, beta = integ.alpha_m, integ.alpha_f, integ.gamma, integ.beta
    bp, gp = (1.0 - am) / (h * h * beta * (1.0 - af)), gamma / (h * beta)
    y = np.random.default_rng(5).normal(size=problem.n_unknowns) * 1e-4
    fast = genalpha._Step(integ, x, v, lam, problem.load_scales(1.0, h), bp, gp)
    slow = genalpha._Step(integ, x, v, lam, problem.load_scales(1.0, h), bp, gp)
    slow._mover = None
    for alpha in (1.0, 0.25):
        fast.move(y, alpha)
        slow.move(y, alpha)
        for a, b in ((fast.x, slow.x), (fast.v, slow.v), (fast.vdot, slow.vdot),
                     (fast.lam, slow.lam), (fast.increment_scales(), slow.increment_scales())):
            assert np.max(np.abs(a - b), initial=0.0) <= \
                1e-14 * max(np.max(np.abs(b), initial=0.0), 1.0)
    slow.move(y, 1.0)  # the units where the full step leads
    tol = float(np.max(np.abs(y) / slow.increment_scales()))  # the largest share
    for t, expected in ((tol * (1 + 1e-9), True), (tol * (1 - 1e-9), False)):
        assert fast.move_and_test(y, t) is expected
        assert newton._move_and_test(slow, y, t) is expected  # moved, then numpy's test
    y[0] = np.nan
    assert fast.move_and_test(y, 1e300) is False


def same_costs(monkeypatch) -> None:
    """Both routes decide by the same costs (a refresh 12 iterations): each measures its
    own, and the C loop's iteration is the cheaper, so it keeps factorizations longer."""
    monkeypatch.setattr(newton, "measure_costs", lambda system: newton.NewtonCosts(1.0, 12.0))


@pytest.mark.parametrize("make", [pendulum, coupled_pendulum], ids=["mechanical", "coupled"])
def test_a_run_with_the_single_calls_is_the_run_without(make, monkeypatch) -> None:
    """20 steps with both helpers against the same run on the general routes, deciding by
    the same costs: the same states to the Newton tolerance (1e-10 per field; measured
    4e-13; the helpers fuse multiply-adds the numpy route rounds twice, so an increment at
    the tolerance can take one iteration more on one side) and the same work within a
    tenth."""
    c_helpers_or_skip()
    runs = {}
    for fast in (True, False):
        problem = make()
        same_costs(monkeypatch)
        if not fast:
            problem._fast_residual = None
            monkeypatch.setattr(genalpha._Integrator, "_make_fast_move", lambda self: None)
        runs[fast] = solve_dynamic(problem, progress=False)
        monkeypatch.undo()
    a, b = runs[True], runs[False]
    assert abs(a.newton_iterations - b.newton_iterations) <= 0.1 * b.newton_iterations
    problem = make()
    units = problem.increment_scales(problem.reference_state(), np.zeros(problem.n_mult))
    for xa, xb in zip(a.x, b.x, strict=True):
        gap = np.abs(xa - xb)[problem.free] / units[:problem.free.size]
        assert gap.max() <= 1e-10  # the Newton tolerance, in the fields' units


def test_gauss_normals_and_the_inverted_test_in_c_and_numpy(monkeypatch) -> None:
    """The per-step element check's two C calls (``pz_gauss_normals``,
    ``pz_inverted_points``) against the numpy routes: the normals at a deformed state to
    round-off, no element inverted there, and a collapsed point (n scaled to 1e-4 of
    itself), a folded one (n against the previous n) and a NaN each named by both routes
    with the same message."""
    c_helpers_or_skip()
    from piezoancf.solvers import checks

    problem = pendulum((3, 3))
    x, _, _ = deformed_state(problem)
    fast = checks.gauss_normals(problem, x)
    monkeypatch.setattr(checks, "c_helpers", lambda: None)
    slow = checks.gauss_normals(problem, x)
    monkeypatch.undo()
    assert fast.shape == slow.shape == (9, problem.rule.tab.shape[0], 3)
    assert np.max(np.abs(fast - slow)) <= 1e-14 * np.max(np.abs(slow))
    cases = {"none": (fast, fast.copy())}
    collapsed = fast.copy()
    collapsed[4, 2] *= 1e-4
    folded_prev = fast.copy()
    folded_prev[7, 0] *= -1.0
    nan = fast.copy()
    nan[1, 3, 0] = np.nan
    cases.update(collapsed=(collapsed, fast), folded=(fast, folded_prev), nan=(nan, fast))
    for name, normals in cases.items():
        message = checks.inverted_element(problem, x, x, normals=normals)
        monkeypatch.setattr(checks, "c_helpers", lambda: None)
        assert checks.inverted_element(problem, x, x, normals=normals) == message
        monkeypatch.undo()
        assert (message is None) == (name == "none")
        if message is not None:
            element = {"collapsed": 4, "folded": 7, "nan": 1}[name]
            assert message.startswith(f"element {element} ")


def kept_loop_route(monkeypatch, kept: bool) -> None:
    """The next run decides by ``same_costs``, with the kept loop in C or (``kept`` False)
    Newton's own loop, the C residual and move still on."""
    same_costs(monkeypatch)
    if not kept:
        monkeypatch.setattr(genalpha._Integrator, "_make_fast_kept", lambda self: None)


@pytest.mark.parametrize("make", [pendulum, coupled_pendulum, harvester],
                         ids=["mechanical", "coupled", "device"])
def test_the_kept_loop_in_c_is_newtons_loop(make, monkeypatch) -> None:
    """``pz_kept_iterations`` against Newton's Python loop over the same C residual, move
    and solve: the same iterations in every step and the same states to round-off (the
    two routes differ only in the residual norm's summation order, BLAS against a loop,
    and on the harvester in how the damping and the resistor's terms are summed: the
    step's affine terms in C, ``_Step.evaluate``'s sparse products in Python). On the
    coupled pendulum and the harvester the run refreshes its factorization (the loop
    hands those iterations back) and keeps it over steps."""
    c_helpers_or_skip()
    runs = {}
    for kept in (True, False):
        problem = make(t_end=0.05)
        kept_loop_route(monkeypatch, kept)
        integ_check = genalpha._Integrator(problem, 0.9, 1e-10, 20, genalpha.DynamicResult())
        assert (integ_check.fast_kept is not None) is kept
        runs[kept] = solve_dynamic(problem, progress=False)
        monkeypatch.undo()
    a, b = runs[True], runs[False]
    assert a.step_iterations == b.step_iterations
    assert a.linear_backends == b.linear_backends  # the same refreshes
    assert sum(a.linear_backends.values()) > 2  # refreshed within the run
    if make is not harvester:
        for xa, xb in zip(a.x, b.x, strict=True):
            assert np.allclose(xa, xb, rtol=1e-13, atol=1e-15)
        return
    # the harvester's two sums of the resistor's charge round apart, and the charge carries
    # that from step to step (measured: bit for bit over 100 steps, then 5e-12 of |φ| at
    # step 400): in the fields' units (Newton's, tolerance 1e-10) they agree to 2e-15
    problem = make()
    units = problem.increment_scales(problem.reference_state(), np.zeros(problem.n_mult))
    for xa, xb in zip(a.x, b.x, strict=True):
        assert np.max(np.abs(xa - xb)[problem.free] / units[:problem.free.size]) <= 1e-13


def test_the_affine_terms_are_what_the_step_adds() -> None:
    """The C loop's damping and resistor terms, E [x; v] + b (``affine_terms``), against
    what ``_Step.evaluate`` adds by its own route (C over the unknowns' velocities, the
    circuit's force reduced onto the unknowns) at a state away from the reference: equal
    to round-off, and E's position block is the Newton matrix's resistor term −k Aᵀ G A
    on the unknowns (``step_jacobian_terms`` less γ' C)."""
    c_helpers_or_skip()
    problem = harvester()
    integ = genalpha._Integrator(problem, 1.0, 1e-10, 20, genalpha.DynamicResult())
    assert integ.damping is not None and integ.circuit is not None
    state = integ.start(problem.reference_state(), np.zeros(problem.n_full), 0.0)
    c_n = state[5].copy()
    c_n[: 3 * integ.circuit.n_r] = [2e-9, 1e-6, -3e-4]  # s, ṡ, a of a charging resistor
    h = problem.scene.dynamic.dt
    c_base, c_k, _ = integ.circuit.predict(c_n, h)
    x, _, _ = deformed_state(problem)
    v = np.random.default_rng(11).normal(size=problem.n_full) * 1e-2
    gp = integ.gamma / (h * integ.beta)
    step = genalpha._Step(integ, x, v, np.zeros(0), problem.load_scales(1.0, h),
                          genalpha.beta_prime(1.0, h), gp, (c_n, c_base, c_k))
    matrix, b = integ.affine_terms(step)
    assert matrix is not None and b is not None
    fast = matrix @ np.concatenate([x, v]) + b
    slow = integ.damping @ integ.unknowns(v) + \
        problem.reduce(integ.circuit.force(x, c_n, c_base, c_k))
    assert np.max(np.abs(fast - slow)) <= 1e-13 * np.max(np.abs(slow))
    t = problem.constraints.full_reduction()
    on_unknowns = matrix[:, :problem.n_full] @ t
    expected = step.extra_jac - gp * integ.damping
    assert abs(on_unknowns - expected).max() <= 1e-13 * abs(expected).max()


@pytest.mark.parametrize("make", [coupled_pendulum, harvester], ids=["coupled", "device"])
def test_an_iteration_handed_back_has_the_python_loops_reference(make, monkeypatch) -> None:
    """Where the C loop hands an iteration back, Newton's loop goes on from the sizes the
    C loop appended (the line search's reference, the largest of the last few): at each
    such iteration the refresh decision and the reference are those of Newton's own loop
    at the same step and iteration (same costs, so the same path)."""
    c_helpers_or_skip()
    seen: dict[bool, dict] = {}
    for kept in (True, False):
        problem = make(t_end=0.05)
        kept_loop_route(monkeypatch, kept)
        record: dict = {}
        where = {"step": 0, "it": 0, "refresh": None}
        solve, pays, search = genalpha.newton, newton._refresh_pays, newton._line_search

        def counted(*args, solve=solve, where=where, **kwargs):
            where["step"] += 1
            return solve(*args, **kwargs)

        def spy_pays(q, rate, costs, it, options, pays=pays, where=where):
            where["it"], where["refresh"] = it, pays(q, rate, costs, it, options)
            return where["refresh"]

        def spy_search(system, d, units, trial_units, reference, *args, search=search,
                       where=where, record=record):
            record[(where["step"], where["it"])] = (where["refresh"], reference)
            return search(system, d, units, trial_units, reference, *args)

        monkeypatch.setattr(genalpha, "newton", counted)
        monkeypatch.setattr(newton, "_refresh_pays", spy_pays)
        monkeypatch.setattr(newton, "_line_search", spy_search)
        solve_dynamic(problem, progress=False)
        monkeypatch.undo()
        seen[kept] = record
    handed_back, python_loop = seen[True], seen[False]
    later = [key for key in handed_back if key[1] > 1]  # after iterations the C loop ran
    assert later, "no iteration past the first was handed back"
    for key in handed_back:
        refresh, reference = handed_back[key]
        assert python_loop[key][0] == refresh
        assert reference == pytest.approx(python_loop[key][1], rel=1e-9)


def test_the_kept_loop_spends_the_same_iteration_budget(monkeypatch) -> None:
    """A step that needs more iterations than allowed fails the same way on both routes:
    the C loop counts its iterations into Newton's budget (the message names the scaled
    residual it stopped at)."""
    c_helpers_or_skip()
    messages = {}
    for kept in (True, False):
        problem = coupled_pendulum(t_end=0.01)
        kept_loop_route(monkeypatch, kept)
        integ = genalpha._Integrator(problem, 1.0, 1e-10, 20, genalpha.DynamicResult())
        state = integ.start(problem.reference_state(), np.zeros(problem.n_full), 0.0)
        for k in range(1, 6):  # a kept factorization takes 6-10 iterations a step here
            state, _ = integ._step(state, k * 1e-3, 1e-3, full=False)
        integ.max_iterations = 1  # the C loop spends it: the next iteration is past it
        with pytest.raises(newton.NewtonFailed) as err:
            integ._step(state, 6e-3, 1e-3, full=False)
        messages[kept] = (str(err.value), integ.stats.iterations)
        monkeypatch.undo()
    assert messages[True] == messages[False]
    assert "no convergence in 1 Newton iterations" in messages[True][0]


def test_the_kept_loop_in_a_dry_run_leaves_the_step(monkeypatch) -> None:
    """The cost measurement's dry call runs one iteration whole (a residual, a solve) and
    leaves the step's state and Newton's variables as they were."""
    c_helpers_or_skip()
    problem = coupled_pendulum()
    integ = genalpha._Integrator(problem, 1.0, 1e-10, 20, genalpha.DynamicResult())
    state = integ.start(problem.reference_state(), np.zeros(problem.n_full), 0.0)
    x_n, v_n, vdot_n, a_n, lam_n, _ = state
    step = genalpha._Step(integ, x_n.copy(), v_n.copy(), lam_n.copy(),
                          problem.load_scales(1.0, 1e-3), genalpha.beta_prime(1.0, 1e-3),
                          0.5 / (1e-3 * 0.25))
    r, jac = step.evaluate(True)
    factorization = integ.linear.factorize(jac, problem.ordering)
    d = factorization.solve(-r)
    before = [a.copy() for a in (step.x, step.v, step.vdot, step.lam)]
    loop = newton.KeptIterations(d.copy(), step.increment_scales(), None, [], 0, np.inf, 1,
                                 0.0, 0.0)
    assert step.kept_iterations(factorization, loop, 0.0, None, 1, dry=True) is False
    assert loop.residuals == 1 and loop.solve_seconds > 0.0
    for a, b in zip(before, (step.x, step.v, step.vdot, step.lam), strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(loop.d, d) and loop.sizes == [] and loop.it == 1


def test_the_kept_loop_hands_a_non_finite_residual_back(monkeypatch) -> None:
    """A residual that is not finite inside the C loop (here: its calls' load vector made
    NaN, twice) hands the iteration back undone; Newton's own loop redoes it with the
    clean residual, so the run is the clean run: the same iterations and states."""
    c_helpers_or_skip()
    runs, poisoned = {}, {"calls": 0}
    for poison in (False, True):
        problem = pendulum(t_end=0.02)
        same_costs(monkeypatch)
        if poison:
            residual = problem._fast_residual
            clean_load = residual.load_at

            def load_at(scales, clean_load=clean_load):
                poisoned["calls"] += 1
                load = clean_load(scales)
                return np.full_like(load, np.nan) if poisoned["calls"] in (5, 9) else load

            residual.load_at = load_at
        runs[poison] = solve_dynamic(problem, progress=False)
        monkeypatch.undo()
    assert poisoned["calls"] > 9
    a, b = runs[True], runs[False]
    assert a.step_iterations == b.step_iterations
    for xa, xb in zip(a.x, b.x, strict=True):
        assert np.allclose(xa, xb, rtol=1e-13, atol=1e-15)


def test_probe_values_are_the_mesh_interpolation() -> None:
    """The probes' gathers made once (``Problem._probe_plan``) give what ``Mesh.evaluate``
    interpolates from the nodal fields at a deformed state, bit for bit: positions less
    the reference, and each layer's potential (the bimorph's two, by name)."""
    layered = Problem(load_scene_file("bimorph-actuator", [
        'probe.4.quantities=["ux", "phi:top", "uz", "phi:bottom"]']))
    for problem in (coupled_pendulum(), layered):
        x, _, _ = deformed_state(problem)
        q, _ = problem.nodal(x)
        potentials = problem.layer_potentials(x)
        values = problem.probe_values(x)
        assert values and all(values.values())
        for probe, (elem, xi, eta), r0 in zip(problem.scene.probes, problem._probe_sites,
                                              problem._probe_references, strict=True):
            r = problem.mesh.evaluate(q, elem, xi, eta)
            for quantity, value in values[probe.name].items():
                if quantity.startswith("phi"):
                    layer = quantity.partition(":")[2]
                    phi = potentials[layer] if layer else next(iter(potentials.values()))
                    assert value == float(problem.mesh.evaluate(phi, elem, xi, eta)[0])
                else:
                    c = "xyz".index(quantity[1])
                    assert value == float(r[c] - r0[c])
