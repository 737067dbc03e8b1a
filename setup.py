"""Only the cffi build of the generated C kernels; everything else is in pyproject.toml.

The C extension is optional: with no working C compiler the install still succeeds, and
the runtime says it runs on the Python kernels. PIEZOANCF_REQUIRE_C=1 makes a failed C
build an error (CI sets it, so a broken build cannot hide behind the fallback).
"""

import os
from concurrent.futures import ThreadPoolExecutor

from setuptools import setup
from setuptools.command.build_ext import build_ext


def _compile_in_parallel(compiler) -> None:
    """Compile an extension's C sources on every core (the generated kernels are one
    extension of many files, which distutils compiles one after the other)."""
    def compile(sources, output_dir=None, macros=None, include_dirs=None, debug=0,
                extra_preargs=None, extra_postargs=None, depends=None):
        macros, objects, extra_postargs, pp_opts, build = compiler._setup_compile(
            output_dir, macros, include_dirs, sources, depends, extra_postargs)
        cc_args = compiler._get_cc_args(pp_opts, debug, extra_preargs)

        def one(obj):
            src, ext = build[obj]
            compiler._compile(obj, src, ext, cc_args, extra_postargs, pp_opts)

        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            list(pool.map(one, objects))  # list(): re-raise a failed compile here
        return objects

    compiler.compile = compile


class OptionalBuildExt(build_ext):
    def build_extension(self, ext):
        _compile_in_parallel(self.compiler)
        try:
            super().build_extension(ext)
        except Exception as exc:  # compiler missing or failing
            if os.environ.get("PIEZOANCF_REQUIRE_C") == "1":
                raise
            print(f"WARNING: piezoancf C kernels not built ({exc}); the Python kernels will run")


setup(cffi_modules=["runtime/_build.py:ffibuilder"], cmdclass={"build_ext": OptionalBuildExt})
