"""Shape functions of the 4-node ANCF thin plate, solved from the polynomial basis.

FORMULATION §1: the 12 functions s_1..s_12 interpolate value, d/dx and d/dy at the
four nodes (0,0), (1,0), (1,1), (0,1), node by node. They are derived here, never typed,
and a test compares them with the table in the formulation.
"""

from __future__ import annotations

from functools import lru_cache

import sympy as sp

xi, eta, l, w = sp.symbols("xi eta l w", positive=True)

NODES = ((0, 0), (1, 0), (1, 1), (0, 1))
BASIS = (1, xi, eta, xi**2, xi * eta, eta**2, xi**3, xi**2 * eta, xi * eta**2, eta**3,
         xi**3 * eta, xi * eta**3)

# Rows of the kinematic tables: the shape functions and these derivatives (physical x, y).
TABLE_ROWS = ("s", "s_x", "s_y", "s_xx", "s_yy", "s_xy")


@lru_cache(maxsize=1)
def shape_functions() -> tuple[sp.Expr, ...]:
    """The 12 shape functions in (xi, eta) with element sizes l, w."""
    nodal_conditions = []
    for xi_n, eta_n in NODES:
        for operator in (
            lambda f: f,
            lambda f: sp.diff(f, xi) / l,
            lambda f: sp.diff(f, eta) / w,
        ):
            nodal_conditions.append(
                [operator(sp.sympify(b)).subs({xi: xi_n, eta: eta_n}) for b in BASIS]
            )
    # Row j of A: condition j applied to the basis. s_k = basis · C[:, k] with A C = I.
    a = sp.Matrix(nodal_conditions)
    c = a.inv()
    basis = sp.Matrix([BASIS])
    functions = basis * c
    return tuple(sp.factor(sp.expand(functions[k])) for k in range(12))


@lru_cache(maxsize=1)
def table_expressions() -> tuple[tuple[sp.Expr, ...], ...]:
    """s, s_x, s_y, s_xx, s_yy, s_xy of every shape function (6 rows of 12)."""
    s = shape_functions()

    def dx(f: sp.Expr) -> sp.Expr:
        return sp.diff(f, xi) / l

    def dy(f: sp.Expr) -> sp.Expr:
        return sp.diff(f, eta) / w

    rows = (
        s,
        tuple(dx(f) for f in s),
        tuple(dy(f) for f in s),
        tuple(dx(dx(f)) for f in s),
        tuple(dy(dy(f)) for f in s),
        tuple(dx(dy(f)) for f in s),
    )
    return tuple(tuple(sp.expand(f) for f in row) for row in rows)


def mass_pattern() -> sp.Matrix:
    """∫ s_i s_j dA over the element (exact), 12×12; M_e = ρ h (this ⊗ I3)."""
    s = shape_functions()
    m = sp.zeros(12, 12)
    for i in range(12):
        for j in range(i, 12):
            value = sp.integrate(sp.expand(s[i] * s[j]), (xi, 0, 1), (eta, 0, 1)) * l * w
            m[i, j] = m[j, i] = sp.factor(value)
    return m


def area_vector() -> list[sp.Expr]:
    """∫ s_i dA (exact): generalized force of a unit uniform surface load."""
    return [sp.factor(sp.integrate(f, (xi, 0, 1), (eta, 0, 1)) * l * w) for f in shape_functions()]


EDGES = {
    # edge name: (fixed coordinate, its value, running coordinate, length symbol)
    "eta0": (eta, 0, xi, l),
    "xi1": (xi, 1, eta, w),
    "eta1": (eta, 1, xi, l),
    "xi0": (xi, 0, eta, w),
}


def edge_vectors() -> dict[str, list[sp.Expr]]:
    """∫ s_i ds along each element edge (exact): unit uniform line load."""
    out = {}
    for name, (fixed, value, running, length) in EDGES.items():
        out[name] = [
            sp.factor(sp.integrate(f.subs(fixed, value), (running, 0, 1)) * length)
            for f in shape_functions()
        ]
    return out


def edge_slope_tables() -> dict[str, list[tuple[int, int, sp.Expr]]]:
    """The edge moment's kinematics on each element edge, as shape-table entries
    (row, shape function, expression in ξ, η): the slope perpendicular to the edge (r_x on
    the ξ = const edges, row s_x; r_y on the η = const edges, row s_y) interpolated
    linearly along the edge from the two edge nodes' own slope coordinates.

    The element's own s_x on the edge ξ = 1 also weighs the opposite nodes' r_y (the ANCF
    plate has no r_xy, so its slopes are not conforming along an edge); integrated against
    the moment's rotation, that coupling warps a one-element-wide loaded edge (measured:
    ±0.064 in r_y,z at one turn on 16×1, 1.26 % tip error at two turns). The nodal slopes
    carry the rotation exactly, and a rigid rotation stays exact.
    """
    out = {}
    for name, (fixed, value, running, _) in EDGES.items():
        axis = 0 if fixed is xi else 1  # the fixed coordinate's index in a node's (ξ, η)
        slot = 1 + axis  # per node: value, d/dx, d/dy; the slope across the edge
        ends = sorted((k for k, node in enumerate(NODES) if node[axis] == value),
                      key=lambda k: NODES[k][1 - axis])
        out[name] = [(slot, 3 * ends[0] + slot, 1 - running), (slot, 3 * ends[1] + slot, running)]
    return out


def gauss_legendre(n: int) -> tuple[list[float], list[float]]:
    """Points and weights of the n-point Gauss–Legendre rule on [0, 1]."""
    x = sp.Symbol("x")
    roots = sorted(sp.Poly(sp.legendre(n, x), x).nroots(n=40))
    points, weights = [], []
    for r in roots:
        r = sp.re(r)
        dp = sp.diff(sp.legendre(n, x), x).subs(x, r)
        wgt = 2 / ((1 - r**2) * dp**2)
        points.append(float(sp.Float((r + 1) / 2, 30)))
        weights.append(float(sp.Float(wgt / 2, 30)))
    return points, weights


GAUSS_ORDERS = tuple(range(1, 9))
