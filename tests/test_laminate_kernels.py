"""Layered sections (FORMULATION §13): the generated section constants and laminate kernels.

Every expected value comes from a route independent of the generated code, named in each
test: complex-step derivatives of the numpy kernels, CasADi automatic differentiation of the
same density, the other backend, energies written here from the formulas with numpy (unit
normal with a square root, np.cross, the section matrices), today's single-layer kernels,
and closed forms (plane-stress c̄, Timoshenko's bimetal, the bimorph curvature, tensor
rotation of stresses and strains).
"""

from __future__ import annotations

import numpy as np
import pytest

from kernel_states import PVDF, W_, H, L, affine_state, reference_state, rotation, states
from piezoancf.fem.kernels import EFFECT_INFO, LAMINATE_INFO, load_backend
from piezoancf.fem.quadrature import area_rule
from piezoancf.generated import catalog, sections

LAMINATE = list(LAMINATE_INFO)
PY = load_backend("python")
RULE = area_rule(5, L, W_)

# An unsymmetric stack whose every section entry is nonzero: an orthotropic substrate at
# −20° under a PVDF-like orthotropic piezo ply at 30°, reference surface at the bottom.
SUBSTRATE = {"h": 2e-4, "e1": 40e9, "e2": 10e9, "g12": 5e9, "nu12": 0.25, "theta": -0.35}
PIEZO_PLY = {"h": 1e-4, "e1": 3e9, "e2": 2e9, "g12": 0.8e9, "nu12": 0.3, "theta": 0.52,
             "poling": -1, "d31": 23e-12, "d32": 3e-12, "rel_permittivity": 12.0}
STACK = sections.section([SUBSTRATE, PIEZO_PLY], z0=0.0)
LAYER = STACK["layers"][0]
LAYER_KEYS = ("h", "zbar", "pe31", "pe32", "pe36", "chi11", "chi22", "chi33")
# laminate_coupled2's second layer (suffix _2): another ply's constants, any will do for
# comparing routes
LAYER_2 = sections.section([{**PIEZO_PLY, "poling": 1, "theta": -1.1, "h": 3e-4},
                            SUBSTRATE])["layers"][0]
VALUES = {**{k: v for k, v in STACK.items() if k[0] in "ABD" and k[1:] in sections.PAIRS},
          **{k: LAYER[k] for k in LAYER_KEYS}, **{k + "_2": LAYER_2[k] for k in LAYER_KEYS}}


def params(effect: str) -> np.ndarray:
    return np.array([VALUES[p] for p in LAMINATE_INFO[effect].params])


def have_c() -> bool:
    try:
        load_backend("c")
    except Exception:
        return False
    return True


def split(effect: str, e: np.ndarray):
    info = LAMINATE_INFO[effect]
    if info.mech and info.elec:
        return e[:, :36], e[:, 36:]
    return (e, None) if info.mech else (None, e)


def potentials(effect: str, ee: np.ndarray) -> np.ndarray:
    """eE of the kernel: one layer's 12 coordinates, or two layers' (the second a different
    field, so a mix-up of the layers shows)."""
    return ee if LAMINATE_INFO[effect].layers == 1 else np.concatenate([ee, -0.6 * ee[:, ::-1]], 1)


def joined(effect: str, ep: np.ndarray, ee: np.ndarray) -> np.ndarray:
    info = LAMINATE_INFO[effect]
    ee = potentials(effect, ee)
    return np.concatenate(([ep] if info.mech else []) + ([ee] if info.elec else []), axis=1)


def evaluate(effect, e, backend=PY, param=None, want_k=True):
    ep, ee = split(effect, e)
    p = params(effect) if param is None else param
    return backend[effect].element(RULE.tab, RULE.wq, p, ep, ee, True, want_k)


def numpy_element(effect, z, want_k=False):
    ep, ee = split(effect, z)
    return PY[effect].module.element(RULE.tab, RULE.wq, params(effect), ep, ee, True, want_k)


def complex_step_gradient(fun, e: np.ndarray, step: float = 1e-30) -> np.ndarray:
    out = []
    for j in range(e.shape[1]):
        z = e.astype(complex)
        z[:, j] += 1j * step
        out.append(np.imag(fun(z)) / step)
    return np.stack(out, axis=-1)


# --- kernels: derivatives, backends, engines ------------------------------------------

