"""Build of the compiled kernels (``sliding_star._kernels``, ``sliding_star._qp``); the rest is in pyproject.toml.

The kernels need only numpy's headers and a C compiler: LAPACK is taken from SciPy at import.
"""

import numpy
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "sliding_star._kernels",
            sources=["sliding_star/_kernels.c"],
            include_dirs=[numpy.get_include()],
            extra_compile_args=["-O3", "-std=c11", "-fno-fast-math"],
        ),
        Extension(
            "sliding_star._qp",
            sources=["sliding_star/_qp_ext.c"],
            depends=["sliding_star/_qp.h"],
            include_dirs=[numpy.get_include()],
            extra_compile_args=["-O3", "-std=c11", "-fno-fast-math"],
        ),
    ]
)
