"""Generated kernels against independent routes, for every effect.

Routes: complex-step derivatives of the numpy kernels (force from energy, Jacobian from
force), CasADi automatic differentiation of the same density, the other backend, and an
energy density written here from the formulas with numpy (unit normal with a square root,
np.cross, the c̄ matrix) rather than from the generated code.
"""

from __future__ import annotations

import numpy as np
import pytest

from kernel_states import PARAMS, PVDF, W_, H, L, affine_state, reference_state, rotation, states
from piezoancf.fem.kernels import EFFECT_INFO, load_backend
from piezoancf.fem.quadrature import area_rule, edge_rule

EFFECTS = list(EFFECT_INFO)
AREA_EFFECTS = [e for e in EFFECTS if e != "edge_moment" and not EFFECT_INFO[e].fused]
PY = load_backend("python")
RULE = area_rule(5, L, W_)


def rule_for(effect: str):
    return edge_rule("xi1", 5, L, W_) if effect == "edge_moment" else RULE


def have_c() -> bool:
    try:
        load_backend("c")
    except Exception:
        return False
    return True


def split(effect: str, e: np.ndarray):
    """Element vector of the effect's unknowns -> (eP, eE)."""
    info = EFFECT_INFO[effect]
    if info.mech and info.elec:
        return e[:, :36], e[:, 36:]
    return (e, None) if info.mech else (None, e)


def joined(effect: str, ep: np.ndarray, ee: np.ndarray) -> np.ndarray:
    info = EFFECT_INFO[effect]
    parts = ([ep] if info.mech else []) + ([ee] if info.elec else [])
    return np.concatenate(parts, axis=1)


def evaluate(effect, e, backend=PY, want_k=True):
    rule = rule_for(effect)
    ep, ee = split(effect, e)
    return backend[effect].element(rule.tab, rule.wq, np.array(PARAMS[effect]), ep, ee, True,
                                   want_k)


def complex_step_gradient(fun, e: np.ndarray, step: float = 1e-30) -> np.ndarray:
    """d fun / d e for each element row, by complex step (exact to round-off)."""
    n, m = e.shape
    out = []
    for j in range(m):
        z = e.astype(complex)
        z[:, j] += 1j * step
        out.append(np.imag(fun(z)) / step)
    return np.stack(out, axis=-1)


def numpy_element(effect, z, want_k=False):
    rule = rule_for(effect)
    ep, ee = split(effect, z)
    return PY[effect].module.element(rule.tab, rule.wq, np.array(PARAMS[effect]), ep, ee,
                                     True, want_k)


@pytest.mark.parametrize("state", ["random", "stretch", "rotated"])
@pytest.mark.parametrize("effect", EFFECTS)
def test_force_is_gradient_of_energy_and_jacobian_gradient_of_force(effect, state):
    ep, ee = states()[state]
    e = joined(effect, ep, ee)
    w, f, k = evaluate(effect, e)
    # complex step is exact to round-off: measured ≤ 9e-16 (f) and ≤ 2.1e-15 (K) of the
    # largest entry, over all effects and states; bounds ~50× that
    f_cs = complex_step_gradient(lambda z: numpy_element(effect, z)[0], e)
    np.testing.assert_allclose(f, f_cs, rtol=1e-12, atol=5e-14 * np.abs(f).max())
    k_cs = complex_step_gradient(lambda z: numpy_element(effect, z)[1], e)
    np.testing.assert_allclose(k, k_cs, rtol=1e-12, atol=1e-13 * np.abs(k).max())
    np.testing.assert_allclose(k, k.transpose(0, 2, 1), rtol=0, atol=1e-13 * np.abs(k).max())


@pytest.mark.parametrize("effect", EFFECTS)
def test_force_matches_central_finite_differences_of_energy(effect):
    """A real-arithmetic route too (complex step would miss a non-analytic slip)."""
    ep, ee = states()["random"]
    e = joined(effect, ep, ee)
    _, f, _ = evaluate(effect, e, want_k=False)
    scale = np.abs(e).max(axis=0) * 1e-6 + 1e-9
    fd = np.zeros_like(f)
    for j in range(e.shape[1]):
        d = np.zeros_like(e)
        d[:, j] = scale[j]
        fd[:, j] = (evaluate(effect, e + d)[0] - evaluate(effect, e - d)[0]) / (2 * scale[j])
    # relative step 1e-6: round-off ~1e-16/1e-6 dominates; measured ≤ 3.3e-10 of max |f|
    np.testing.assert_allclose(f, fd, rtol=0, atol=3e-9 * np.abs(f).max())


