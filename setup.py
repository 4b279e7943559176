"""Build of the compiled extensions; everything else is in pyproject.toml.

- ``sliding_star._kernels``: the compiled controllers and model;
- ``sliding_star._riccati``: the square-root Riccati solver of the GPC criterion (tests, benchmarks);
- ``sliding_star._qp``: the dual active-set QP of bounded GPC (tests, benchmarks).

They need only numpy's headers and a C compiler: LAPACK is taken from SciPy at import.
The build is optional: if it fails (no C compiler), the install goes on without the extensions
and the package runs on its Python reference implementation (``sliding_star/compiled.py``).
"""

import sys

import numpy
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import CCompilerError, CompileError, ExecError, LinkError, PlatformError

FLAGS = ["-O3", "-std=c11", "-fno-fast-math"]
#: The parts _kernels.c includes (one translation unit), and the two solvers it shares.
KERNEL_PARTS = [f"sliding_star/_kernels_{part}.h" for part in
                ("arrays", "model", "psd", "gpc_object", "prediction", "criterion", "gpc_step")]
KERNEL_PARTS += ["sliding_star/_riccati.h", "sliding_star/_qp.h", "sliding_star/_scipy_lapack.h"]


def extension(name: str, source: str, depends: list[str]) -> Extension:
    """One C extension of the package, built with the project's flags."""
    return Extension(name, sources=[source], depends=depends, include_dirs=[numpy.get_include()],
                     extra_compile_args=FLAGS)


BUILD_ERRORS = (CCompilerError, CompileError, ExecError, LinkError, PlatformError, OSError)


class OptionalBuildExt(build_ext):
    """``build_ext`` that skips an extension it cannot build instead of failing the install."""

    def run(self) -> None:
        try:
            super().run()
        except BUILD_ERRORS as exc:  # no compiler at all
            self._skip("the C extensions", exc)

    def build_extension(self, ext: Extension) -> None:
        try:
            super().build_extension(ext)
        except BUILD_ERRORS as exc:
            self._skip(ext.name, exc)

    @staticmethod
    def _skip(what: str, exc: Exception) -> None:
        print(f"WARNING: building {what} failed ({exc}); installing without the compiled kernels: "
              "the package runs on its Python reference implementation (slower; see "
              "docs/controllers.md, Backends)", file=sys.stderr)


setup(
    cmdclass={"build_ext": OptionalBuildExt},
    ext_modules=[
        extension("sliding_star._kernels", "sliding_star/_kernels.c", KERNEL_PARTS),
        extension("sliding_star._riccati", "sliding_star/_riccati_ext.c",
                  ["sliding_star/_riccati.h", "sliding_star/_scipy_lapack.h"]),
        extension("sliding_star._qp", "sliding_star/_qp_ext.c", ["sliding_star/_qp.h", "sliding_star/_scipy_lapack.h"]),
    ]
)
