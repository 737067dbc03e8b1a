"""cffi API-mode build of the generated C kernels into ``piezoancf._kernels``.

Compiled by ``pip install`` (setup.py's cffi_modules). ``PIEZOANCF_PORTABLE=1`` drops
``-march=native`` (1.6–1.8× slower kernels, but a binary that runs on any x86-64/arm64).
``PIEZOANCF_CFLAGS`` adds flags (the tests build with ``-Wall -Werror``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from cffi import FFI

GENERATED = Path(__file__).resolve().parent.parent / "generated"


def compile_flags() -> list[str]:
    # -std=c99 alone turns FMA contraction off in GCC; contraction is worth ~10 % here.
    flags = ["-O3", "-std=c99", "-fno-math-errno", "-ffp-contract=fast"]
    if os.environ.get("PIEZOANCF_PORTABLE", "") not in ("1", "true", "yes"):
        flags.append("-march=native")
    if os.environ.get("PIEZOANCF_OPENMP", "") in ("1", "true", "yes"):
        flags.append("-fopenmp")  # element loops over threads (OMP_NUM_THREADS)
    flags += os.environ.get("PIEZOANCF_CFLAGS", "").split()
    return flags


def _cdef() -> str:
    header = (GENERATED / "kernels.h").read_text()
    match = re.search(r"/\* cdef-begin.*?\*/(.*?)/\* cdef-end \*/", header, re.S)
    if match is None:
        raise RuntimeError("generated/kernels.h has no cdef section: run make codegen")
    return match.group(1) + "\nconst char *pz_build_flags(void);\n"

ffibuilder = FFI()
ffibuilder.cdef(_cdef())
_flags = compile_flags()
ffibuilder.set_source(
    "piezoancf._kernels",
    '#include "kernels.h"\nconst char *pz_build_flags(void) { return "'
    + " ".join(_flags).replace('"', "") + '"; }\n',
    # setuptools wants source paths relative to setup.py's folder (the working directory)
    sources=[os.path.relpath(p) for p in sorted(GENERATED.glob("*.c"))],
    include_dirs=[os.path.relpath(GENERATED)],
    extra_compile_args=_flags,
    extra_link_args=["-fopenmp"] if "-fopenmp" in _flags else [],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