def test_laminate_kernels_are_registered_apart_from_the_scene_effects():
    """No scene without layers can infer a laminate kernel: they are in neither PHYSICS
    (the planner's list) nor EFFECTS (what assembly and fused matching walk)."""
    from piezoancf.physics.effects import EFFECTS

    assert set(LAMINATE) == set(catalog.LAMINATE_EFFECTS) == \
        {spec["kernel"] for spec in catalog.LAMINATE_PHYSICS.values()} | \
        {"laminate_coupled", "laminate_coupled2"}
    assert not set(LAMINATE) & set(catalog.EFFECTS)
    assert not set(LAMINATE) & set(EFFECT_INFO)
    assert not set(LAMINATE) & {k for e in EFFECTS.values() for k in e.kernels}
    assert tuple(catalog.PHYSICS) == ("membrane", "bending", "piezo", "dielectric", "inertia",
                                      "gravity")


@pytest.mark.parametrize("state", ["random", "stretch", "rotated"])
@pytest.mark.parametrize("effect", LAMINATE)
def test_force_and_jacobian_equal_complex_step(effect, state):
    """Oracle: complex step of the numpy kernel (energy -> force, force -> Jacobian)."""
    ep, ee = states()[state]
    e = joined(effect, ep, ee)
    w, f, k = evaluate(effect, e)
    f_cs = complex_step_gradient(lambda z: numpy_element(effect, z)[0], e)
    np.testing.assert_allclose(f, f_cs, rtol=1e-12, atol=5e-14 * np.abs(f).max())
    k_cs = complex_step_gradient(lambda z: numpy_element(effect, z)[1], e)
    np.testing.assert_allclose(k, k_cs, rtol=1e-12, atol=1e-13 * np.abs(k).max())
    np.testing.assert_allclose(k, k.transpose(0, 2, 1), rtol=0, atol=1e-13 * np.abs(k).max())


@pytest.mark.parametrize("effect", LAMINATE)
def test_force_matches_central_finite_differences(effect):
    """Oracle: real-arithmetic central differences of the energy."""
    ep, ee = states()["random"]
    e = joined(effect, ep, ee)
    _, f, _ = evaluate(effect, e, want_k=False)
    scale = np.abs(e).max(axis=0) * 1e-6 + 1e-9
    fd = np.zeros_like(f)
    for j in range(e.shape[1]):
        d = np.zeros_like(e)
        d[:, j] = scale[j]
        fd[:, j] = (evaluate(effect, e + d)[0] - evaluate(effect, e - d)[0]) / (2 * scale[j])
    np.testing.assert_allclose(f, fd, rtol=0, atol=3e-9 * np.abs(f).max())


@pytest.mark.skipif(not have_c(), reason="C kernels not built")
@pytest.mark.parametrize("state", ["random", "stretch", "rotated"])
@pytest.mark.parametrize("effect", LAMINATE)
def test_c_equals_numpy(effect, state):
    """Oracle: the numpy backend (the same CSE'd arithmetic, a different contraction)."""
    ep, ee = states()[state]
    e = joined(effect, ep, ee)
    c = load_backend("c")
    for got, ref in zip(evaluate(effect, e, c), evaluate(effect, e, PY), strict=True):
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("effect", LAMINATE)
def test_sympy_point_derivatives_equal_casadi(effect):
    """Oracle: CasADi's automatic differentiation of the same density."""
    casadi_route = pytest.importorskip("piezoancf.codegen.casadi_route")
    rng = np.random.default_rng(7)
    g = rng.standard_normal((8, 15 + 3 * LAMINATE_INFO[effect].layers))
    g[:, 0] += 1.0
    g[:, 4] += 1.0
    g[:, 15:] *= 100.0
    p = params(effect)
    assert len(casadi_route.g_index(effect)) == PY[effect].module.NV
    w, dw, h = PY[effect].point(g, p)
    w_ad, dw_ad, h_ad = casadi_route.evaluate(effect, g, p)
    np.testing.assert_allclose(w, w_ad, rtol=1e-12, atol=1e-14 * np.abs(w_ad).max())
    np.testing.assert_allclose(dw, dw_ad, rtol=1e-11, atol=1e-12 * np.abs(dw_ad).max())
    np.testing.assert_allclose(h, h_ad, rtol=1e-11, atol=1e-12 * np.abs(h_ad).max())
    if have_c():
        wc, dwc, hc = load_backend("c")[effect].point(g, p)
        np.testing.assert_allclose(hc, h_ad, rtol=1e-11, atol=1e-12 * np.abs(h_ad).max())


