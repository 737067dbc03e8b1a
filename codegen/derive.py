"""Gradient, Hessian and common-subexpression elimination of each effect's density (SymPy).

Per effect the kernels see a compact vector ``v`` of the quantities that effect reads
(3 per mechanical quantity, 1 per electric one) and a parameter vector ``p``. Three
variants are derived and CSE'd separately, so a force-only call never pays for the Hessian:
``w`` (energy), ``wg`` (energy and gradient), ``wgh`` (energy, gradient, Hessian).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType, SimpleNamespace

import sympy as sp

from .effects import ELEC_QUANTITIES, MECH_QUANTITIES, TABLE_ROW, elec_quantity
from .fields import FIELDS, SHAPE_FUNCTIONS

SYMPY_OPS = SimpleNamespace(atan2=sp.atan2, sqrt=sp.sqrt)


@dataclass(frozen=True)
class Variant:
    """A CSE'd assignment list: temporaries, then outputs as (target, expression)."""

    temporaries: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[tuple[str, int, sp.Expr], ...]  # ("W" | "dW" | "H", flat index, expression)
    ops: int


@dataclass(frozen=True)
class Derived:
    name: str
    doc: str
    mech: tuple[str, ...]
    elec: tuple[str, ...]
    params: tuple[str, ...]
    param_doc: dict[str, str]
    variables: tuple[sp.Symbol, ...]
    variable_names: tuple[str, ...]
    variable_g_index: tuple[int, ...]  # position of each compact variable in the full 18-vector g
    mech_rows: tuple[int, ...]  # shape-table row of each mechanical quantity
    elec_rows: tuple[int, ...]
    density: sp.Expr
    variants: dict[str, Variant]
    components: tuple[str, ...]  # the effects a fused kernel sums; (name,) for a single effect
    elec_layers: tuple[int, ...] = ()  # the piezoelectric layer of each electric quantity

    @property
    def nv(self) -> int:
        return len(self.variables)

    @property
    def layers(self) -> int:
        """The φ fields it reads (eE holds 12 coordinates per layer); 1 without any."""
        return 1 + max(self.elec_layers, default=0)

    @property
    def ng(self) -> int:
        """Length of the full point vector g: 15 mechanical, then 3 per layer."""
        return 15 + len(ELEC_QUANTITIES) * self.layers

    @property
    def ndof(self) -> int:
        mech = SHAPE_FUNCTIONS * len(FIELDS["mechanical"]["vector"])
        return (mech if self.mech else 0) + (SHAPE_FUNCTIONS * self.layers if self.elec else 0)


def effect_symbols(effect: ModuleType | SimpleNamespace):
    """Symbols of the compact variables (and where they sit in the full g) and parameters."""
    g: dict[str, object] = {}
    variables, names, g_index = [], [], []
    for q in effect.MECH:
        comps = [sp.Symbol(f"{q}_{c}", real=True) for c in range(3)]
        g[q] = comps
        variables += comps
        names += [f"{q}_{c}" for c in range(3)]
        g_index += [3 * MECH_QUANTITIES.index(q) + c for c in range(3)]
    for q in effect.ELEC:
        s = sp.Symbol(q, real=True)
        g[q] = s
        variables.append(s)
        names.append(q)
        base, layer = elec_quantity(q)
        g_index.append(15 + len(ELEC_QUANTITIES) * layer + ELEC_QUANTITIES.index(base))
    params = {name: sp.Symbol(f"p_{name}", real=True) for name in effect.PARAMS}
    return g, params, tuple(variables), tuple(names), tuple(g_index)


def _cse(outputs: list[tuple[str, int, sp.Expr]]) -> Variant:
    exprs = [e for _, _, e in outputs]
    temps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic",
                            order="canonical")
    ops = sum(sp.count_ops(e) for _, e in temps) + sum(sp.count_ops(e) for e in reduced)
    return Variant(
        temporaries=tuple(temps),
        outputs=tuple((kind, idx, e) for (kind, idx, _), e in zip(outputs, reduced, strict=True)),
        ops=int(ops),
    )


def derive(effect: ModuleType | SimpleNamespace) -> Derived:
    g, params, variables, names, g_index = effect_symbols(effect)
    w = effect.density(g, params, SYMPY_OPS)
    grad = [sp.diff(w, v) for v in variables]
    nv = len(variables)
    hess_upper = {(i, j): sp.diff(grad[i], variables[j]) for i in range(nv) for j in range(i, nv)}
    out_w = [("W", 0, w)]
    out_g = out_w + [("dW", i, grad[i]) for i in range(nv)]
    # Only the upper triangle is derived; the printers write both triangles from it.
    out_h = out_g + [("H", i * nv + j, e) for (i, j), e in hess_upper.items() if e != 0]
    variants = {"w": _cse(out_w), "wg": _cse(out_g), "wgh": _cse(out_h)}
    return Derived(
        name=effect.NAME,
        doc=(effect.__doc__ or "").strip(),
        mech=tuple(effect.MECH),
        elec=tuple(effect.ELEC),
        params=tuple(effect.PARAMS),
        param_doc=dict(effect.PARAM_DOC),
        variables=variables,
        variable_names=names,
        variable_g_index=g_index,
        mech_rows=tuple(TABLE_ROW[q] for q in effect.MECH),
        elec_rows=tuple(TABLE_ROW[elec_quantity(q)[0]] for q in effect.ELEC),
        density=w,
        variants=variants,
        components=tuple(getattr(effect, "COMPONENTS", (effect.NAME,))),
        elec_layers=tuple(elec_quantity(q)[1] for q in effect.ELEC),
    )
