"""Factorizations of the Newton matrix: banded Cholesky, bordered Cholesky, SuperLU, PARDISO.

Every matrix is first scaled symmetrically (1/sqrt|K_ii|, multiplier rows by their partner
column), so the mechanical (≈ E h) and electric (≈ χ/h) entries have one size. Then:

- ``banded``: symmetric, positive diagonal, no multipliers (mechanical statics, the
  dynamic matrix M/(βh²) + K): LAPACK banded Cholesky (dpbtrf/dpbtrs) on the smaller band
  of the natural (mesh) order and reverse Cuthill–McKee.
- ``bordered``: the same with a few multiplier rows [A Cᵀ; C 0] (joints): A banded, the
  multipliers through the m×m Schur complement S = C A⁻¹ Cᵀ.
- ``pardiso_spd``: when ``pypardiso`` is installed, the positive definite matrices of
  PARDISO_MIN_SIZE unknowns or more go to PARDISO's Cholesky (nested dissection or minimum
  degree: about half the banded flops on a square plate, and faster from about a thousand
  unknowns) instead of the banded one; ``pardiso_spd_bordered`` the same for A with a few
  multipliers, through the Schur complement as ``bordered``.
- ``banded_ldlt``: symmetric with positive and negative diagonal entries (a coupled
  Newton matrix: the mechanical block positive, the electric block negative definite, a
  quasi-definite matrix), no multipliers: the pivot-free banded LDLᵀ in C
  (``pz_band_ldlt``) on the same band order. A quasi-definite matrix keeps every pivot's
  sign, so a flipped one (a mechanical block that is not positive definite: buckling, a
  modal shift past an eigenvalue) or a factor whose entries grew (backward error) sends
  the matrix on to a pivoting path; ``bordered_ldlt`` the same with a few multipliers,
  through the Schur complement as ``bordered``. Up to LDLT_MAX_WORK when PARDISO is
  there (BANDED_MAX_WORK otherwise).
- ``pardiso``: the rest (indefinite: electric unknowns, many multipliers) when
  ``pypardiso`` is installed (symmetric indefinite mode, at every size);
  ``pardiso_bordered`` the same for an indefinite A with a few multipliers, through the
  Schur complement (on the whole matrix the multipliers' zero pivots would be perturbed
  and every solve refined). The PARDISO modes read the upper triangle and keep their
  analysis (ordering, symbolic factorization) per sparsity pattern.
- ``superlu``: scipy's splu in symmetric mode on the mesh's nested-dissection ordering
  (the indefinite matrices that are not quasi-definite without ``pypardiso``, those
  beyond the LDLᵀ's work limit, and unsymmetric ones).

A matrix a Cholesky or the LDLᵀ rejects (not positive or quasi-definite, or a pivot so
small the matrix is numerically singular) is factorized by PARDISO's indefinite mode or
SuperLU instead.
PIEZOANCF_SOLVER forces a choice (auto, superlu, banded, pardiso).
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sps
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

from ..errors import SceneError
from ..fem import kernels
from ..fem.kernels import scale_upper

SOLVER_ENV = "PIEZOANCF_SOLVER"
SOLVER_CHOICES = ("auto", "superlu", "banded", "pardiso")
# Banded Cholesky costs ≈ n b² flops. Measured on the square cantilever plate (one OpenBLAS
# thread, best of 3, ms, banded dpbtrf+dpbtrs against SuperLU on nested dissection):
#   4×4  n=180   b=62:  0.06 vs 1.3;   16×16 n=2448  b=170: 3.6 vs 44;
#   32×32 n=9504 b=314: 39 vs 141;     40×40 n=14760 b=386: 77 vs 296 (n b² = 2.2e9).
# The banded path wins at every size measured; the cost grows as n b² ∝ N⁴ against
# SuperLU's ∝ N³, so beyond about twice the largest measured work SuperLU is kept.
BANDED_MAX_WORK = 5e9
MAX_BORDER = 64  # multiplier rows solved through a dense Schur complement
# A scaled (unit-diagonal) SPD matrix with a Cholesky pivot below this is numerically
# singular (a free rigid-body motion gives ≈ 1e-16; thin plates h/L = 1e-4 ≈ 1e-8)
PIVOT_FLOOR = 1e-12
# after the Cholesky rejected a matrix, the next RETRY_AFTER factorizations go straight to
# SuperLU/PARDISO (an indefinite problem does not pay a failed Cholesky every iteration);
# then the Cholesky is tried again, so a problem that becomes positive again uses it
RETRY_AFTER = 8
SYMMETRY_TOL = 1e-10  # |a_ij - a_ji| on the scaled matrix (entries ≤ 1)
# PARDISO's indefinite mode against SuperLU on paper-4.1 (coupled; ms per factorization +
# solve, best of 3; the first, with the analysis, in brackets): 3×3 n=138: 0.24 vs 0.57;
# 6×6 n=435: 0.74 (3.2) vs 2.3 (3.6); 12×12 n=1515: 2.5 (10.6) vs 10.6 (14.1); 40×40: 70 vs
# 233. It is used at every size. PARDISO's Cholesky against the banded one (square plate):
# 8×8 n=648: 0.75 (3.9) vs 0.71 (3.1); 12×12 n=1404: 1.6 (7.4) vs 1.8 (6.6); 16×16: 3.0 vs
# 4.1; 32×32: 20 vs 41. It is used from PARDISO_MIN_SIZE unknowns.
PARDISO_MIN_SIZE = 1000
# PARDISO's fill-reducing ordering: minimum degree (iparm(2) = 0) below PARDISO_AMD_MAX
# unknowns, METIS nested dissection (2) above. ms, one thread, analysis + factorization:
#   square plate 16×16: 4.9 + 1.5 against 6.0 + 1.6;  32×32: 16 + 9.2 against 29 + 13;
#   64×64 n=37k: 88 + 73 against 129 + 58;  paper-4.1 40×40 n=15k: 112 + 86 against 110 + 76
PARDISO_AMD_MAX = 10000
# sparsity patterns (and their band plans, SuperLU maps) kept for reuse, most recent last:
# the band plan of a 16×16 plate costs about one factorization
PATTERN_CACHE_SIZE = 4
# The quasi-definite banded LDLᵀ (pz_band_ldlt, n b² flops) against PARDISO's indefinite
# mode on coupled matrices (`piezoancf bench solvers`, docs/performance.md): its solve is
# 2–3× faster at every size measured, its factorization as fast or faster up to n b² ≈ 1e8
# (paper-4.4 6×6 at 6.9e6: 4.4 against 4.9 ms; 12×12 at 6.6e7: 18.6–25 against 21 ms;
# paper-4.1 16×16 at 7.6e7: 24 against 17 ms) and 2–3× slower beyond (24×24, 40×40)
LDLT_MAX_WORK = 1e8
# The LDLᵀ's backward error is ≲ n ε max_i (|L||D||L|ᵀ)_ii on the unit-diagonal scaled
# matrix (Higham, Accuracy and Stability §10.4): a factor whose rows grew beyond this is
# refused. Measured on the coupled Newton matrices (paper-4.1, paper-4.4, 6×6 and 12×12):
# at most 1.022
LDLT_MAX_GROWTH = 1e3


class SingularMatrix(Exception):
    pass


def solver_choice(value: str | None = None) -> str:
    """The solver named by ``value`` or the environment (PIEZOANCF_SOLVER), checked."""
    choice = (os.environ.get(SOLVER_ENV, "auto") if value is None else value).strip().lower()
    choice = choice or "auto"
    # bad input like a scene key's: one line naming the variable (the CLI exits with 2)
    if choice not in SOLVER_CHOICES:
        raise SceneError(SOLVER_ENV, f"unknown linear solver {choice!r}",
                         ", ".join(SOLVER_CHOICES))
    if choice == "pardiso" and not pardiso_available():
        raise SceneError(SOLVER_ENV, "pardiso needs the pypardiso package, which is not "
                         "installed", "auto, superlu, banded, or pip install piezoancf[fast]")
    return choice


_PYPARDISO: Any = None  # the module, once imported (False: not installed)


@contextlib.contextmanager
def _mkl_path_given() -> Iterator[None]:
    """pypardiso looks for MKL on every solver it makes (one already on import), by a
    recursive search of the environment when ``find_library`` fails, as in a venv: 160 ms
    each here. A pip-installed MKL sits in <prefix>/lib: hand that path to pypardiso
    (its PYPARDISO_MKL_RT variable) unless the user set one."""
    found = sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmkl_rt.so*")), key=len)
    if "PYPARDISO_MKL_RT" in os.environ or not found:
        yield
        return
    os.environ["PYPARDISO_MKL_RT"] = found[0]
    try:
        yield
    finally:
        os.environ.pop("PYPARDISO_MKL_RT", None)


def _pypardiso() -> Any:
    """The pypardiso module, or None when it is not installed (or MKL does not load)."""
    global _PYPARDISO
    if _PYPARDISO is None:
        try:
            with _mkl_path_given():
                import pypardiso
            _PYPARDISO = pypardiso
        except (ImportError, OSError):
            _PYPARDISO = False
    return _PYPARDISO or None


def pardiso_available() -> bool:
    return _pypardiso() is not None


# ---------------------------------------------------------------- one BLAS thread
def _openblas_threads() -> dict[str, tuple[Any, Any]]:
    """(set, get) the number of threads of each bundled OpenBLAS, by the package that
    bundles it: scipy's (scipy.linalg, LAPACK) and numpy's (numpy.linalg, ``@``): two
    libraries, each with its own threads."""
    found = {}
    for module, names in ((scipy, ("scipy_openblas_set_num_threads",
                                   "scipy_openblas_get_num_threads")),
                          (np, ("scipy_openblas_set_num_threads64_",
                                "scipy_openblas_get_num_threads64_"))):
        root = Path(module.__file__).resolve().parent.parent / f"{module.__name__}.libs"
        for path in glob.glob(str(root / "libscipy_openblas*.so*")):
            try:
                lib = ctypes.CDLL(path)
                found[module.__name__] = (getattr(lib, names[0]), getattr(lib, names[1]))
                break
            except (OSError, AttributeError):
                continue
    return found


_BLAS_THREADS: dict[str, tuple[Any, Any]] | None = None  # None: not looked up yet
#: the packages whose OpenBLAS an enclosing ``one_blas_thread`` already holds at one thread
_HELD: dict[str, int] = {}


@contextlib.contextmanager
def one_blas_thread(*packages: str) -> Iterator[None]:
    """Dense work on one OpenBLAS thread, in the libraries of ``packages`` ("scipy" when
    none is named; "numpy"): the banded factorization's blocks (≤ the bandwidth) and the
    reduced sweep's tall-skinny products are too small to share, and two spin-waiting
    threads on this 2-core machine under load measured 3-4× slower (16×16 band: 14 ms
    against 3.6 ms; once 290 ms at 8×8; a 12837×25 complex product 8 against 0.4 ms).
    Nested inside one for the same packages it does nothing (a dynamic run holds one
    around its steps, so its thousands of solves do not switch the library each time)."""
    global _BLAS_THREADS
    names = packages or ("scipy",)
    if all(_HELD.get(name, 0) for name in names):
        yield
        return
    if _BLAS_THREADS is None:
        _BLAS_THREADS = _openblas_threads()
    libraries = [_BLAS_THREADS[p] for p in names if p in _BLAS_THREADS]
    before = [get() for _, get in libraries]
    for set_threads, _ in libraries:
        set_threads(1)
    for name in names:
        _HELD[name] = _HELD.get(name, 0) + 1
    try:
        yield
    finally:
        for name in names:
            _HELD[name] -= 1
        for (set_threads, _), n in zip(libraries, before, strict=True):
            set_threads(n)


# ---------------------------------------------------------------- factorizations
class Factorization:
    """A scaled factorization; ``solve`` can be called many times (modified Newton reuses
    it while the iteration contracts). Subclasses solve the scaled system."""

    backend = "none"

    def __init__(self, scale: np.ndarray, matrix: sps.csr_matrix) -> None:
        self.scale = scale
        self.matrix = matrix  # unscaled: the residual check multiplies by the scale
        self.checked = False  # the residual of a solve was checked once

    def _solve_scaled(self, b: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        b = self.scale * rhs
        with np.errstate(all="ignore"):
            y = self._solve_scaled(b)
        if not np.isfinite(y).all():
            raise SingularMatrix("the factorization produced non-finite values")
        x = self.scale * y
        if not self.checked:
            self._check(rhs, x)
        return x

    def _check(self, rhs: np.ndarray, x: np.ndarray) -> None:
        """A numerically singular matrix solves to garbage: the scaled residual of the
        first solve ``x`` of ``rhs`` must be small (modified Newton solves with one
        factorization many times; a matrix-vector product each was 8 % of a 4×4
        pendulum's run)."""
        b = self.scale * rhs
        err = float(np.linalg.norm(self.scale * (self.matrix @ x) - b))
        size = max(float(np.linalg.norm(b)), 1e-300)
        if err > 1e-6 * size:
            raise SingularMatrix(f"the linear solve is inaccurate (relative residual "
                                 f"{err / size:.1e})")
        self.checked = True


class SuperLUFactorization(Factorization):
    backend = "superlu"

    def __init__(self, lu: Any, scale: np.ndarray, perm: np.ndarray,
                 matrix: sps.csr_matrix) -> None:
        super().__init__(scale, matrix)
        self.lu = lu
        self.perm = perm

    def _solve_scaled(self, b: np.ndarray) -> np.ndarray:
        y = np.empty_like(b)
        y[self.perm] = self.lu.solve(b[self.perm])
        return y


class BorderedFactorization(Factorization):
    """A factorization of the block A (unknowns ``order``, all when None; subclasses solve
    with it); with multipliers (rows ``border``, C their rows of the matrix in A's order)
    the bordered system [A Cᵀ; C 0] through the m×m Schur complement S = C A⁻¹ Cᵀ."""

    def __init__(self, order: np.ndarray | None, border: np.ndarray, c: np.ndarray | None,
                 scale: np.ndarray, matrix: sps.csr_matrix) -> None:
        super().__init__(scale, matrix)
        self.order = order
        self.border = border
        self.c = c
        if c is not None:
            self.x_c = self._a_solve(c.T)  # A⁻¹ Cᵀ
            s = c @ self.x_c
            d = np.sqrt(np.abs(np.diag(s)))
            if not np.all(d > 0):
                raise _NotPositive("a multiplier acts on no unknown")
            try:  # S is positive definite when the multipliers are independent
                self.s_chol = scipy.linalg.cho_factor(s / np.outer(d, d))
            except np.linalg.LinAlgError as exc:
                raise _NotPositive("dependent multipliers") from exc
            if np.min(np.diag(self.s_chol[0])) ** 2 < PIVOT_FLOOR:
                raise _NotPositive("dependent multipliers")
            # S⁻¹ itself (m ≤ MAX_BORDER): a product per solve instead of a triangular
            # solve through scipy's checks (a third of a 4×4 pendulum's solve)
            self.s_inv = scipy.linalg.cho_solve(self.s_chol, np.eye(d.size)) / np.outer(d, d)

    def _a_solve(self, b: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _solve_scaled(self, b: np.ndarray) -> np.ndarray:
        if self.order is None:
            return self._a_solve(b)
        y = np.empty_like(b)
        u = self._a_solve(b[self.order])
        if self.c is not None:
            lam = self.s_inv @ (self.c @ u - b[self.border])  # solve() checks the result
            u = u - self.x_c @ lam
            y[self.border] = lam
        y[self.order] = u
        return y


class BandedFactorization(BorderedFactorization):
    """LAPACK's banded Cholesky of A (band storage, in band order ``order``). Its solves
    run in one C call (``pz_bordered_band_solve``: scaling, both substitutions, the
    multipliers) when the C helpers are built, else through dpbtrs and numpy."""

    def __init__(self, chol: np.ndarray, order: np.ndarray, border: np.ndarray,
                 c: np.ndarray | None, scale: np.ndarray, matrix: sps.csr_matrix) -> None:
        self.chol = np.asfortranarray(chol)
        self.backend = "bordered" if border.size else "banded"
        super().__init__(order, border, c, scale, matrix)
        self._c_solve = _c_band_solve(self)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        if self._c_solve is None:
            return super().solve(rhs)
        x = self._c_solve(rhs)
        if not self.checked:
            self._check(rhs, x)
        return x

    def _a_solve(self, b: np.ndarray) -> np.ndarray:
        with one_blas_thread():
            x, info = lapack.dpbtrs(self.chol, b, lower=1)
        if info != 0:
            raise SingularMatrix(f"LAPACK dpbtrs: info {info}")
        return x


def _c_band_solve(f: BandedFactorization) -> Callable[[np.ndarray], np.ndarray] | None:
    """``f``'s solve as one call into the C helpers (None when they are not built): its
    arrays are laid out and their pointers taken once, a solve passes only rhs and y."""
    helpers = kernels.c_helpers()
    if helpers is None:
        return None
    ffi, lib = helpers
    n = f.scale.size
    assert f.order is not None
    m = f.border.size
    sign = getattr(f, "sign", None)  # a quasi-definite factor's signs (None: a Cholesky's)
    arrays = {"chol": f.chol.T,  # Fortran (kd + 1, n_a): column j contiguous
              "order": f.order.astype(np.int32), "border": f.border.astype(np.int32),
              "c": np.ascontiguousarray(f.c if m else np.zeros((0, f.order.size))),
              "xct": np.ascontiguousarray(f.x_c.T if m else np.zeros((0, f.order.size))),
              "s_inv": np.ascontiguousarray(f.s_inv if m else np.zeros((0, 0))),
              "scale": np.ascontiguousarray(f.scale, dtype=np.float64),
              "work": np.empty(f.order.size + 2 * m)}
    if sign is not None:
        arrays["sign"] = sign
    ptr = {k: ffi.from_buffer("int[]" if a.dtype == np.int32 else "double[]", a)
           for k, a in arrays.items()}
    sign_ptr = ptr.get("sign", ffi.NULL)
    n_a, kd = f.order.size, f.chol.shape[0] - 1
    call, double = lib.pz_bordered_band_solve, ffi.from_buffer

    def solve(rhs: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(rhs, dtype=np.float64)
        y = np.empty(n)
        if call(n_a, kd, ptr["chol"], sign_ptr, ptr["order"], m, ptr["border"], ptr["c"],
                ptr["xct"],
                ptr["s_inv"], ptr["scale"], double("double[]", b), ptr["work"],
                double("double[]", y)):
            raise SingularMatrix("the factorization produced non-finite values")
        return y

    # the same solve for pz_kept_iterations (modified Newton's iterations in one call)
    solve.plan = ffi.new("pz_solve_plan *", {  # type: ignore[attr-defined]
        "n_a": n_a, "kd": kd, "chol": ptr["chol"], "sign": sign_ptr, "order": ptr["order"],
        "m": m, "border": ptr["border"], "c": ptr["c"], "xct": ptr["xct"],
        "s_inv": ptr["s_inv"], "scale": ptr["scale"], "work": ptr["work"]})
    solve.arrays = arrays  # type: ignore[attr-defined]  # kept alive with the pointers
    return solve


class QuasiDefiniteFactorization(BandedFactorization):
    """The pivot-free banded LDLᵀ of a quasi-definite A (``pz_band_ldlt``: A = G diag(sign)
    Gᵀ, G in a Cholesky factor's storage), the coupled Newton matrix's mechanical block
    positive and its electric block negative definite; with multipliers through the Schur
    complement as ``bordered``. Needs the C helpers."""

    def __init__(self, g: np.ndarray, sign: np.ndarray, order: np.ndarray, border: np.ndarray,
                 c: np.ndarray | None, scale: np.ndarray, matrix: sps.csr_matrix) -> None:
        self.sign = sign
        super().__init__(g, order, border, c, scale, matrix)
        self.backend = "bordered_ldlt" if border.size else "banded_ldlt"

    def _a_solve(self, b: np.ndarray) -> np.ndarray:
        helpers = kernels.c_helpers()
        assert helpers is not None  # the factorization was made by them
        ffi, lib = helpers
        rows = np.array(b.T, dtype=np.float64, order="C")  # a copy: solved in place
        lib.pz_band_signed_solve(self.chol.shape[1], self.chol.shape[0] - 1,
                                 ffi.from_buffer("double[]", self.chol.T),
                                 ffi.from_buffer("double[]", self.sign),
                                 1 if b.ndim == 1 else b.shape[1],
                                 ffi.from_buffer("double[]", rows))
        return rows.T


class PardisoFactorization(BorderedFactorization):
    """PARDISO on A's upper triangle ``upper`` (the whole matrix when ``order`` is None)."""

    def __init__(self, handle: _Pardiso, upper: sps.csr_matrix, order: np.ndarray | None,
                 border: np.ndarray, c: np.ndarray | None, scale: np.ndarray,
                 matrix: sps.csr_matrix) -> None:
        self.handle = handle
        self.upper = upper
        self.backend = ("pardiso_spd" if handle.mtype == PARDISO_SPD else "pardiso") + \
            ("_bordered" if border.size else "")
        self.generation = handle.factorize(upper)
        super().__init__(order, border, c, scale, matrix)

    def _a_solve(self, b: np.ndarray) -> np.ndarray:
        if self.handle.generation != self.generation:  # the handle holds a newer matrix
            self.generation = self.handle.factorize(self.upper)
        return self.handle.solve(self.upper, b)


PARDISO_SPD, PARDISO_INDEFINITE = 2, -2  # real symmetric positive definite / indefinite
PARDISO_NOT_POSITIVE = -4  # its error code when the Cholesky meets a pivot ≤ 0


class _Pardiso:
    """One PARDISO handle (real symmetric, upper triangle; ``mtype`` PARDISO_SPD or
    PARDISO_INDEFINITE): the analysis (ordering, symbolic factorization) once per pattern,
    the numeric factorization per matrix. A newer factorization replaces the numbers in the
    handle (``generation``)."""

    def __init__(self, mtype: int, n: int) -> None:
        self.mtype = mtype
        with _mkl_path_given():
            self.solver = _pypardiso().PyPardisoSolver(mtype=mtype)
        # our own parameters (iparm(1) = 1) instead of PARDISO's defaults, which refine
        # every solution twice (3.1 against 1.2 ms per solve at 32×32; the caller checks
        # the residual): the ordering by size, pivots perturbed by 1e-8 and Bunch–Kaufman
        # pivoting (indefinite), refinement only after a perturbed pivot, CSR input
        ordering = 0 if n < PARDISO_AMD_MAX else 2
        for number, value in ((1, 1), (2, ordering), (8, 0), (10, 8), (12, 0), (21, 1)):
            self.solver.set_iparm(number, value)
        self.generation = 0
        self._analysed = False
        self._pattern: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _one_based(self, a: sps.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
        """``a``'s index arrays as PARDISO reads them (int32, 1-based), made once per
        pattern: the handle's matrices share their index arrays (a per-call conversion, as
        pypardiso's own call makes, was a fifth of a solve at 591 unknowns)."""
        if self._pattern is None or self._pattern[0] is not a.indices:
            self._pattern = (a.indices, (a.indptr + 1).astype(np.int32),
                             (a.indices + 1).astype(np.int32))
        return self._pattern[1], self._pattern[2]

    def _call(self, phase: int, a: sps.csr_matrix, b: np.ndarray) -> np.ndarray:
        """One call of MKL's ``pardiso`` (its documented interface, through pypardiso's
        handle, parameters and library) in the given phase; returns the solution. The data
        pointers are typed double, as the library's prototype says; complex data passes
        the same way."""
        solver = self.solver
        ia, ja = self._one_based(a)
        if np.iscomplexobj(b) and not np.iscomplexobj(a.data):
            raise TypeError("a real PARDISO factorization solves real right-hand sides")
        b = np.asfortranarray(b, dtype=a.dtype)  # real, or complex (harmonic.py)
        x = np.zeros_like(b)
        error = ctypes.c_int32(0)
        int_p, double_p = ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctypes.c_double)
        # one MKL thread, as for the banded Cholesky (two spin-waiting threads on the shared
        # 2-core machine measured 160 ms against 10 ms at 16×16)
        threads = solver.libmkl.MKL_Set_Num_Threads_Local(1)
        try:
            solver._mkl_pardiso(
                solver.pt.ctypes.data_as(ctypes.POINTER(solver._pt_type[0])),
                ctypes.byref(ctypes.c_int32(1)), ctypes.byref(ctypes.c_int32(1)),  # maxfct, mnum
                ctypes.byref(ctypes.c_int32(self.mtype)), ctypes.byref(ctypes.c_int32(phase)),
                ctypes.byref(ctypes.c_int32(a.shape[0])), a.data.ctypes.data_as(double_p),
                ia.ctypes.data_as(int_p), ja.ctypes.data_as(int_p),
                solver.perm.ctypes.data_as(int_p),
                ctypes.byref(ctypes.c_int32(1 if b.ndim == 1 else b.shape[1])),  # nrhs
                solver.iparm.ctypes.data_as(int_p), ctypes.byref(ctypes.c_int32(0)),  # msglvl
                b.ctypes.data_as(double_p), x.ctypes.data_as(double_p), ctypes.byref(error))
        finally:
            solver.libmkl.MKL_Set_Num_Threads_Local(threads)
        if error.value == 0:
            return np.ascontiguousarray(x)
        if self.mtype == PARDISO_SPD and error.value == PARDISO_NOT_POSITIVE:
            raise _NotPositive(f"PARDISO Cholesky: error {error.value}")
        raise SingularMatrix(f"PARDISO: error {error.value}")

    def factorize(self, a: sps.csr_matrix) -> int:
        dummy = np.zeros(a.shape[0])
        self.generation += 1  # before the call: a failed one also replaces the numbers
        self._call(22 if self._analysed else 12, a, dummy)
        self._analysed = True
        return self.generation

    def solve(self, a: sps.csr_matrix, b: np.ndarray) -> np.ndarray:
        return self._call(33, a, b)

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.solver.free_memory(everything=True)


class _NotPositive(Exception):
    """The Cholesky path cannot take this matrix (SuperLU/PARDISO will)."""


def same_array(a: np.ndarray, b: np.ndarray) -> bool:
    """``a`` is ``b``, or a view of the same memory with the same size and type: scipy's
    CSR constructor hands back a new view of the index arrays it was given (it trims them to
    nnz), so identity alone misses a Jacobian built on the Problem's own arrays. ``b`` is
    the kept one: while it is referenced its memory is not reused, so a match is the same
    array (the Problem never writes to its index arrays)."""
    return a is b or (a.size == b.size and a.dtype == b.dtype and
                      a.ctypes.data == b.ctypes.data and a.strides == b.strides)


# ---------------------------------------------------------------- per-pattern data
@dataclass
class _BandPlan:
    """Index maps from the upper triangle to the band storage of A and the dense C."""

    order: np.ndarray  # A's unknowns in band order
    border: np.ndarray  # multiplier rows
    bandwidth: int
    band_src: np.ndarray  # positions in the upper triangle (pattern.upper) → ...
    band_dst: np.ndarray  # ... flat positions in the (b+1, nA) Fortran band array
    c_src: np.ndarray
    c_dst: np.ndarray  # flat positions in the (m, nA) C
    zero_block: np.ndarray  # upper-triangle positions of the multiplier-multiplier block
    #: the quasi-definite LDLᵀ met a Schur complement of the multipliers that is not positive
    ldlt_refused: bool = False


def _bandwidth(rows: np.ndarray, cols: np.ndarray, pos: np.ndarray) -> int:
    return int(np.max(np.abs(pos[rows] - pos[cols]), initial=0))


def _band_plan(jac: sps.csr_matrix, pattern: _Pattern, border: np.ndarray) -> _BandPlan:
    """Where the entries of the upper triangle (``pattern.upper``) go: A's lower band
    (its entry (i, j) is A's (j, i) too), C, or the multiplier block."""
    n = jac.shape[0]
    inner = np.ones(n, dtype=bool)
    inner[border] = False
    a_idx = np.flatnonzero(inner)
    sub = jac[a_idx][:, a_idx].tocsr() if border.size else jac  # A
    sub_rows = np.repeat(np.arange(a_idx.size), np.diff(sub.indptr))
    # natural order (the mesh's node numbering, along the short side) or RCM: smaller band
    best = np.arange(a_idx.size)
    best_band = _bandwidth(sub_rows, sub.indices, best)
    rcm = csgraph.reverse_cuthill_mckee(sub, symmetric_mode=True)
    pos = np.empty_like(rcm)
    pos[rcm] = np.arange(rcm.size)
    rcm_band = _bandwidth(sub_rows, sub.indices, pos)
    if rcm_band < best_band:
        best, best_band = rcm.astype(np.int64), rcm_band
    order = a_idx[best]
    where = np.full(n, -1, dtype=np.int64)  # band position of each unknown (-1: multiplier)
    where[order] = np.arange(order.size)
    _, cols, indptr = pattern.upper
    rows = np.repeat(np.arange(n), np.diff(indptr))
    wr, wc = where[rows], where[cols]
    in_a = (wr >= 0) & (wc >= 0)
    band_src = np.flatnonzero(in_a)
    # lower band storage ab[i - j, j] = A[i, j] (i ≥ j), Fortran order: flat = (i - j) + j (b + 1)
    lo, hi = np.minimum(wr, wc)[in_a], np.maximum(wr, wc)[in_a]
    band_dst = (hi - lo) + lo * (best_band + 1)
    return _BandPlan(order, border, best_band, band_src, band_dst,
                     *_border_maps(rows, cols, where, border))


def _border_maps(rows: np.ndarray, cols: np.ndarray, where: np.ndarray,
                 border: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the upper-triangle entries (``rows``, ``cols``): the positions of C's entries
    and their flat positions in the (m, nA) C (``where``: each unknown's place in A, -1 for
    a multiplier), and the positions of the multiplier-multiplier block."""
    n_a = int(np.count_nonzero(where >= 0))
    m_row = np.full(where.size, -1, dtype=np.int64)
    m_row[border] = np.arange(border.size)
    wr, wc = where[rows], where[cols]
    mr, mc = m_row[rows], m_row[cols]
    in_c = (wr >= 0) != (wc >= 0)  # one end a multiplier, the other not
    c_src = np.flatnonzero(in_c)
    c_dst = np.maximum(mr, mc)[in_c] * n_a + np.maximum(wr, wc)[in_c]
    zero_block = np.flatnonzero((mr >= 0) & (mc >= 0))
    return c_src, c_dst, zero_block


@dataclass
class _BlockPlan:
    """The block A of [A Cᵀ; C 0] for PARDISO: its unknowns ``order`` (ascending), its
    upper triangle taken from the matrix's (positions ``src`` in pattern.upper; CSR
    ``indices``, ``indptr`` in A's numbering), C's maps, and the handles analysed on A (by
    PARDISO mtype: Cholesky, or indefinite for a coupled A)."""

    order: np.ndarray
    src: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    c_src: np.ndarray
    c_dst: np.ndarray
    zero_block: np.ndarray
    handles: dict[int, _Pardiso] = field(default_factory=dict)
    #: the indefinite bordered path met a Schur complement that is not positive: not again
    indefinite_refused: bool = False


def _block_plan(pattern: _Pattern, border: np.ndarray) -> _BlockPlan:
    _, cols, indptr = pattern.upper
    n = indptr.size - 1
    rows = np.repeat(np.arange(n), np.diff(indptr))
    inner = np.ones(n, dtype=bool)
    inner[border] = False
    order = np.flatnonzero(inner)
    where = np.full(n, -1, dtype=np.int64)
    where[order] = np.arange(order.size)
    in_a = inner[rows] & inner[cols]  # ascending order: upper entries stay upper and sorted
    src = np.flatnonzero(in_a).astype(np.int32)
    a_indptr = np.zeros(order.size + 1, dtype=np.int32)
    np.cumsum(np.bincount(where[rows[in_a]], minlength=order.size), out=a_indptr[1:])
    return _BlockPlan(order, src, where[cols[in_a]].astype(np.int32), a_indptr,
                      *_border_maps(rows, cols, where, border))


@dataclass
class _Pattern:
    """What depends only on the sparsity pattern (computed once per pattern)."""

    rows: np.ndarray  # row of every CSR entry
    diag: np.ndarray  # CSR data position of every diagonal entry (-1: none)
    transpose: np.ndarray | None  # CSR data position (int32) of the (j, i) entry (None: unsymmetric)
    perm: np.ndarray
    # the permuted CSC matrix's data positions, indices, indptr (SuperLU; built on first use)
    superlu: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    bands: dict[bytes, _BandPlan] = field(default_factory=dict)  # by multiplier rows
    blocks: dict[bytes, _BlockPlan] = field(default_factory=dict)  # by multiplier rows
    upper: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # PARDISO
    # PARDISO handles by mtype, their analysis done on this pattern: shared by the solvers
    # of one problem (each static solve makes its own LinearSolver)
    pardiso: dict[int, _Pardiso] = field(default_factory=dict)


def _tagged(jac: sps.csr_matrix) -> sps.csr_matrix:
    """The pattern of ``jac`` with values 1..nnz: where each entry lands after a sparse
    transpose or permutation (value - 1 is its CSR data position)."""
    return sps.csr_matrix((np.arange(1, jac.nnz + 1, dtype=float), jac.indices, jac.indptr),
                          shape=jac.shape)


def _pattern(jac: sps.csr_matrix, perm: np.ndarray) -> _Pattern:
    n = jac.shape[0]
    rows = np.repeat(np.arange(n), np.diff(jac.indptr))
    diag = np.full(n, -1, dtype=np.int64)
    on_diag = np.flatnonzero(rows == jac.indices)
    diag[rows[on_diag]] = on_diag
    flipped = _tagged(jac).T.tocsr()
    flipped.sort_indices()
    symmetric = flipped.nnz == jac.nnz and np.array_equal(flipped.indptr, jac.indptr) and \
        np.array_equal(flipped.indices, jac.indices)
    transpose = (flipped.data - 1).astype(np.int32) if symmetric else None
    return _Pattern(rows, diag, transpose, perm)


def _superlu_maps(jac: sps.csr_matrix,
                  perm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    permuted = _tagged(jac)[perm][:, perm].tocsc()
    return permuted.data.astype(np.int64) - 1, permuted.indices, permuted.indptr


def _upper_maps(jac: sps.csr_matrix,
                pattern: _Pattern) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The upper triangle with every diagonal entry present (PARDISO needs them, zero or
    not): CSR data positions (-1: an added zero diagonal), indices, indptr, all int32."""
    n = jac.shape[0]
    keep = jac.indices >= pattern.rows
    src = np.flatnonzero(keep)
    missing = np.flatnonzero(pattern.diag < 0)
    if missing.size == 0:  # sorted rows stay sorted (the lexsort below: 15 ms at 32×32)
        indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(pattern.rows[src], minlength=n), out=indptr[1:])
        return src.astype(np.int32), jac.indices[src].astype(np.int32), indptr
    r = np.concatenate([pattern.rows[src], missing])
    c = np.concatenate([jac.indices[src], missing])
    s = np.concatenate([src, np.full(missing.size, -1)])
    order = np.lexsort((c, r))
    r, c, s = r[order], c[order], s[order]
    indptr = np.searchsorted(r, np.arange(n + 1)).astype(np.int32)
    return s.astype(np.int32), c.astype(np.int32), indptr


_PATTERNS: dict[tuple, _Pattern] = {}


def clear_pattern_cache() -> None:
    """Forget the kept sparsity patterns (and their band plans and PARDISO analyses): the
    next solve pays for them again, as a first one does (benchmarks)."""
    _PATTERNS.clear()


# ---------------------------------------------------------------- the solver
@dataclass
class LinearSolver:
    """Scaled factorization of the (symmetric) Newton matrix by the fastest path that
    takes it (see the module docstring); ``backend`` names the last one used."""

    factorizations: int = 0
    seconds: float = 0.0
    scale: np.ndarray | None = None  # the last symmetric scaling, 1/sqrt|K_ii| (merit norm)
    last: Factorization | None = None
    choice: str = field(default_factory=solver_choice)  # auto, superlu, banded, pardiso
    backend: str = ""  # the backend of the last factorization
    backend_counts: dict[str, int] = field(default_factory=dict)
    _key: tuple | None = None
    _same: tuple = ()  # the index arrays of the last pattern (kept: compared by same_array)
    _pattern: _Pattern | None = None
    _skip_cholesky: int = 0  # factorizations left before a Cholesky is tried again
    _skip_ldlt: int = 0  # the same for the quasi-definite LDLᵀ

    def __post_init__(self) -> None:
        self.choice = solver_choice(self.choice)

    def _pattern_for(self, jac: sps.csr_matrix, perm: np.ndarray) -> _Pattern:
        # the Problem builds every Jacobian on the same index arrays: same arrays, same
        # pattern, without hashing them (1 ms at 32×32)
        same = (jac.indptr, jac.indices, perm)
        if self._pattern is not None and len(self._same) == 3 and \
                all(same_array(a, b) for a, b in zip(same, self._same, strict=True)):
            return self._pattern
        key = (jac.shape, jac.nnz, jac.indptr.tobytes(), jac.indices.tobytes(), perm.tobytes())
        self._same = same
        if self._key != key or self._pattern is None:
            # shared by the solvers of one problem (each static solve makes its own solver)
            pattern = _PATTERNS.pop(key, None) or _pattern(jac, perm)
            _PATTERNS[key] = pattern
            while len(_PATTERNS) > PATTERN_CACHE_SIZE:
                _PATTERNS.pop(next(iter(_PATTERNS)))
            self._pattern = pattern
            self._key = key
            self._skip_cholesky = self._skip_ldlt = 0
        return self._pattern

    def factorize(self, jac: sps.csr_matrix, ordering: np.ndarray | None = None) -> Factorization:
        start = time.perf_counter()
        jac = jac.tocsr()
        jac.sort_indices()
        n = jac.shape[0]
        perm = np.arange(n) if ordering is None else np.asarray(ordering)
        pattern = self._pattern_for(jac, perm)
        values = np.where(pattern.diag >= 0, jac.data[pattern.diag], 0.0)
        diag = np.abs(values)
        scale = np.ones_like(diag)
        nonzero = diag > 0
        scale[nonzero] = 1.0 / np.sqrt(diag[nonzero])
        for i in np.flatnonzero(~nonzero):  # multiplier rows: scale by their partner column
            lo, hi = jac.indptr[i], jac.indptr[i + 1]
            partner = np.max(np.abs(jac.data[lo:hi]) * scale[jac.indices[lo:hi]], initial=0.0)
            if partner > 0:
                scale[i] = 1.0 / partner
        self.scale = scale
        factorization: Factorization | None = None
        # the Cholesky and PARDISO's symmetric modes read the scaled upper triangle only:
        # they need symmetric values (a matrix scaled on one side only is not), checked in
        # the same pass
        symmetric, upper = False, np.empty(0)
        if self.choice != "superlu" and pattern.transpose is not None:
            if pattern.upper is None:
                pattern.upper = _upper_maps(jac, pattern)
            upper, asymmetry = scale_upper(jac, pattern.upper, scale, pattern.transpose)
            symmetric = asymmetry <= SYMMETRY_TOL
        # PARDISO: its indefinite mode at every size, its Cholesky from PARDISO_MIN_SIZE
        pardiso = self.choice == "pardiso" or (self.choice == "auto" and pardiso_available())
        pardiso_cholesky = pardiso and (self.choice == "pardiso" or n >= PARDISO_MIN_SIZE)
        # a Cholesky is worth trying: no negative diagonal (electric unknowns), few zero
        # ones (multipliers), and no rejection in the last RETRY_AFTER factorizations
        border = np.flatnonzero(values == 0.0)
        positive = symmetric and self._skip_cholesky == 0 and not np.any(values < 0.0) \
            and border.size < values.size
        self._skip_cholesky = max(self._skip_cholesky - 1, 0)
        if positive and border.size <= MAX_BORDER and pardiso_cholesky:
            factorization = self._pardiso_bordered(jac, pattern, border, upper, scale,
                                                   PARDISO_SPD)
        if positive and border.size <= MAX_BORDER and factorization is None and \
                self._skip_cholesky == 0 and self.choice in ("auto", "banded"):
            factorization = self._cholesky(jac, pattern, border, upper, scale)
        # an indefinite matrix with a few multipliers: PARDISO on the block without them
        # and the multipliers through the Schur complement. On the whole matrix the
        # multipliers' zero pivots are perturbed (1e-8) and every solve then pays two
        # refinement steps (paper-4.4: 1.3 ms a solve against 0.1 ms)
        # a coupled matrix (positive mechanical and negative electric diagonal entries):
        # the pivot-free banded LDLᵀ of a quasi-definite matrix, or PARDISO's pivoting one
        mixed = symmetric and np.any(values < 0.0) and np.any(values > 0.0)
        skip_ldlt, self._skip_ldlt = self._skip_ldlt, max(self._skip_ldlt - 1, 0)
        if mixed and factorization is None and skip_ldlt == 0 and \
                border.size <= MAX_BORDER and self.choice in ("auto", "banded"):
            factorization = self._quasi_definite(jac, pattern, border, upper, scale)
        if symmetric and factorization is None and pardiso and 0 < border.size <= MAX_BORDER:
            factorization = self._pardiso_bordered(jac, pattern, border, upper, scale,
                                                   PARDISO_INDEFINITE)
        if symmetric and factorization is None and pardiso:
            factorization = self._pardiso_factorize(jac, pattern, upper, scale,
                                                    PARDISO_INDEFINITE)
        if factorization is None:
            factorization = self._superlu(jac, pattern, scale, ordering is not None)
        self.factorizations += 1
        self.backend = factorization.backend
        self.backend_counts[self.backend] = self.backend_counts.get(self.backend, 0) + 1
        self.last = factorization
        self.seconds += time.perf_counter() - start
        return factorization

    def _rejected(self) -> None:
        """A Cholesky met a matrix that is not positive definite: skip them for a while."""
        self._skip_cholesky = RETRY_AFTER

    def _cholesky(self, jac: sps.csr_matrix, pattern: _Pattern, border: np.ndarray,
                  upper: np.ndarray, scale: np.ndarray) -> Factorization | None:
        """The banded or bordered Cholesky of the symmetric matrix with a positive
        diagonal and at most MAX_BORDER multipliers (rows ``border``; ``upper``: its scaled
        upper triangle), or None when it does not apply."""
        bands = self._band_arrays(jac, pattern, border, upper, BANDED_MAX_WORK)
        if bands is None:
            return None
        plan, ab, c = bands
        try:
            with one_blas_thread():
                chol, info = lapack.dpbtrf(ab, lower=1, overwrite_ab=1)
            if info != 0 or np.min(chol[0]) ** 2 < PIVOT_FLOOR:
                raise _NotPositive(f"dpbtrf info {info}")
            return BandedFactorization(chol, plan.order, border, c, scale, jac)
        except _NotPositive:
            self._rejected()
            return None

    def _quasi_definite(self, jac: sps.csr_matrix, pattern: _Pattern, border: np.ndarray,
                        upper: np.ndarray, scale: np.ndarray) -> Factorization | None:
        """The banded LDLᵀ without pivoting of a symmetric matrix with positive and
        negative diagonal entries (``pz_band_ldlt``), bordered by at most MAX_BORDER
        multipliers; None when it does not apply: no C helpers, a band beyond
        LDLT_MAX_WORK (with PARDISO; else BANDED_MAX_WORK), a pivot whose sign flipped (the
        matrix is not quasi-definite: a mechanical block that is not positive definite),
        entries that grew beyond LDLT_MAX_GROWTH (the factorization would not be backward
        stable) or a Schur complement of the multipliers that is not positive."""
        helpers = kernels.c_helpers()
        if helpers is None:
            return None
        limit = LDLT_MAX_WORK if pardiso_available() and self.choice == "auto" \
            else BANDED_MAX_WORK
        bands = self._band_arrays(jac, pattern, border, upper, limit)
        if bands is None or bands[0].ldlt_refused:
            return None
        plan, ab, c = bands
        ffi, lib = helpers
        g = np.ascontiguousarray(ab.T)  # column j of the band contiguous: Fortran ab
        sign, growth = np.empty(plan.order.size), np.empty(plan.order.size)
        failed = lib.pz_band_ldlt(plan.order.size, plan.bandwidth,
                                  ffi.from_buffer("double[]", g),
                                  ffi.from_buffer("double[]", sign), PIVOT_FLOOR,
                                  ffi.from_buffer("double[]", growth))
        if failed or not np.max(growth) <= LDLT_MAX_GROWTH:
            self._skip_ldlt = RETRY_AFTER
            return None
        try:
            return QuasiDefiniteFactorization(g.T, sign, plan.order, border, c, scale, jac)
        except _NotPositive:  # the multipliers' Schur complement: not again on this plan
            plan.ldlt_refused = True
            return None

    def _band_arrays(self, jac: sps.csr_matrix, pattern: _Pattern, border: np.ndarray,
                     upper: np.ndarray, max_work: float
                     ) -> tuple[_BandPlan, np.ndarray, np.ndarray | None] | None:
        """The band plan of A (the matrix without the multiplier rows ``border``), A's
        lower band (Fortran, dpbtrf's storage) and the multiplier rows C from the scaled
        upper triangle ``upper``; None when the matrix is not [A Cᵀ; C 0] or, choosing
        automatically, A's band costs more than ``max_work`` flops (n b²)."""
        key = border.tobytes()
        plan = pattern.bands.get(key)
        if plan is None:
            plan = pattern.bands[key] = _band_plan(jac, pattern, border)
        n_a = plan.order.size
        if self.choice == "auto" and n_a * (plan.bandwidth + 1) ** 2 > max_work:
            return None
        if plan.zero_block.size and np.any(upper[plan.zero_block] != 0.0):
            return None  # a multiplier-multiplier block: not [A Cᵀ; C 0]
        ab = np.zeros((plan.bandwidth + 1, n_a), order="F")
        ab.T.reshape(-1)[plan.band_dst] = upper[plan.band_src]
        c = None
        if border.size:
            c = np.zeros((border.size, n_a))
            c.reshape(-1)[plan.c_dst] = upper[plan.c_src]
        return plan, ab, c

    def _pardiso_bordered(self, jac: sps.csr_matrix, pattern: _Pattern, border: np.ndarray,
                          upper: np.ndarray, scale: np.ndarray, mtype: int
                          ) -> Factorization | None:
        """PARDISO (``mtype``: Cholesky or indefinite) of the matrix, or with a few
        multipliers (rows ``border``, zero diagonal) of its block A, the bordered system
        through the Schur complement S = C A⁻¹ Cᵀ; None when it does not apply, the
        Cholesky finds A not positive or S is not positive (an indefinite A whose
        multipliers act on unknowns the inverse does not keep positive: the positions of a
        coupled plate are, the mechanical block of A⁻¹ being the inverse of K_uu stiffened
        by the electric Schur complement)."""
        if border.size == 0:
            return self._pardiso_factorize(jac, pattern, upper, scale, mtype)
        key = border.tobytes()
        plan = pattern.blocks.get(key)
        if plan is None:
            plan = pattern.blocks[key] = _block_plan(pattern, border)
        if plan.zero_block.size and np.any(upper[plan.zero_block] != 0.0):
            return None  # a multiplier-multiplier block: not [A Cᵀ; C 0]
        if mtype == PARDISO_INDEFINITE and plan.indefinite_refused:
            return None
        n_a = plan.order.size
        a_upper = sps.csr_matrix((upper[plan.src], plan.indices, plan.indptr), shape=(n_a, n_a))
        c = np.zeros((border.size, n_a))
        c.reshape(-1)[plan.c_dst] = upper[plan.c_src]
        handle = plan.handles.get(mtype)
        if handle is None:
            handle = plan.handles[mtype] = _Pardiso(mtype, n_a)
        try:
            return PardisoFactorization(handle, a_upper, plan.order, border, c, scale, jac)
        except _NotPositive:
            if mtype == PARDISO_SPD:
                self._rejected()
            else:
                plan.indefinite_refused = True
            return None
        except SingularMatrix:
            if mtype == PARDISO_SPD:
                raise
            plan.indefinite_refused = True  # A alone singular: the whole matrix may not be
            return None

    def _pardiso_factorize(self, jac: sps.csr_matrix, pattern: _Pattern, upper: np.ndarray,
                           scale: np.ndarray, mtype: int) -> Factorization | None:
        """PARDISO (``mtype``: Cholesky or symmetric indefinite) on the whole scaled upper
        triangle ``upper``; None when its Cholesky finds the matrix not positive."""
        _, indices, indptr = pattern.upper
        matrix = sps.csr_matrix((upper, indices, indptr), shape=jac.shape)
        handle = pattern.pardiso.get(mtype)
        if handle is None:
            handle = pattern.pardiso[mtype] = _Pardiso(mtype, jac.shape[0])
        try:
            return PardisoFactorization(handle, matrix, None, np.empty(0, dtype=np.int64),
                                        None, scale, jac)
        except _NotPositive:
            self._rejected()
            return None

    def _superlu(self, jac: sps.csr_matrix, pattern: _Pattern, scale: np.ndarray,
                 ordered: bool) -> Factorization:
        if pattern.superlu is None:
            pattern.superlu = _superlu_maps(jac, pattern.perm)
        data_map, p_indices, p_indptr = pattern.superlu
        data = jac.data * scale[pattern.rows] * scale[jac.indices]
        permuted = sps.csc_matrix((data[data_map], p_indices, p_indptr), shape=jac.shape)
        try:
            # the matrix is symmetric: symmetric mode with a small pivot threshold keeps the
            # fill-reducing ordering (pivots stay on the diagonal unless they are tiny)
            lu = spla.splu(permuted, permc_spec="NATURAL" if ordered else "MMD_AT_PLUS_A",
                           diag_pivot_thresh=0.01, options={"SymmetricMode": True})
        except RuntimeError as exc:
            raise SingularMatrix(str(exc)) from exc
        return SuperLUFactorization(lu, scale, pattern.perm, jac)

    def solve(self, jac: sps.csr_matrix, rhs: np.ndarray,
              ordering: np.ndarray | None = None) -> np.ndarray:
        factorization = self.factorize(jac, ordering)
        start = time.perf_counter()
        y = factorization.solve(rhs)
        self.seconds += time.perf_counter() - start
        return y