def kinematics(ep, ee):
    x = ep.reshape(-1, 12, 3)
    rx, ry, rxx, ryy, rxy = (np.einsum("qk,nkc->nqc", RULE.tab[:, row], x) for row in range(1, 6))
    phi, phix, phiy = (np.einsum("qk,nk->nq", RULE.tab[:, row], ee) for row in range(3))
    eps = np.stack([(np.sum(rx * rx, -1) - 1) / 2, (np.sum(ry * ry, -1) - 1) / 2,
                    np.sum(rx * ry, -1)], axis=-1)
    n = np.cross(rx, ry)
    n_hat = n / np.linalg.norm(n, axis=-1, keepdims=True)
    kappa = np.stack([np.sum(rxx * n_hat, -1), np.sum(ryy * n_hat, -1),
                      2 * np.sum(rxy * n_hat, -1)], axis=-1)
    return eps, kappa, phi, phix, phiy


def formula_energy(effect, ep, ee):
    """§13's energies with numpy, from the section matrices (not from the generated code)."""
    a, b, d = (sections.matrix(STACK, m) for m in "ABD")

    def layer(ee_k, sx):
        eps, kappa, phi, phix, phiy = kinematics(ep, ee_k)
        pe = np.array([VALUES["pe31" + sx], VALUES["pe32" + sx], VALUES["pe36" + sx]])
        h, zbar = VALUES["h" + sx], VALUES["zbar" + sx]
        return {"laminate_piezo": phi * (eps @ pe), "piezo_bending": -zbar * phi * (kappa @ pe),
                "laminate_dielectric": -0.5 * (h * VALUES["chi11" + sx] * phix**2
                                               + h * VALUES["chi22" + sx] * phiy**2
                                               + VALUES["chi33" + sx] * phi**2 / h)}

    eps, kappa, *_ = kinematics(ep, ee[:, :12])
    parts = {
        "laminate_membrane": 0.5 * np.einsum("nqi,ij,nqj->nq", eps, a, eps),
        "laminate_bending": 0.5 * np.einsum("nqi,ij,nqj->nq", kappa, d, kappa),
        "membrane_bending": -np.einsum("nqi,ij,nqj->nq", eps, b, kappa),
        **layer(ee[:, :12], ""),
    }
    parts["laminate_coupled"] = sum(parts.values())
    if ee.shape[1] == 24:
        parts["laminate_coupled2"] = parts["laminate_coupled"] + sum(layer(ee[:, 12:], "_2").values())
    return parts[effect] @ RULE.wq


@pytest.mark.parametrize("state", ["random", "stretch", "rotated"])
@pytest.mark.parametrize("effect", LAMINATE)
def test_energy_equals_independent_formula(effect, state):
    ep, ee = states()[state]
    w = evaluate(effect, joined(effect, ep, ee))[0]
    np.testing.assert_allclose(w, formula_energy(effect, ep, potentials(effect, ee)), rtol=1e-12)


@pytest.mark.parametrize("angle", [0.5, 1.9, 3.0, 4.5])
def test_rigid_rotation_gives_zero_energy_and_force(angle):
    """Oracle: an exact rigid motion has no strain and no curvature, so no energy and no
    elastic force; the coupling kernels' charge (their force on φ) vanishes too, while their
    force on r is the actuation φ pē ∂ε/∂e, which does not. Round-off floor: 1e-9 of the
    same motion perturbed by 1 %."""
    rng = np.random.default_rng(int(angle * 10))
    e = affine_state(rotation(rng.standard_normal(3), angle), rng.standard_normal(3))[None, :]
    bent = e + 1e-2 * rng.standard_normal(e.shape)
    ee = 300.0 * rng.standard_normal((1, 12))
    for effect in ("laminate_membrane", "laminate_bending", "membrane_bending",
                   "laminate_piezo", "piezo_bending"):
        w, f, _ = evaluate(effect, joined(effect, e, ee), want_k=False)
        w_ref, f_ref, _ = evaluate(effect, joined(effect, bent, ee), want_k=False)
        assert abs(w[0]) < 1e-9 * abs(w_ref[0]), effect
        part = slice(36, None) if LAMINATE_INFO[effect].elec else slice(None)
        assert np.abs(f[:, part]).max() < 1e-9 * np.abs(f_ref[:, part]).max(), effect


