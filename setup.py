"""Only the cffi build of the generated C kernels; everything else is in pyproject.toml.

The C extension is optional: with no working C compiler the install still succeeds, and
the runtime says it runs on the Python kernels. PIEZOANCF_REQUIRE_C=1 makes a failed C
build an error (CI sets it, so a broken build cannot hide behind the fallback).
"""

import os

from setuptools import setup
from setuptools.command.build_ext import build_ext


class OptionalBuildExt(build_ext):
    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as exc:  # compiler missing or failing
            if os.environ.get("PIEZOANCF_REQUIRE_C") == "1":
                raise
            print(f"WARNING: piezoancf C kernels not built ({exc}); the Python kernels will run")


setup(cffi_modules=["runtime/_build.py:ffibuilder"], cmdclass={"build_ext": OptionalBuildExt})
