"""Build of the compiled extensions; everything else is in pyproject.toml.

- ``sliding_star.model._kernels`` (``sliding_star/model/``): Sliding Star's model in closed form and
  its platform sensor;
- ``sliding_star.model._mjcf_kernels`` (``sliding_star/model/``): the generic model of any closed-loop
  MJCF on MuJoCo's C functions, compiled against the headers of the mujoco wheel (``mujoco`` is a
  build requirement) and linked against nothing: it takes MuJoCo's functions from the library the
  mujoco package loads, and refuses one of another version at import (POSIX only: dlopen);
- ``sliding_star.controllers._kernels`` (``controllers/c/``): the PSD and the whole GPC step (it
  includes the model's ``_model_terms.h`` and takes the model kernel's objects);
- ``sliding_star.controllers._generic_kernels`` (``controllers/c/``): the whole GPC and PSD steps
  of any robot's generic model (it includes the generic model's ``_mjcf_*.h`` and takes its
  objects), built where the generic model's kernel is;
- ``sliding_star.plant._plant_kernels`` (``sliding_star/plant/``): one control period of the plant
  (MuJoCo's ``mj_step`` and the loop closure), built where the generic model's kernel is;
- ``sliding_star.controllers._riccati``: the square-root Riccati solver of the GPC criterion;
- ``sliding_star.controllers._qp``: the dual active-set QP of bounded GPC.

They need only numpy's (and mujoco's) headers and a C compiler: LAPACK is taken from SciPy at import.
The build is optional: if it fails (no C compiler), the install goes on without the extensions
and the package runs on its Python reference implementation (``controllers/compiled.py``).
``SLIDING_STAR_NO_EXTENSIONS=1`` in the environment skips the build on purpose (what an install
without a C compiler gets; the tests use it to check that path).
"""

import importlib.util
import os
import sys
from pathlib import Path

import numpy
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import CCompilerError, CompileError, ExecError, LinkError, PlatformError

FLAGS = ["-O3", "-std=c11", "-fno-fast-math"]
MODEL_C = "sliding_star/model"
PLANT_C = "sliding_star/plant"
CONTROLLERS_C = "controllers/c"
#: The parts of the model kernel (one translation unit).
MODEL_PARTS = [f"{MODEL_C}/_arrays.h", f"{MODEL_C}/_closed_form.h", f"{MODEL_C}/_model_terms.h",
               f"{MODEL_C}/_model_types.h"]
#: The parts the controllers' _kernels.c includes (one translation unit), with the model's terms.
KERNEL_PARTS = [f"{CONTROLLERS_C}/_kernels_{part}.h" for part in ("psd", "gpc_object", "prediction", "criterion",
                                                                  "gpc_step")]
KERNEL_PARTS += [f"{CONTROLLERS_C}/{h}" for h in ("_riccati.h", "_qp.h", "_scipy_lapack.h", "_lapack_qr.h",
                                                   "_estimate.h")]
KERNEL_PARTS += [f"{MODEL_C}/_arrays.h", f"{MODEL_C}/_closed_form.h", f"{MODEL_C}/_model_terms.h"]
#: The plain-C Householder QR the Riccati recursion and the QP include (and the exported C copies).
HOUSEHOLDER = f"{CONTROLLERS_C}/_householder.h"
KERNEL_PARTS += [HOUSEHOLDER, f"{CONTROLLERS_C}/_linearization.h", f"{CONTROLLERS_C}/_gpc_prediction.h"]


#: The parts of the generic model's kernel (one translation unit).
MJCF_PARTS = [f"{MODEL_C}/_arrays.h"] + [f"{MODEL_C}/_mjcf_{part}.h" for part in ("api", "closure", "terms", "methods")]
#: The parts of the generic GPC step's kernel: the generic model's C and the controllers' (one translation unit).
GENERIC_PARTS = MJCF_PARTS[:-1] + [f"{CONTROLLERS_C}/{h}" for h in ("_riccati.h", "_estimate.h", "_generic_step.h",
                                                                     "_generic_control.h", "_generic_psd.h")]


