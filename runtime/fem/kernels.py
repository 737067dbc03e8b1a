"""Load the generated kernels, C (``piezoancf._kernels``) or numpy, behind one API.

The C extension is compiled from generated/ at install time; the numpy kernels are the
same CSE'd arithmetic printed as Python. ``load_backend("c")`` with no usable extension is
an error, never a silent fallback; ``load_backend(None)`` picks C when it is built and
current, else numpy, and says which in ``Backend.reason``.
"""

from __future__ import annotations

import hashlib
import importlib
import json
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PiezoError
from ..generated import catalog

if TYPE_CHECKING:
    import scipy.sparse as sps

GENERATED_DIR = Path(catalog.__file__).resolve().parent
BACKENDS = ("c", "python")


class KernelError(PiezoError):
    """A kernel returned a non-finite result; ``element`` is the batch index."""

    def __init__(self, effect: str, element: int) -> None:
        self.effect = effect
        self.element = element
        super().__init__(f"{effect} kernel: non-finite energy, force or Jacobian in element "
                         f"{element} (degenerate or inverted geometry?)")


class BackendError(PiezoError):
    pass


@dataclass(frozen=True)
class EffectInfo:
    name: str
    mech: tuple[str, ...]
    elec: tuple[str, ...]
    params: tuple[str, ...]
    nv: int
    ndof: int
    ops: dict[str, int]
    components: tuple[str, ...]  # a fused kernel's effects; (name,) for a single effect
    fields: tuple[str, ...]  # the fields it acts on ("mechanical", "electric")
    layers: int = 1  # φ fields in eE (12 coordinates each): 2 for laminate_coupled2

    @property
    def fused(self) -> bool:
        return len(self.components) > 1

    @property
    def slot(self) -> slice:
        """Where the kernel's unknowns sit in an element's [e_P; e_E] (sizes: the catalog's
        fields on the element's nodes)."""
        n_mech = catalog.NODES_PER_ELEMENT * len(catalog.FIELDS["mechanical"])
        n_elec = catalog.NODES_PER_ELEMENT * len(catalog.FIELDS["electric"]) * self.layers
        return slice(0 if self.mech else n_mech, n_mech + (n_elec if self.elec else 0))


EFFECT_INFO: dict[str, EffectInfo] = {
    name: EffectInfo(name=name, **spec) for name, spec in catalog.EFFECTS.items()
}
#: the kernels of layered sections (FORMULATION §13): loaded on every backend like the
#: others, but apart from EFFECT_INFO, whose entries the assembly and the fused-kernel
#: matching walk (a scene without layers never sees these)
LAMINATE_INFO: dict[str, EffectInfo] = {
    name: EffectInfo(name=name, **spec)
    for name, spec in catalog.LAMINATE_EFFECTS.items()
}