@pytest.mark.parametrize("fused", ["laminate_coupled", "laminate_coupled2"])
@pytest.mark.parametrize("backend_name", ["python", "c"])
def test_fused_laminate_kernel_equals_the_sum_of_its_parts(backend_name, fused):
    """Oracle: the component kernels, called separately (a per-layer kernel once per layer,
    with that layer's 12 coordinates and parameters) and summed."""
    if backend_name == "c" and not have_c():
        pytest.skip("C kernels not built")
    backend = load_backend(backend_name)
    info = LAMINATE_INFO[fused]
    for state in ("random", "stretch"):
        ep, ee = states()[state]
        ee = potentials(fused, ee)
        w, f, k = backend[fused].element(RULE.tab, RULE.wq, params(fused), ep, ee)
        w_sum, f_sum = np.zeros_like(w), np.zeros_like(f)
        k_sum = np.zeros_like(k)
        seen: dict[str, int] = {}
        for name in info.components:  # a per-layer kernel's k-th occurrence is layer k
            layer = seen[name] = seen.get(name, 0) + 1
            comp = LAMINATE_INFO[name]
            sx = "" if layer == 1 else f"_{layer}"
            p = np.array([VALUES[q + sx] if q in LAYER_KEYS else VALUES[q] for q in comp.params])
            ee_k = ee[:, 12 * (layer - 1):12 * layer]
            wc, fc, kc = backend[name].element(RULE.tab, RULE.wq, p, ep, ee_k)
            cols = (list(range(36)) if comp.mech else []) + \
                (list(range(36 + 12 * (layer - 1), 36 + 12 * layer)) if comp.elec else [])
            w_sum += wc
            f_sum[:, cols] += fc
            k_sum[:, np.ix_(cols, cols)[0], np.ix_(cols, cols)[1]] += kc
        np.testing.assert_allclose(w, w_sum, rtol=1e-12, atol=1e-14 * np.abs(w_sum).max())
        np.testing.assert_allclose(f, f_sum, rtol=1e-11, atol=1e-12 * np.abs(f_sum).max())
        np.testing.assert_allclose(k, k_sum, rtol=1e-11, atol=1e-12 * np.abs(k_sum).max())


def test_two_layer_kernel_extends_the_one_layer_kernel():
    """The documented interface: laminate_coupled2's parameters are laminate_coupled's, then
    layer 2's with the suffix _2; eE holds two layers (60 unknowns)."""
    one, two = LAMINATE_INFO["laminate_coupled"], LAMINATE_INFO["laminate_coupled2"]
    rest = two.params[len(one.params):]
    assert two.params[:len(one.params)] == one.params
    assert all(p.endswith("_2") for p in rest) and {p[:-2] for p in rest} == set(LAYER_KEYS)
    assert two.layers == 2 and two.ndof == 60 and two.slot == slice(0, 60)
    assert one.layers == 1 and one.ndof == 48


def test_centred_isotropic_layer_reproduces_todays_kernels():
    """Oracle: the single-layer kernels (membrane, bending, piezo, dielectric) with the
    datasheet parameters; the laminate kernels get the section() constants of the same
    layer, and its B and z̄ are zero, so membrane_bending and piezo_bending vanish."""
    ply = {"h": H, "young": PVDF["young"], "poisson": PVDF["poisson"], "poling": 1,
           "d31": PVDF["d31"], "d32": PVDF["d32"], "rel_permittivity": PVDF["rel_permittivity"]}
    sec = sections.section([ply])
    layer = sec["layers"][0]
    values = {**sec, **layer}
    ep, ee = states()["stretch"]
    old = {"membrane": [H, PVDF["young"], PVDF["poisson"]],
           "bending": [H, PVDF["young"], PVDF["poisson"]],
           "piezo": [PVDF["young"], PVDF["poisson"], PVDF["d31"], PVDF["d32"]],
           "dielectric": [H, PVDF["rel_permittivity"], PVDF["young"], PVDF["poisson"],
                          PVDF["d31"], PVDF["d32"]]}
    new = {"membrane": "laminate_membrane", "bending": "laminate_bending",
           "piezo": "laminate_piezo", "dielectric": "laminate_dielectric"}
    for name, laminate in new.items():
        info = EFFECT_INFO[name]
        ref = PY[name].element(RULE.tab, RULE.wq, np.array(old[name]),
                               ep if info.mech else None, ee if info.elec else None)
        p = np.array([values[q] for q in LAMINATE_INFO[laminate].params])
        got = PY[laminate].element(RULE.tab, RULE.wq, p, ep if info.mech else None,
                                   ee if info.elec else None)
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    assert all(sec["B" + ij] == 0.0 for ij in sections.PAIRS) and layer["zbar"] == 0.0