@pytest.mark.skipif(not have_c(), reason="C kernels not built")
@pytest.mark.parametrize("state", ["random", "stretch", "rotated"])
@pytest.mark.parametrize("effect", EFFECTS)
def test_c_backend_equals_python_backend(effect, state):
    ep, ee = states()[state]
    e = joined(effect, ep, ee)
    c = load_backend("c")
    for got, ref in zip(evaluate(effect, e, c), evaluate(effect, e, PY), strict=True):
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("order", [1, 2, 3, 4, 6])
def test_c_backend_equals_python_backend_for_every_batch_of_points(order):
    """The C kernels run the Gauss points 4 at a time, the last batch padded with weight
    0: 1, 4, 9, 16 and 36 points give every remainder (5×5 is the test above). The numpy
    kernels (another template, no batches) are the reference; force alone and with the
    Jacobian, as the residual and the refresh call them."""
    if not have_c():
        pytest.skip("C kernels not built")
    c = load_backend("c")
    rule = area_rule(order, L, W_)
    ep, ee = states()["random"]
    for effect in AREA_EFFECTS + [e for e in EFFECTS if EFFECT_INFO[e].fused]:
        info = EFFECT_INFO[effect]
        args = (rule.tab, rule.wq, np.array(PARAMS[effect]), ep if info.mech else None,
                ee if info.elec else None, True)
        for want_k in (False, True):
            got = c[effect].element(*args, want_k)
            ref = PY[effect].element(*args, want_k)
            for a, b in zip(got, ref, strict=True):
                if b is None:
                    assert a is None
                    continue
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max(),
                                           err_msg=f"{effect}, {order}×{order} points")


@pytest.mark.parametrize("effect", EFFECTS)
def test_point_derivatives_equal_casadi_automatic_differentiation(effect):
    casadi_route = pytest.importorskip("piezoancf.codegen.casadi_route")
    rng = np.random.default_rng(3)
    g = rng.standard_normal((8, 18))
    g[:, 0] += 1.0
    g[:, 4] += 1.0
    g[:, 15:] *= 100.0
    p = np.array(PARAMS[effect])
    w, dw, h = PY[effect].point(g, p)
    w_ad, dw_ad, h_ad = casadi_route.evaluate(effect, g, p)
    np.testing.assert_allclose(w, w_ad, rtol=1e-12)
    np.testing.assert_allclose(dw, dw_ad, rtol=1e-11, atol=1e-12 * np.abs(dw_ad).max())
    np.testing.assert_allclose(h, h_ad, rtol=1e-11, atol=1e-12 * np.abs(h_ad).max())
    if have_c():
        wc, dwc, hc = load_backend("c")[effect].point(g, p)
        np.testing.assert_allclose(hc, h_ad, rtol=1e-11, atol=1e-12 * np.abs(h_ad).max())


# --- energies written from the formulas (FORMULATION §2–5), independent of codegen ---

def c_bar() -> np.ndarray:
    e, nu = PVDF["young"], PVDF["poisson"]
    return e / (1 - nu**2) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])


def kinematics(ep, ee):
    """r_x, r_y, r_xx, r_yy, r_xy (n, q, 3) and φ, φ_x, φ_y (n, q) at the rule's points."""
    x = ep.reshape(-1, 12, 3)
    r = [np.einsum("qk,nkc->nqc", RULE.tab[:, row], x) for row in range(1, 6)]
    phi = [np.einsum("qk,nk->nq", RULE.tab[:, row], ee) for row in range(3)]
    return r, phi


def formula_energy(effect, ep, ee):
    (rx, ry, rxx, ryy, rxy), (phi, phix, phiy) = kinematics(ep, ee)
    eps = np.stack([(np.sum(rx * rx, -1) - 1) / 2, (np.sum(ry * ry, -1) - 1) / 2,
                    np.sum(rx * ry, -1)], axis=-1)
    n = np.cross(rx, ry)
    n_hat = n / np.linalg.norm(n, axis=-1, keepdims=True)
    kappa = np.stack([np.sum(rxx * n_hat, -1), np.sum(ryy * n_hat, -1),
                      2 * np.sum(rxy * n_hat, -1)], axis=-1)
    e, nu, d31, d32 = PVDF["young"], PVDF["poisson"], PVDF["d31"], PVDF["d32"]
    e31 = e * (d31 + nu * d32) / (1 - nu**2)
    e32 = e * (d32 + nu * d31) / (1 - nu**2)
    chi_t = PVDF["rel_permittivity"] * 8.8541878128e-12
    chi33 = chi_t - (d31 * e31 + d32 * e32)
    density = {
        "membrane": 0.5 * H * np.einsum("nqi,ij,nqj->nq", eps, c_bar(), eps),
        "bending": 0.5 * H**3 / 12 * np.einsum("nqi,ij,nqj->nq", kappa, c_bar(), kappa),
        "piezo": phi * (e31 * eps[..., 0] + e32 * eps[..., 1]),
        "dielectric": -0.5 * (H * chi_t * phix**2 + H * chi_t * phiy**2 + chi33 * phi**2 / H),
    }[effect]
    return density @ RULE.wq


