"""Shape functions: the table of FORMULATION §1, Kronecker property, affine reproduction."""

from __future__ import annotations

import numpy as np
import pytest

from piezoancf.fem.quadrature import area_rule
from piezoancf.generated import shape

L, W = 0.3, 0.2
NODES = [(0, 0), (1, 0), (1, 1), (0, 1)]


def formulation_table(xi, eta, l, w):
    """FORMULATION §1 typed out (the reference the derived functions must equal)."""
    return np.array([
        -(xi - 1) * (eta - 1) * (2 * eta**2 - eta + 2 * xi**2 - xi - 1),
        -l * xi * (xi - 1) ** 2 * (eta - 1),
        -w * eta * (eta - 1) ** 2 * (xi - 1),
        xi * (eta - 1) * (2 * eta**2 - eta + 2 * xi**2 - 3 * xi),
        -l * xi**2 * (xi - 1) * (eta - 1),
        w * xi * eta * (eta - 1) ** 2,
        -xi * eta * (2 * eta**2 - 3 * eta + 2 * xi**2 - 3 * xi + 1),
        l * xi**2 * eta * (xi - 1),
        w * xi * eta**2 * (eta - 1),
        eta * (xi - 1) * (2 * eta**2 - 3 * eta + 2 * xi**2 - xi),
        l * xi * eta * (xi - 1) ** 2,
        -w * eta**2 * (eta - 1) * (xi - 1),
    ])


def test_derived_functions_equal_formulation_table():
    rng = np.random.default_rng(0)
    xi, eta = rng.random(50), rng.random(50)
    tab = shape.table(xi, eta, L, W)
    np.testing.assert_allclose(tab[:, 0, :].T, formulation_table(xi, eta, L, W), atol=1e-14)


def test_symbolic_solve_equals_formulation_table():
    sp = pytest.importorskip("sympy")
    from piezoancf.codegen import shape as cg

    xi, eta, l, w = cg.xi, cg.eta, cg.l, cg.w
    for k, s in enumerate(cg.shape_functions()):
        assert sp.simplify(s - formulation_table(xi, eta, l, w)[k]) == 0, f"s{k + 1}"


def test_kronecker_property_on_values_and_slopes():
    for j, (xi, eta) in enumerate(NODES):
        tab = shape.table(np.array([xi]), np.array([eta]), L, W)[0]
        for row in range(3):  # value, d/dx, d/dy at node j pick exactly its own function
            expected = np.zeros(12)
            expected[3 * j + row] = 1.0
            np.testing.assert_allclose(tab[row], expected, atol=1e-13)


def test_partition_of_unity_and_affine_reproduction():
    rng = np.random.default_rng(1)
    xi, eta = rng.random(30), rng.random(30)
    tab = shape.table(xi, eta, L, W)
    np.testing.assert_allclose(tab[:, 0, [0, 3, 6, 9]].sum(axis=1), 1.0, atol=1e-14)
    a, b, c = 0.7, -1.3, 2.1  # field a + b x + c y: nodal values, and slopes b, c
    coeffs = np.zeros(12)
    for j, (x_n, y_n) in enumerate(NODES):
        coeffs[3 * j: 3 * j + 3] = [a + b * x_n * L + c * y_n * W, b, c]
    values = tab @ coeffs
    np.testing.assert_allclose(values[:, 0], a + b * xi * L + c * eta * W, atol=1e-13)
    # round-off: measured 1.6e-15 (slopes) and 2.1e-14 (second derivatives, ~1/L² terms)
    np.testing.assert_allclose(values[:, 1], b, atol=1e-13)
    np.testing.assert_allclose(values[:, 2], c, atol=1e-13)
    np.testing.assert_allclose(values[:, 3:], 0.0, atol=1e-12)