# --- section constants against closed forms ----------------------------------------------

def plane_stress(e: float, nu: float) -> np.ndarray:
    """Closed form (§4): c̄ = E/(1−ν²) [[1, ν, 0], [ν, 1, 0], [0, 0, (1−ν)/2]]."""
    return e / (1 - nu**2) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])


def test_centred_isotropic_layer_gives_h_cbar_and_h3_over_12():
    e, nu, h = 70e9, 0.33, 2e-3
    sec = sections.section([{"h": h, "young": e, "poisson": nu}])
    c = plane_stress(e, nu)
    np.testing.assert_allclose(sections.matrix(sec, "A"), h * c, rtol=1e-14, atol=1e-6)
    np.testing.assert_allclose(sections.matrix(sec, "D"), h**3 / 12 * c, rtol=1e-14,
                               atol=1e-18)
    assert np.all(sections.matrix(sec, "B") == 0.0)
    assert sec["z"] == [-h / 2, h / 2] and sec["layers"] == []


def test_ply_constants_of_an_isotropic_ply_are_layer_constants():
    """Oracle: catalog.layer_constants (today's single-layer route)."""
    e, nu = PVDF["young"], PVDF["poisson"]
    iso = sections.isotropic_ply(e, nu)
    got = sections.ply_constants(**iso, theta=0.0, d31=PVDF["d31"], d32=PVDF["d32"],
                                 rel_permittivity=PVDF["rel_permittivity"])
    ref = catalog.layer_constants(e, nu, PVDF["d31"], PVDF["d32"], PVDF["rel_permittivity"])
    for k in ("e31", "e32", "chi_T", "chi33_bar"):
        assert np.isclose(got[k], ref[k], rtol=1e-14), k
    assert got["e36"] == 0.0
    c = plane_stress(e, nu)
    for ij in sections.PAIRS:
        i, j = "126".index(ij[0]), "126".index(ij[1])
        assert np.isclose(got["c" + ij], c[i, j], rtol=1e-14, atol=1e-6), ij


def test_symbolic_isotropic_ply_is_layer_constants():
    """Oracle: codegen's own layer_constants, compared symbolically (one derivation of ē, χ̄)."""
    sp = pytest.importorskip("sympy")
    from piezoancf.codegen import sections as sym
    from piezoancf.codegen.effects.common import layer_constants

    e, nu, d31, d32, er = sp.symbols("E nu d31 d32 er", positive=True)
    ply = sym.ply_constants({**sym.isotropic_ply(e, nu), "theta": 0, "d31": d31, "d32": d32,
                             "rel_permittivity": er})
    ref = layer_constants({"young": e, "poisson": nu, "d31": d31, "d32": d32,
                           "rel_permittivity": er})
    for k in ("e31", "e32", "chi_T", "chi33_bar"):
        assert sp.simplify(ply[k] - ref[k]) == 0, k


def test_ninety_degree_ply_swaps_e1_and_e2():
    """Oracle: the orthotropic Q in closed form, ν21 = ν12 E2/E1."""
    e1, e2, g12, nu12 = 140e9, 10e9, 5e9, 0.3
    kw = {"d31": 20e-12, "d32": 4e-12, "rel_permittivity": 100.0}
    c0 = sections.ply_constants(e1, e2, g12, nu12, 0.0, **kw)
    c90 = sections.ply_constants(e1, e2, g12, nu12, np.pi / 2, **kw)
    det = 1 - nu12**2 * e2 / e1
    assert np.isclose(c0["c11"], e1 / det, rtol=1e-14) and np.isclose(c0["c22"], e2 / det)
    assert np.isclose(c0["c12"], nu12 * e2 / det) and c0["c66"] == g12
    scale = e1
    for a, b in (("c11", "c22"), ("c22", "c11"), ("c12", "c12"), ("c66", "c66")):
        assert np.isclose(c90[a], c0[b], rtol=1e-13, atol=1e-14 * scale), a
    for a in ("c16", "c26"):
        assert abs(c90[a]) < 1e-14 * scale and c0[a] == 0.0
    assert np.isclose(c90["e31"], c0["e32"], rtol=1e-13)
    assert np.isclose(c90["e32"], c0["e31"], rtol=1e-13)
    assert abs(c90["e36"]) < 1e-14 * abs(c0["e31"])
    assert np.isclose(c90["chi33_bar"], c0["chi33_bar"], rtol=1e-14)


