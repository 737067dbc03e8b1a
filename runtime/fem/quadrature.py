"""Gauss–Legendre rules and shape-function tables at their points (from generated/shape.py)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SceneError
from ..generated import shape

QUADRATURE_ORDERS = tuple(sorted(shape.GAUSS))


@dataclass(frozen=True)
class Rule:
    """Points (xi, eta) in the unit square, the shape table there and weights × measure."""

    xi: np.ndarray
    eta: np.ndarray
    tab: np.ndarray  # (n_qp, 6, 12)
    wq: np.ndarray  # (n_qp,)


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    if n not in shape.GAUSS:
        raise SceneError("plate.quadrature", f"{n} Gauss points per direction is not available",
                         f"{QUADRATURE_ORDERS[0]} to {QUADRATURE_ORDERS[-1]}")
    points, weights = shape.GAUSS[n]
    return np.array(points), np.array(weights)


def area_rule(n: int, length: float, width: float) -> Rule:
    """n × n Gauss rule over an element of size length × width (dA = l w dξ dη)."""
    p, wts = _gauss(n)
    xi, eta = np.meshgrid(p, p, indexing="ij")
    xi, eta = xi.ravel(), eta.ravel()
    wq = np.outer(wts, wts).ravel() * length * width
    return Rule(xi, eta, shape.table(xi, eta, length, width), wq)


EDGE_COORDS = {"eta0": ("eta", 0.0), "xi1": ("xi", 1.0), "eta1": ("eta", 1.0), "xi0": ("xi", 0.0)}


def edge_rule(edge: str, n: int, length: float, width: float) -> Rule:
    """n-point Gauss rule along an element edge ("eta0", "xi1", "eta1", "xi0"), ds = l dξ or w dη."""
    p, wts = _gauss(n)
    fixed, value = EDGE_COORDS[edge]
    if fixed == "eta":
        xi, eta, measure = p, np.full_like(p, value), length
    else:
        xi, eta, measure = np.full_like(p, value), p, width
    return Rule(xi, eta, shape.table(xi, eta, length, width), wts * measure)
