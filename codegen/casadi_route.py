"""The same densities through CasADi's automatic differentiation: the independent route.

Tests compare the SymPy-generated gradients and Hessians with these (agreement ~1e-15).
CasADi could also emit C behind the same kernel signature if a SymPy derivation ever
became too slow; today SymPy's CSE output is readable and as short, so it is the emitter.
"""

from __future__ import annotations

from functools import cache
from types import ModuleType, SimpleNamespace

import numpy as np

from .effects import EFFECTS, ELEC_QUANTITIES, LAMINATE_EFFECTS, MECH_QUANTITIES, elec_quantity
from .effects.bundles import FUSED, LAMINATE_FUSED

ALL_EFFECTS = (*EFFECTS, *FUSED, *LAMINATE_EFFECTS, *LAMINATE_FUSED)


@cache
def point_function(name: str):
    """casadi.Function (v, p) -> (W, dW, H) for effect ``name`` on its compact variables."""
    import casadi as ca

    effect: ModuleType = {e.NAME: e for e in ALL_EFFECTS}[name]
    g: dict[str, object] = {}
    parts = []
    for q in effect.MECH:
        s = ca.SX.sym(q, 3)
        g[q] = [s[i] for i in range(3)]
        parts.append(s)
    for q in effect.ELEC:
        s = ca.SX.sym(q)
        g[q] = s
        parts.append(s)
    p = {n: ca.SX.sym(n) for n in effect.PARAMS}
    v = ca.vertcat(*parts)
    w = effect.density(g, p, SimpleNamespace(atan2=ca.atan2, sqrt=ca.sqrt))
    h, grad = ca.hessian(w, v)
    return ca.Function(name, [v, ca.vertcat(*p.values())], [w, grad, h])


def g_index(name: str) -> list[int]:
    """Positions of the effect's compact variables in the full g (18 entries, 15 + 3 per
    layer for a kernel over several piezoelectric layers)."""
    effect = {e.NAME: e for e in ALL_EFFECTS}[name]
    index = [3 * MECH_QUANTITIES.index(q) + c for q in effect.MECH for c in range(3)]
    elec = [elec_quantity(q) for q in effect.ELEC]
    return index + [15 + len(ELEC_QUANTITIES) * k + ELEC_QUANTITIES.index(b) for b, k in elec]


def evaluate(name: str, g: np.ndarray, param: np.ndarray):
    """W (n,), dW (n, ng), H (n, ng, ng) on full g vectors (n, ng), by CasADi AD."""
    fn = point_function(name)
    idx = g_index(name)
    n, ng = g.shape
    w = np.empty(n)
    dw = np.zeros((n, ng))
    h = np.zeros((n, ng, ng))
    for i in range(n):
        wi, gi, hi = fn(g[i, idx], param)
        w[i] = float(wi)
        dw[i, idx] = np.asarray(gi).ravel()
        h[i, np.ix_(idx, idx)[0], np.ix_(idx, idx)[1]] = np.asarray(hi)
    return w, dw, h