def tensor(v: np.ndarray, engineering: bool) -> np.ndarray:
    """Voigt [xx, yy, xy] -> symmetric 2×2 tensor (engineering shear halved for strains)."""
    s = v[2] / 2 if engineering else v[2]
    return np.array([[v[0], s], [s, v[1]]])


@pytest.mark.parametrize("theta", [0.3, 1.1, -2.4])
def test_rotated_ply_constants_equal_the_rotated_tensors(theta):
    """Oracle: tensor rotation σ = R σ' Rᵀ, ε' = Rᵀ ε R (R: ply axes -> plate axes), not the
    Voigt T of codegen: ē(θ) is the rotated stress ē(0); ½ εᵀ c̄(θ) ε = ½ ε'ᵀ Q ε'."""
    e1, e2, g12, nu12 = 50e9, 12e9, 6e9, 0.28
    kw = {"d31": -170e-12, "d32": -60e-12, "rel_permittivity": 1700.0}
    c0 = sections.ply_constants(e1, e2, g12, nu12, 0.0, **kw)
    ct = sections.ply_constants(e1, e2, g12, nu12, theta, **kw)
    r = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    e_rot = r @ tensor(np.array([c0["e31"], c0["e32"], c0["e36"]]), False) @ r.T
    np.testing.assert_allclose([ct["e31"], ct["e32"], ct["e36"]],
                               [e_rot[0, 0], e_rot[1, 1], e_rot[0, 1]], rtol=1e-13,
                               atol=1e-14 * abs(c0["e31"]))
    q = sections.matrix({"A" + k: c0["c" + k] for k in sections.PAIRS}, "A")
    cbar = sections.matrix({"A" + k: ct["c" + k] for k in sections.PAIRS}, "A")
    rng = np.random.default_rng(0)
    for eps in rng.standard_normal((4, 3)):
        t = r.T @ tensor(eps, True) @ r
        eps_ply = np.array([t[0, 0], t[1, 1], 2 * t[0, 1]])
        assert np.isclose(eps @ cbar @ eps, eps_ply @ q @ eps_ply, rtol=1e-13)
    # ē = c̄ d̄ with d̄ the rotated strain-like d (§4's definition, the brief's route)
    d = r @ tensor(np.array([kw["d31"], kw["d32"], 0.0]), False) @ r.T
    np.testing.assert_allclose(cbar @ np.array([d[0, 0], d[1, 1], 2 * d[0, 1]]),
                               [ct["e31"], ct["e32"], ct["e36"]], rtol=1e-12,
                               atol=1e-13 * abs(c0["e31"]))
    assert np.isclose(ct["chi33_bar"], c0["chi33_bar"], rtol=1e-14)


def free_curvature(sec: dict, potentials: list[float]) -> np.ndarray:
    """κ of a free section under layer potentials: stationarity of §13's enthalpy per area
    ½ε0ᵀAε0 − ε0ᵀBκ + ½κᵀDκ + Σ φ_k pe_kᵀ(ε0 − z̄_k κ) in (ε0, κ)."""
    a, b, d = (sections.matrix(sec, m) for m in "ABD")
    pe = [np.array([ly["pe31"], ly["pe32"], ly["pe36"]]) for ly in sec["layers"]]
    n = -sum(phi * p for phi, p in zip(potentials, pe, strict=True))
    m = sum(phi * ly["zbar"] * p for phi, ly, p in zip(potentials, sec["layers"], pe, strict=True))
    k = np.block([[a, -b], [-b.T, d]])
    return np.linalg.solve(k, np.concatenate([n, m]))[3:]


