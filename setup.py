"""Build of the compiled extensions; everything else is in pyproject.toml.

- ``sliding_star._kernels``: the compiled controllers and model;
- ``sliding_star._riccati``: the square-root Riccati solver of the GPC criterion (tests, benchmarks);
- ``sliding_star._qp``: the dual active-set QP of bounded GPC (tests, benchmarks).

They need only numpy's headers and a C compiler: LAPACK is taken from SciPy at import.
"""

import numpy
from setuptools import Extension, setup

FLAGS = ["-O3", "-std=c11", "-fno-fast-math"]


def extension(name: str, source: str, depends: list[str]) -> Extension:
    """One C extension of the package, built with the project's flags."""
    return Extension(name, sources=[source], depends=depends, include_dirs=[numpy.get_include()],
                     extra_compile_args=FLAGS)


setup(
    ext_modules=[
        extension("sliding_star._kernels", "sliding_star/_kernels.c", []),
        extension("sliding_star._riccati", "sliding_star/_riccati_ext.c", ["sliding_star/_riccati.h"]),
        extension("sliding_star._qp", "sliding_star/_qp_ext.c", ["sliding_star/_qp.h"]),
    ]
)