@pytest.mark.parametrize("state", ["random", "stretch", "rotated"])
@pytest.mark.parametrize("effect", AREA_EFFECTS)
def test_energy_equals_independent_formula(effect, state):
    ep, ee = states()[state]
    w = evaluate(effect, joined(effect, ep, ee))[0]
    np.testing.assert_allclose(w, formula_energy(effect, ep, ee), rtol=1e-12)


def test_edge_moment_potential_is_minus_moment_times_rotation():
    """Rigid rotation by θ about e_y (beyond 180°): potential −m θ (mod 2π) along the edge."""
    for theta in (0.3, 2.0, 3.0, -2.5):
        e = affine_state(rotation([0, 1, 0], theta))[None, :]
        w = evaluate("edge_moment", e)[0][0]
        m = PARAMS["edge_moment"][0]
        assert np.isclose(w, -m * theta * W_, rtol=1e-12), theta


def roundoff(k: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    """Round-off floors for an energy and a force that should vanish: ~1e-13 of |K| |e|^n."""
    force = 1e-13 * np.abs(k).max() * np.abs(e).max()
    return force * np.abs(e).max(), force


def test_affine_deformation_gives_the_exact_constant_membrane_strain():
    rng = np.random.default_rng(5)
    for _ in range(3):
        f = np.eye(3) + 0.4 * rng.standard_normal((3, 3))
        e = affine_state(f, rng.standard_normal(3))[None, :]
        eps_t = 0.5 * (f.T @ f - np.eye(3))
        eps = np.array([eps_t[0, 0], eps_t[1, 1], 2 * eps_t[0, 1]])
        expected = 0.5 * H * eps @ c_bar() @ eps * L * W_
        assert np.isclose(evaluate("membrane", e)[0][0], expected, rtol=1e-12)
        # an affine map has no curvature: zero bending energy and force, to round-off
        wb, fb, kb = evaluate("bending", e)
        w_tol, f_tol = roundoff(kb, e)
        assert abs(wb[0]) < w_tol and np.abs(fb).max() < f_tol


@pytest.mark.parametrize("angle", [0.5, 1.9, 3.0, 4.5])
def test_rigid_rotation_gives_zero_energy_and_force(angle):
    rng = np.random.default_rng(int(angle * 10))
    e = affine_state(rotation(rng.standard_normal(3), angle), rng.standard_normal(3))[None, :]
    for effect in ("membrane", "bending", "piezo"):
        x = joined(effect, e, np.zeros((1, 12)))
        w, f, k = evaluate(effect, x)
        w_tol, f_tol = roundoff(evaluate("membrane", e)[2], x)
        assert abs(w[0]) < w_tol, effect
        assert np.abs(f).max() < f_tol, effect
    # the floor is far below real forces: the same rotation with a 1 % stretch
    stretched = affine_state(rotation([1, 2, 3], angle) @ np.diag([1.01, 1.0, 1.0]))[None, :]
    assert np.abs(evaluate("membrane", stretched)[1]).max() > 1e6 * f_tol


def test_reference_state_is_stress_free():
    e = reference_state()[None, :]
    for effect in ("membrane", "bending"):
        w, f, k = evaluate(effect, e)
        w_tol, f_tol = roundoff(k, e)
        assert abs(w[0]) < w_tol and np.abs(f).max() < f_tol


FUSED = [name for name, info in EFFECT_INFO.items() if info.fused]


@pytest.mark.parametrize("backend_name", ["python", "c"])
@pytest.mark.parametrize("fused", FUSED)
def test_fused_kernel_equals_the_sum_of_its_effects(fused, backend_name):
    """A fused kernel is an optimization only: same W, f, K as its components summed."""
    if backend_name == "c" and not have_c():
        pytest.skip("C kernels not built")
    backend = load_backend(backend_name)
    info = EFFECT_INFO[fused]
    values = {"h": H, **PVDF}
    param = np.array([values[p] for p in info.params])
    ep, ee = states()["stretch"]
    nd = info.ndof
    w, f, k = backend[fused].element(RULE.tab, RULE.wq, param, ep, ee)
    w_sum, f_sum, k_sum = np.zeros_like(w), np.zeros((len(w), nd)), np.zeros((len(w), nd, nd))
    for name in info.components:
        comp = EFFECT_INFO[name]
        wc, fc, kc = backend[name].element(RULE.tab, RULE.wq, np.array(PARAMS[name]), ep, ee)
        sl = comp.slot
        w_sum += wc
        f_sum[:, sl] += fc
        k_sum[:, sl, sl] += kc
    np.testing.assert_allclose(w, w_sum, rtol=1e-12, atol=1e-14 * np.abs(w_sum).max())
    np.testing.assert_allclose(f, f_sum, rtol=1e-11, atol=1e-12 * np.abs(f_sum).max())
    np.testing.assert_allclose(k, k_sum, rtol=1e-11, atol=1e-12 * np.abs(k_sum).max())