def test_symmetric_bimorph_has_no_b_and_the_closed_form_curvature():
    """Oracle: §13's bimorph κ = 3 d31 V / H² (ν = 0, d32 = 0, series: φ_k = V/2)."""
    big_h, d31, v = 1e-3, 22e-12, 1.0
    layer = {"h": big_h / 2, "young": 2e9, "poisson": 0.0, "d31": d31, "rel_permittivity": 12.0}
    sec = sections.section([{**layer, "poling": -1}, {**layer, "poling": 1}])
    assert np.abs(sections.matrix(sec, "B")).max() == 0.0
    assert [ly["zbar"] for ly in sec["layers"]] == [-big_h / 4, big_h / 4]
    kappa = free_curvature(sec, [v / 2, v / 2])
    assert np.isclose(kappa[0], 3 * d31 * v / big_h**2, rtol=1e-12)
    assert abs(kappa[1]) < 1e-12 * kappa[0] and abs(kappa[2]) < 1e-12 * kappa[0]


def test_unimorph_b_by_hand_and_timoshenko_curvature():
    """Oracle: B11 from §13's sums written out, and Timoshenko's bimetal curvature
    (ν = 0, so the x-direction of the plate is the beam); the curvature does not depend on
    where the reference surface is."""
    es, hs, ep, hp, d31, v = 4e9, 100e-6, 2e9, 28e-6, 23e-12, 50.0
    substrate = {"h": hs, "young": es, "poisson": 0.0}
    piezo = {"h": hp, "young": ep, "poisson": 0.0, "poling": 1, "d31": d31,
             "rel_permittivity": 12.0}
    z0, z1, z2 = -(hs + hp) / 2, -(hs + hp) / 2 + hs, (hs + hp) / 2
    sec = sections.section([substrate, piezo])
    assert np.isclose(sec["B11"], es * (z1**2 - z0**2) / 2 + ep * (z2**2 - z1**2) / 2,
                      rtol=1e-12)
    assert np.isclose(sec["B66"], es / 2 * (z1**2 - z0**2) / 2 + ep / 2 * (z2**2 - z1**2) / 2,
                      rtol=1e-12)
    assert sec["B12"] == 0.0 and np.isclose(sec["layers"][0]["zbar"], (z1 + z2) / 2)
    lam = d31 * v / hp
    timoshenko = 6 * es * ep * hs * hp * (hs + hp) * lam / (
        es**2 * hs**4 + 4 * es * ep * hs**3 * hp + 6 * es * ep * hs**2 * hp**2
        + 4 * es * ep * hs * hp**3 + ep**2 * hp**4)
    for ref in (None, 0.0, -hs - hp, 3e-5):
        s = sections.section([substrate, piezo], z0=ref)
        kappa = free_curvature(s, [v])
        # V > 0 with d31 > 0 contracts the top layer: the plate curls towards +n (κ > 0)
        assert np.isclose(kappa[0], timoshenko, rtol=1e-10), ref


def test_mfc_p1_is_the_d31_ply_with_d33_along_the_fibres():
    """Oracle: ply_constants with (d31, d32) = (d33, d31), scaled by h/p (coupling) and
    h²/p² (χ̄33); the elastic constants are the ply's."""
    e1, e2, g12, nu12, theta = 30e9, 15e9, 5e9, 0.31, 0.4
    h, pitch, d33, d31, er = 180e-6, 500e-6, 400e-12, -170e-12, 1800.0
    mfc = sections.mfc_p1_constants(e1, e2, g12, nu12, theta, d33, d31, er, h, pitch)
    ref = sections.ply_constants(e1, e2, g12, nu12, theta, d33, d31, er)
    for k in ("c11", "c12", "c16", "c22", "c26", "c66", "chi_T"):
        assert np.isclose(mfc[k], ref[k], rtol=1e-13, atol=1e-3), k
    for k in ("e31", "e32", "e36"):
        assert np.isclose(mfc[k], h / pitch * ref[k], rtol=1e-13, atol=1e-16), k
    assert np.isclose(mfc["chi33_bar"], ref["chi33_bar"] * h**2 / pitch**2, rtol=1e-13)
    sec = sections.section([{"h": h, "e1": e1, "e2": e2, "g12": g12, "nu12": nu12,
                             "theta": theta, "poling": 1, "mode": "d33", "d33": d33,
                             "d31": d31, "pitch": pitch, "rel_permittivity": er}])
    assert np.isclose(sec["layers"][0]["pe31"], mfc["e31"], rtol=1e-14)


def test_reference_state_is_stress_free_for_the_laminate_kernels():
    e = reference_state()[None, :]
    for effect in ("laminate_membrane", "laminate_bending", "membrane_bending"):
        w, f, k = evaluate(effect, e)
        assert abs(w[0]) < 1e-20 and np.abs(f).max() < 1e-12 * np.abs(k).max(), effect