def extension(name: str, source: str, depends: list[str], include: tuple[str, ...] = ()) -> Extension:
    """One C extension of the package, built with the project's flags."""
    return Extension(name, sources=[source], depends=depends,
                     include_dirs=[numpy.get_include(), MODEL_C, CONTROLLERS_C, *include], extra_compile_args=FLAGS)


def mujoco_include() -> str | None:
    """The headers in the installed mujoco wheel (``mujoco/include``), without importing mujoco."""
    spec = importlib.util.find_spec("mujoco")
    if spec is None or not spec.submodule_search_locations:
        return None
    folder = Path(list(spec.submodule_search_locations)[0]) / "include"
    return str(folder) if (folder / "mujoco" / "mujoco.h").is_file() else None


def mjcf_extensions() -> list[Extension]:
    """The kernels on MuJoCo's C functions (the generic model, the generic steps, the plant's
    period), where they can be built: mujoco's headers found, a POSIX system."""
    include = mujoco_include()
    if include is None or os.name != "posix":
        print("WARNING: not building sliding_star.model._mjcf_kernels (" +
              ("no mujoco headers found" if include is None else "not a POSIX system") +
              "): the generic model and the plant run on their Python reference", file=sys.stderr)
        return []
    return [extension("sliding_star.model._mjcf_kernels", f"{MODEL_C}/_mjcf_kernels.c", MJCF_PARTS, (include,)),
            extension("sliding_star.controllers._generic_kernels", f"{CONTROLLERS_C}/_generic_kernels.c",
                      GENERIC_PARTS, (include,)),
            extension("sliding_star.plant._plant_kernels", f"{PLANT_C}/_plant_kernels.c",
                      [f"{MODEL_C}/_arrays.h", f"{MODEL_C}/_mjcf_api.h"], (include,))]


BUILD_ERRORS = (CCompilerError, CompileError, ExecError, LinkError, PlatformError, OSError)


class OptionalBuildExt(build_ext):
    """``build_ext`` that skips an extension it cannot build instead of failing the install."""

    def run(self) -> None:
        if os.environ.get("SLIDING_STAR_NO_EXTENSIONS") == "1":
            self._skip("the C extensions", "SLIDING_STAR_NO_EXTENSIONS=1")
            return
        try:
            super().run()
        except BUILD_ERRORS as exc:  # no compiler at all
            self._skip("the C extensions", exc)

    def build_extension(self, ext: Extension) -> None:
        try:
            super().build_extension(ext)
        except BUILD_ERRORS as exc:
            self._skip(ext.name, exc)
            self._failed = getattr(self, "_failed", set()) | {ext.name}

    def _built(self) -> list[Extension]:
        return [e for e in self.extensions if e.name not in getattr(self, "_failed", set())]

    def copy_extensions_to_source(self) -> None:
        # An editable install copies the built extensions beside the sources: not the skipped ones.
        self.extensions = self._built()
        super().copy_extensions_to_source()

    def get_outputs(self) -> list[str]:
        built = {self.get_ext_fullpath(e.name) for e in self._built()}
        return [o for o in super().get_outputs() if not o.endswith((".so", ".pyd")) or o in built]

    @staticmethod
    def _skip(what: str, exc: Exception | str) -> None:
        print(f"WARNING: building {what} failed ({exc}); installing without the compiled kernels: "
              "the package runs on its Python reference implementation (slower; see "
              "docs/controllers.md, Backends)", file=sys.stderr)


setup(
    cmdclass={"build_ext": OptionalBuildExt},
    ext_modules=[
        extension("sliding_star.model._kernels", f"{MODEL_C}/_kernels.c", MODEL_PARTS),
        *mjcf_extensions(),
        extension("sliding_star.controllers._kernels", f"{CONTROLLERS_C}/_kernels.c", KERNEL_PARTS),
        extension("sliding_star.controllers._riccati", f"{CONTROLLERS_C}/_riccati_ext.c",
                  [f"{CONTROLLERS_C}/_riccati.h", f"{CONTROLLERS_C}/_scipy_lapack.h", HOUSEHOLDER]),
        extension("sliding_star.controllers._qp", f"{CONTROLLERS_C}/_qp_ext.c",
                  [f"{CONTROLLERS_C}/_qp.h", f"{CONTROLLERS_C}/_scipy_lapack.h", HOUSEHOLDER]),
    ]
)
