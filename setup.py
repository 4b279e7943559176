"""Build of the compiled extensions; everything else is in pyproject.toml.

- ``sliding_star._kernels``: the compiled controllers and model;
- ``sliding_star._riccati``: the square-root Riccati solver of the GPC criterion (tests, benchmarks);
- ``sliding_star._qp``: the dual active-set QP of bounded GPC (tests, benchmarks).

They need only numpy's headers and a C compiler: LAPACK is taken from SciPy at import.
"""

import numpy
from setuptools import Extension, setup

FLAGS = ["-O3", "-std=c11", "-fno-fast-math"]
#: The parts _kernels.c includes (one translation unit), and the two solvers it shares.
KERNEL_PARTS = [f"sliding_star/_kernels_{part}.h" for part in
                ("arrays", "model", "psd", "gpc_object", "prediction", "criterion", "gpc_step")]
KERNEL_PARTS += ["sliding_star/_riccati.h", "sliding_star/_qp.h"]


def extension(name: str, source: str, depends: list[str]) -> Extension:
    """One C extension of the package, built with the project's flags."""
    return Extension(name, sources=[source], depends=depends, include_dirs=[numpy.get_include()],
                     extra_compile_args=FLAGS)


setup(
    ext_modules=[
        extension("sliding_star._kernels", "sliding_star/_kernels.c", KERNEL_PARTS),
        extension("sliding_star._riccati", "sliding_star/_riccati_ext.c", ["sliding_star/_riccati.h"]),
        extension("sliding_star._qp", "sliding_star/_qp_ext.c", ["sliding_star/_qp.h"]),
    ]
)