def test_derivative_rows_match_finite_differences():
    rng = np.random.default_rng(2)
    xi, eta = rng.uniform(0.1, 0.9, 5), rng.uniform(0.1, 0.9, 5)
    d = 1e-6
    tab = shape.table(xi, eta, L, W)
    dx = (shape.table(xi + d, eta, L, W) - shape.table(xi - d, eta, L, W)) / (2 * d * L)
    dy = (shape.table(xi, eta + d, L, W) - shape.table(xi, eta - d, L, W)) / (2 * d * W)
    # the differences are at round-off (truncation ∝ d² is ~1e-12): measured 6.8e-10, 3.3e-10
    # for the slopes and ≤ 5.1e-9 for the second derivatives; bounds ~10× that
    np.testing.assert_allclose(tab[:, 1], dx[:, 0], atol=7e-9)
    np.testing.assert_allclose(tab[:, 2], dy[:, 0], atol=7e-9)
    np.testing.assert_allclose(tab[:, 3], dx[:, 1], atol=5e-8)
    np.testing.assert_allclose(tab[:, 4], dy[:, 2], atol=5e-8)
    np.testing.assert_allclose(tab[:, 5], dy[:, 1], atol=5e-8)


@pytest.mark.parametrize("n", range(2, 8))
def test_gauss_rules_integrate_polynomials_exactly(n):
    rule = area_rule(n, L, W)
    degree = 2 * n - 1
    for p in range(degree + 1):
        exact = L * W / (p + 1)  # ∫∫ ξ^p dξ dη · l w
        assert abs(np.sum(rule.wq * rule.xi**p) - exact) < 1e-14


def test_mass_pattern_recovers_total_mass_and_matches_quadrature():
    rho_h = 1780.0 * 1e-3
    m = rho_h * shape.mass_pattern(L, W)
    value_dofs = [0, 3, 6, 9]
    # a rigid translation with unit velocity: ½ vᵀ M v = ½ m, with m = ρ h l w
    assert np.isclose(m[np.ix_(value_dofs, value_dofs)].sum(), rho_h * L * W, rtol=1e-14)
    rule = area_rule(4, L, W)  # the integrand is degree 6 per direction: 4 points are exact
    quad = np.einsum("q,qi,qj->ij", rule.wq, rule.tab[:, 0], rule.tab[:, 0]) * rho_h
    np.testing.assert_allclose(m, quad, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(m, m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0)


def test_area_and_edge_vectors_match_quadrature():
    rule = area_rule(4, L, W)
    np.testing.assert_allclose(shape.area_vector(L, W), rule.wq @ rule.tab[:, 0], rtol=1e-13)
    from piezoancf.fem.quadrature import edge_rule

    for edge in ("eta0", "xi1", "eta1", "xi0"):
        er = edge_rule(edge, 4, L, W)
        np.testing.assert_allclose(shape.edge_vector(edge, L, W), er.wq @ er.tab[:, 0],
                                   rtol=1e-13, atol=1e-15)


def test_edge_slope_table_is_the_plates_own_slope_at_the_edge_nodes():
    """The edge moment's generated table: along each element edge, only the slope across
    the edge, linear between the edge's two nodes; at those nodes it equals the full shape
    table's row (independent: the ANCF functions interpolate the nodal slopes exactly)."""
    from piezoancf.fem.mesh import LOCAL_EDGES
    from piezoancf.generated import shape

    corners = {0: (0.0, 0.0), 1: (1.0, 0.0), 2: (1.0, 1.0), 3: (0.0, 1.0)}
    for edge, nodes in LOCAL_EDGES.items():
        row = 1 if edge.startswith("xi") else 2
        for node in nodes:
            xi, eta = corners[node]
            edge_tab = shape.edge_slope_table(edge, np.array([xi]), np.array([eta]))[0]
            full = shape.table(np.array([xi]), np.array([eta]), 1.0, 1.0)[0]
            assert np.array_equal(edge_tab[row], full[row]), (edge, node)
            assert not np.any(np.delete(edge_tab, row, axis=0))
        mid = shape.edge_slope_table(edge, np.array([0.5 if edge.startswith("eta") else
                                                     float(edge == "xi1")]),
                                     np.array([0.5 if edge.startswith("xi") else
                                               float(edge == "eta1")]))[0]
        assert sorted(mid[row][mid[row] != 0]) == [0.5, 0.5]
