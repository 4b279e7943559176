"""The controller step exported as standalone C99 (``sliding-star export-c``).

``sources(ctrl, name, ts)`` gives the files of a folder that builds with
``cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic DIR/*.c -lm``: the C templates of ``c/`` beside
this module (the controller's step, the lockstep harness ``lockstep.c``), copies of the compiled
kernels' own plain-C headers (``generator.KERNEL_HEADERS``, ``_qp.h`` as ``ssc_qp.h``: Sliding
Star's model in closed form, the velocity part of the GPC's linearization, the Householder QR, the
square-root Riccati recursion, and the dual active-set QP where bounds are set; one source for the
kernels and the export) and the generated parameters (``generator``), for a built-in controller
made and reset by the runner:

- ``gpc-full`` and ``gpc-incremental`` (``controllers.gpc_controller.GPC``): the velocity estimate
  in front of the step, the linearization (7)-(9), the ZOH model (10) / (14), criterion
  (17)-(19), bounds on the drive forces (``bounds = true``), the distribution (6);
- ``psd-ff`` (``controllers.psd_ff.PSDFeedforward``): the inverse dynamics (4)-(6) of the reference
  plus the decentralised PID.

The step allocates nothing (every array is in its ``ssc_controller`` struct, of a size fixed at
compile time), needs libm only and no Python, MuJoCo or NumPy header. The model is Sliding Star's
closed form, or for any other robot (the family's, a user's own MJCF) the one ``mjcf_constants``
bakes from its compiled MJCF. Anything else (a plug-in, a composition ``NAME+gravity``, an MJCF
feature that C model does not implement, options the templates do not implement) is refused
with one line naming it (``ParameterError``).
"""

from __future__ import annotations

from importlib import resources
from typing import Any

from sliding_star.controllers.export import generator, readme
from sliding_star.controllers.export.generator import ExportSpec
from sliding_star.controllers.gpc_controller import GPC
from sliding_star.controllers.psd_ff import PSDFeedforward
from sliding_star.controllers.registry import canonical, is_registered
from sliding_star.errors import ParameterError

__all__ = ["EXPORTABLE", "ExportSpec", "check_exportable", "sources", "spec_of"]

#: The controllers ``export-c`` writes C for (registered names).
EXPORTABLE = ("gpc-full", "gpc-incremental", "psd-ff")
#: The compiler command the exported folder is checked with (``DIR`` the folder).
CC_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")


def check_exportable(name: str) -> str:
    """The registered name of ``name`` if its step can be exported, else a one-line ParameterError."""
    base = canonical(name) if isinstance(name, str) else name
    if base not in EXPORTABLE:
        text = name if isinstance(name, str) else ""
        why = ("a composition" if "+" in text else "a plug-in" if ":" in text
               else "a built-in without a C template" if is_registered(text) else "a plug-in or an unknown name")
        raise ParameterError(f"controller {name!r} cannot be exported as C ({why}); the C export covers "
                             f"{', '.join(EXPORTABLE)}")
    return base


def spec_of(ctrl: Any, name: str) -> ExportSpec:
    """The generator's description of a controller made by ``name`` and reset."""
    base = check_exportable(name)
    if base == "psd-ff" and isinstance(ctrl, PSDFeedforward):
        return generator.psd_ff_spec(ctrl, base)
    if base in ("gpc-full", "gpc-incremental") and isinstance(ctrl, GPC):
        return generator.gpc_spec(ctrl, base)
    raise ParameterError(f"controller {name!r}: made as a {type(ctrl).__name__}, which the C export does not know")


def template(name: str) -> str:
    """The text of one C file of the export: a template of ``c/``, or the copy of a kernel header
    (``generator.KERNEL_HEADERS``) read from the installed package that holds it."""
    if name not in generator.KERNEL_HEADERS:
        return resources.files(__package__).joinpath("c", name).read_text(encoding="utf-8")
    package, path = generator.KERNEL_HEADERS[name]
    text = resources.files(package).joinpath(*path.split("/")).read_text(encoding="utf-8")
    return generator.exported_header(text)


def sources(ctrl: Any, name: str, ts: float, lockstep_note: str = "", start: Any = None) -> dict[str, str]:
    """Every file of the exported folder but the lockstep data: file name -> text.

    Parameters
    ----------
    ctrl : Controller
        The controller as the runner made and reset it (its nominal model inside).
    name : str
        Its registered name (or an alias).
    ts : float
        Sampling period [s].
    lockstep_note : str
        What README.md says of inputs.csv and expected.csv (the caller writes them).
    start : array_like, optional
        The platform position a run starts at (k,): a generic model's loop closures are warm-started
        from it and from home, as the Python model's are in a run (default home).
    """
    spec = spec_of(ctrl, name)
    model = ctrl._model if spec.kind == "gpc" else ctrl.feedback._model
    files = generator.params_files(spec, model, ts, start)
    for fname in generator.TEMPLATES["common"] + spec.templates:
        files[fname] = template(fname)
    files["README.md"] = readme.text(spec, ts, sorted(files), " ".join(CC_FLAGS), lockstep_note, model)
    return files