def _as_c_array(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    return np.ascontiguousarray(a, dtype=np.float64)


class Kernel:
    """One effect's element kernel on one backend.

    ``element(tab, wq, param, eP, eE, want_f, want_K)`` evaluates a batch of elements of
    one size and returns ``(W, f, K)`` (``None`` for what was not asked); ``point(g, p)``
    evaluates the point density on full 18-vectors (tests). ``element(..., out=(W, f, K))``
    lets the C kernels write into the caller's arrays (float64, C order, the shapes of the
    result) instead of new ones; the Python kernels return new arrays.
    """

    def __init__(self, info: EffectInfo, backend: str) -> None:
        self.info = info
        self.backend = backend
        self.calls = 0  # kernel invocations (one per batch), so tests can count them

    @property
    def name(self) -> str:
        return self.info.name

    def element(self, tab: np.ndarray, wq: np.ndarray, param: np.ndarray,
                eP: np.ndarray | None, eE: np.ndarray | None, want_f: bool = True,
                want_K: bool = True, out: tuple[np.ndarray, ...] | None = None,
                ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        raise NotImplementedError

    def point(self, g: np.ndarray, param: np.ndarray):
        raise NotImplementedError

    def _n_elem(self, eP: np.ndarray | None, eE: np.ndarray | None) -> int:
        if self.info.mech:
            if eP is None:
                raise ValueError(f"{self.name} kernel needs mechanical coordinates eP")
            return int(eP.shape[0])
        if eE is None:
            raise ValueError(f"{self.name} kernel needs electric coordinates eE")
        return int(eE.shape[0])


class NumpyKernel(Kernel):
    def __init__(self, info: EffectInfo, module: ModuleType) -> None:
        super().__init__(info, "python")
        self.module = module

    def element(self, tab, wq, param, eP, eE, want_f=True, want_K=True, out=None):
        self.calls += 1
        n = self._n_elem(eP, eE)
        w, f, k = self.module.element(tab, wq, np.asarray(param), eP, eE, want_f or want_K, want_K)
        if not want_f:
            f = None
        for arrays in (w, f, k):
            if arrays is not None and not np.all(np.isfinite(arrays)):
                bad = ~np.isfinite(arrays.reshape(n, -1)).all(axis=1)
                raise KernelError(self.name, int(np.argmax(bad)))
        return w, f, k

    def point(self, g, param):
        return self.module.point(np.asarray(g), np.asarray(param))


class CKernel(Kernel):
    def __init__(self, info: EffectInfo, ffi: Any, lib: Any) -> None:
        super().__init__(info, "c")
        self.ffi = ffi
        self._element = getattr(lib, f"pz_{info.name}_element")
        self._point = getattr(lib, f"pz_{info.name}_point")

    def _ptr(self, a: np.ndarray | None) -> Any:
        # from_buffer: 0.17 µs against 1.1 for a cast of ctypes.data (8 per call), and the
        # cdata keeps the array alive for the call
        return self.ffi.NULL if a is None else self.ffi.from_buffer("double[]", a)

    def element(self, tab, wq, param, eP, eE, want_f=True, want_K=True, out=None):
        self.calls += 1
        tab = _as_c_array(tab)
        wq = _as_c_array(wq)
        param = _as_c_array(param)
        eP = _as_c_array(eP) if self.info.mech else None
        eE = _as_c_array(eE) if self.info.elec else None
        n = self._n_elem(eP, eE)
        ndof = self.info.ndof
        if out is not None:  # the caller's arrays (kept between calls: no page faults)
            w, f, k = out
            if w.shape != (n,) or (want_f and f.shape != (n, ndof)) or \
                    (want_K and k.shape != (n, ndof, ndof)) or \
                    not all(a.flags.c_contiguous and a.dtype == np.float64
                            for a in (w, f, k) if a is not None):
                raise ValueError(f"{self.name}: out arrays do not fit {n} elements of "
                                 f"{ndof} unknowns")
            f = f if want_f else None
            k = k if want_K else None
        else:
            w = np.empty(n)
            f = np.empty((n, ndof)) if want_f else None
            k = np.empty((n, ndof, ndof)) if want_K else None
        status = self._element(n, tab.shape[0], self._ptr(tab), self._ptr(wq), self._ptr(param),
                               self._ptr(eP), self._ptr(eE), self._ptr(w), self._ptr(f),
                               self._ptr(k))
        if status:
            raise KernelError(self.name, status - 1)
        return w, f, k

    def point(self, g, param):
        g = _as_c_array(np.atleast_2d(g))
        param = _as_c_array(param)
        n = g.shape[0]
        ng = 15 + 3 * self.info.layers  # r_x … r_xy, then φ, φ_x, φ_y per layer
        w, dw, h = np.empty(n), np.empty((n, ng)), np.empty((n, ng, ng))
        self._point(n, self._ptr(g), self._ptr(param), self._ptr(w), self._ptr(dw), self._ptr(h))
        return w, dw, h


@dataclass
class Backend:
    name: str
    reason: str
    kernels: dict[str, Kernel] = field(default_factory=dict)
    build_flags: str = ""
    _c: tuple[Any, Any] | None = None  # (ffi, lib) of the C extension

    def __getitem__(self, effect: str) -> Kernel:
        return self.kernels[effect]

    def scatter_upper(self, plan: ScatterPlan, values: np.ndarray, out: np.ndarray,
                      elements: slice = slice(None)) -> None:
        """out += the symmetric element matrices ``values`` (n, nd, nd) of ``elements``,
        by their upper triangles, into the upper CSR entries the ``plan`` names (the lower
        ones are mirrored afterwards: ``copy_entries``)."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        index = plan.map[elements]
        if self._c is not None:
            ffi, lib = self._c
            lib.pz_scatter_upper(values.shape[0], values.shape[1], plan.local.size,
                                 ffi.from_buffer("int[]", plan.local),
                                 ffi.from_buffer("int[]", index),
                                 ffi.from_buffer("double[]", values),
                                 ffi.from_buffer("double[]", out))
            return
        upper = values.reshape(values.shape[0], -1)[:, plan.local].ravel()
        index = index.ravel()
        keep = index >= 0
        out += np.bincount(index[keep], weights=upper[keep], minlength=out.size)

    def element_forces(self, dofs: np.ndarray, f: np.ndarray, n_full: int,
                       mass: np.ndarray | None = None,
                       vdot: np.ndarray | None = None) -> np.ndarray:
        """The full force vector (``n_full``) of the element forces ``f`` (n, nd) at their
        coordinates ``dofs`` (n, nd; int32), with the inertia ``mass`` @ v̇_e (the element
        mass on the first mass.shape[0] of each element's coordinates, ``vdot`` full-length)
        added when ``vdot`` is given. ``f`` is left as it is."""
        n_mass = 0 if vdot is None or mass is None else mass.shape[0]
        if self._c is not None:
            ffi, lib = self._c
            out = np.empty(n_full)
            status = lib.pz_element_forces(
                f.shape[0], f.shape[1], ffi.from_buffer("int[]", dofs),
                ffi.from_buffer("double[]", _as_c_array(f)), n_mass,
                ffi.from_buffer("double[]", _as_c_array(mass)) if n_mass else ffi.NULL,
                ffi.from_buffer("double[]", _as_c_array(vdot)) if n_mass else ffi.NULL,
                n_full, ffi.from_buffer("double[]", out))
            if status == 0:  # else an element mass the helper is not built for: numpy's
                return out
        if n_mass:
            assert mass is not None and vdot is not None
            f = f.copy()
            f[:, :n_mass] += vdot[dofs[:, :n_mass]] @ mass
        return np.bincount(dofs.ravel(), weights=f.ravel(), minlength=n_full)

    def copy_entries(self, dst: np.ndarray, src: np.ndarray, out: np.ndarray) -> None:
        """out[dst] = out[src] (int32 positions)."""
        if self._c is not None:
            ffi, lib = self._c
            lib.pz_copy_entries(dst.size, ffi.from_buffer("int[]", dst),
                                ffi.from_buffer("int[]", src),
                                ffi.from_buffer("double[]", out))
            return
        out[dst] = out[src]


@dataclass
class ScatterPlan:
    """Where the element matrices' upper triangles go in the CSR data (int32 arrays):
    ``local`` the flat local positions a nd + b (a <= b) and ``map`` (n_elem, len(local))
    the CSR position of each one's global upper entry (-1: a fixed unknown's). ``map``'s
    rows must be C-contiguous slices (one element block after another)."""

    local: np.ndarray
    map: np.ndarray


def scale_upper(matrix: sps.csr_matrix, upper: tuple[np.ndarray, np.ndarray, np.ndarray],
                scale: np.ndarray, transpose: np.ndarray | None) -> tuple[np.ndarray, float]:
    """The upper triangle of diag(scale) A diag(scale) for the CSR matrix A, on the pattern
    ``upper`` = (src, indices, indptr): src the position in A of each entry (-1: a diagonal
    A does not store, 0). Also max |scaled a_ij - scaled a_ji| (``transpose``: the position
    of each entry's mirror in A; 0.0 when None). int32 index arrays; in C when the kernels
    are built, else numpy."""
    src, indices, indptr = upper
    c = c_helpers()
    if c is None:
        stored = src >= 0
        a = np.where(stored, matrix.data[src], 0.0)
        rows = np.repeat(np.arange(indptr.size - 1), np.diff(indptr))
        weight = scale[rows] * scale[indices]
        asym = 0.0
        if transpose is not None:
            mirror = np.where(stored, matrix.data[transpose[np.where(stored, src, 0)]], 0.0)
            asym = float(np.max(np.abs(a - mirror) * weight, initial=0.0))
        return a * weight, asym
    ffi, lib = c

    arrays = [np.ascontiguousarray(a, dtype=np.int32) for a in (indptr, indices, src)]
    data = np.ascontiguousarray(matrix.data, dtype=np.float64)
    s = np.ascontiguousarray(scale, dtype=np.float64)
    t = None if transpose is None else np.ascontiguousarray(transpose, dtype=np.int32)
    out = np.empty(src.size)
    asym = lib.pz_scale_upper(indptr.size - 1, *(ffi.from_buffer("int[]", a) for a in arrays),
                              ffi.from_buffer("double[]", data),
                              ffi.from_buffer("double[]", s),
                              ffi.NULL if t is None else ffi.from_buffer("int[]", t),
                              ffi.from_buffer("double[]", out))
    return out, float(asym)


def c_helpers() -> tuple[Any, Any] | None:
    """The C extension's (ffi, lib) when it is built and current, else None."""
    try:
        return load_backend(None)._c
    except BackendError:
        return None


def manifest() -> dict:
    return json.loads((GENERATED_DIR / "manifest.json").read_text())


def check_generated_files() -> list[str]:
    """Generated files whose sha256 differs from the manifest (hand edits)."""
    files = manifest()["files"]
    bad = []
    for name, digest in files.items():
        path = GENERATED_DIR / name
        if not path.exists() or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            bad.append(name)
    return bad


def _load_c() -> tuple[Any, Any, str]:
    """The C extension, or a reason it cannot be used."""
    try:
        ext = importlib.import_module("piezoancf._kernels")
    except ImportError as exc:
        raise BackendError(f"the C kernels are not built ({exc}); install the package with a "
                           "C compiler (make build) or use --backend python") from exc
    ffi, lib = ext.ffi, ext.lib
    compiled = ffi.string(lib.pz_signature()).decode()
    expected = manifest()["codegen_signature"]
    if lib.pz_abi_version() != catalog.ABI_VERSION or compiled != expected:
        raise BackendError(f"the C kernels are stale (built from codegen signature {compiled}, "
                           f"generated/ is {expected}): rebuild with make build")
    return ffi, lib, ffi.string(lib.pz_build_flags()).decode()


@cache
def load_backend(name: str | None = None) -> Backend:
    """The kernels of every effect on backend ``name`` ("c", "python" or None for auto)."""
    if name not in (None, *BACKENDS):
        raise BackendError(f"backend: {name!r} is not a backend; allowed: {', '.join(BACKENDS)}")
    if name in (None, "c"):
        try:
            ffi, lib, flags = _load_c()
        except BackendError as exc:
            if name == "c":
                raise
            reason = f"python kernels: {exc}"
        else:
            backend = Backend("c", "C kernels (built)" if name is None else "C kernels (asked)",
                              build_flags=flags, _c=(ffi, lib))
            for info in (*EFFECT_INFO.values(), *LAMINATE_INFO.values()):
                backend.kernels[info.name] = CKernel(info, ffi, lib)
            return backend
    else:
        reason = "python kernels (asked)"
    backend = Backend("python", reason)
    for info in (*EFFECT_INFO.values(), *LAMINATE_INFO.values()):
        module = importlib.import_module(f"piezoancf.generated.{info.name}")
        backend.kernels[info.name] = NumpyKernel(info, module)
    return backend
