"""Benchmarks of the Sliding Star testbed: ``python -m benchmarks``.

Importing this package pins BLAS to one thread *before* numpy is imported (the environment
variables are read when the BLAS library loads); ``run.py`` also limits the thread pools with
threadpoolctl, which works even if numpy was imported earlier.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
