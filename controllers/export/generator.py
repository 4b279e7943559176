"""The generated part of an exported controller: its parameters as C (``ssc_params.h``, ``ssc_params.c``).

A controller made and reset by the runner is read once (its configuration, weights, gains, the
nominal model's constants) and every number it steps with is written out as a C literal that
reads back to the same double (``repr`` of a Python float is the shortest such decimal). The C
templates beside this module (``c/``) compute the step from these constants alone, with the
compiled kernels' own plain-C headers (``KERNEL_HEADERS``: the model in closed form, the velocity
part of its linearization, the prediction and the stacked system, the Householder QR, the Riccati
recursion, the QP), which the export
copies into the folder (``_qp.h`` as ``ssc_qp.h``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sliding_star.controllers.gpc import TAILS
from sliding_star.controllers.gpc_controller import GPC
from sliding_star.controllers.predictor import SERIES_ORDER, SERIES_RADIUS, SecondOrderPredictor
from sliding_star.controllers.psd_ff import PSDFeedforward
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.model.protocol import Model
from sliding_star.controllers.export.mjcf_constants import ModelTables, generic_tables

__all__ = ["ExportSpec", "gpc_spec", "psd_ff_spec", "params_files"]

#: The C files each kind of controller needs (besides the common ones): templates of ``c/`` and
#: kernel headers (``KERNEL_HEADERS``).
TEMPLATES = {
    "gpc": ["ssc_gpc.c", "ssc_closed_form.h", "ssc_linearization.h", "ssc_gpc_prediction.h", "ssc_householder.h"],
    "gpc_riccati": ["ssc_riccati.h"],
    "gpc_bounded": ["ssc_qp.h"],
    "psd_ff": ["ssc_psd_ff.c", "ssc_closed_form.h"],
    "generic_gpc": ["ssc_ggpc.c", "ssc_gmodel.c", "ssc_gmodel.h", "ssc_householder.h"],
    "generic_psd_ff": ["ssc_gpsd_ff.c", "ssc_gmodel.c", "ssc_gmodel.h"],
    "common": ["ssc.h", "ssc_errors.c", "lockstep.c"],
}
#: The compiled kernels' headers that are plain C (no Python, NumPy or LAPACK needed): the exported
#: folder holds copies of these very files, named with its prefix (``_qp.h`` as ``ssc_qp.h``).
#: Name in the folder -> (package, path inside it).
KERNEL_HEADERS = {
    "ssc_closed_form.h": ("sliding_star.model", "_closed_form.h"),          # Sliding Star's model (2)-(6)
    "ssc_linearization.h": ("sliding_star.controllers", "c/_linearization.h"),  # the velocity part of (7)-(8)
    "ssc_gpc_prediction.h": ("sliding_star.controllers", "c/_gpc_prediction.h"),  # series, (10)-(12), (14), (19)
    "ssc_householder.h": ("sliding_star.controllers", "c/_householder.h"),  # the plain-C QR (LAPACK's dgeqr2)
    "ssc_riccati.h": ("sliding_star.controllers", "c/_riccati.h"),          # criterion (17)-(19) by Riccati
    "ssc_qp.h": ("sliding_star.controllers", "c/_qp.h"),                    # the dual active-set QP
}
#: Doubles of LAPACK's workspace in the Riccati recursion's layout (``ric_layout_of``: 64 per
#: column of a stage), unused by the export (its QR is householder_qr) but part of the layout.
RIC_LAPACK_BLOCK = 64
#: Velocity estimates of the GPC the export implements (``controllers.velocity``).
EXPORTED_VELOCITIES = ("disturbance", "difference")
#: Stopping rule of the platform sensor's forward kinematics (``kinematics.ForwardKinematics``).
FK_TOL, FK_MAX_ITER = 1e-13, 20


@dataclass
class ExportSpec:
    """What the C of one controller is generated from.

    Attributes
    ----------
    kind : {"gpc", "psd_ff"}
    name : str
        The controller's name (``gpc-full``, ``gpc-incremental``, ``psd-ff``).
    macros : dict
        ``#define`` name -> value (ints, floats) of ``ssc_params.h``.
    arrays : dict
        Name -> flat float array of ``ssc_params.c`` (``const double NAME[]``).
    scalars : dict
        Name -> float or int constant of ``ssc_params.c``.
    summary : list of (str, str)
        Parameter, value: the README's table.
    templates : list of str
        The template files this controller needs.
    """

    kind: str
    name: str
    macros: dict = field(default_factory=dict)
    arrays: dict = field(default_factory=dict)
    scalars: dict = field(default_factory=dict)
    summary: list = field(default_factory=list)
    templates: list = field(default_factory=list)


def exported_header(text: str) -> str:
    """A kernel header's text as the exported folder holds it: its includes of the other kernel
    headers name them as the folder does (``#include "_householder.h"`` as ``"ssc_householder.h"``);
    nothing else changes."""
    names = {path.rsplit("/", 1)[-1]: name for name, (_, path) in KERNEL_HEADERS.items()}
    return re.sub(r'#include "(\w+\.h)"', lambda m: f'#include "{names.get(m.group(1), m.group(1))}"', text)


def c_double(x: float) -> str:
    """A C literal of the double x that reads back to x exactly."""
    x = float(x)
    if not math.isfinite(x):
        raise ParameterError(f"a parameter of the exported controller is not finite: {x!r}")
    text = repr(x)
    return text if any(ch in text for ch in ".en") else text + ".0"


def _model_const(model: RobotModel) -> str:
    """The initializer of ``ssc_model`` (``ModelConst`` of ``_closed_form.h``): per leg (p0x, p0z, ex,
    ez, L, rx, rz, m_arm, M_qq, M_phiphi, g_q, b: the drive's viscous friction), the platform's
    inertia and weight, gravity; the values the compiled model kernel is made with (``RobotModel``)."""
    g = model.geometry
    legs = [[g.p0[i, 0], g.p0[i, 1], g.e[i, 0], g.e[i, 1], g.length[i], g.arm_com[i, 0], g.arm_com[i, 1],
             g.m_arm[i], model.m_qq[i], model.m_pp[i], model.drive_gravity[i], model.damping[i]] for i in range(3)]
    rows = ",\n        ".join("{" + ", ".join(c_double(v) for v in leg) + "}" for leg in legs)
    inertia, weight, gravity = model.platform_inertia, g.m_platform * g.gravity, g.gravity
    platform = {"mp0": inertia[0], "mp1": inertia[1], "gp0": weight[0], "gp1": weight[1],
                "grav_x": gravity[0], "grav_z": gravity[1]}
    fields = ", ".join(f".{key} = {c_double(value)}" for key, value in platform.items())
    return f"const ModelConst ssc_model = {{\n    .leg = {{\n        {rows}}},\n    {fields}}};"


def _sensor_legs(model: RobotModel) -> np.ndarray:
    """The legs the platform sensor computes y with, (3, 5): p0x, p0z, ex, ez, L per leg."""
    g = model.geometry
    return np.column_stack([g.p0, g.e, g.length]).astype(float)


def _mjcf_model(model: object) -> bool:
    """Whether a model is the model of an MJCF (its MjModel ``model``: the export's tables)."""
    return isinstance(getattr(model, "model", None), mujoco.MjModel)


def _check_model(model: object, name: str) -> Model:
    """The model, if the export covers it: Sliding Star's closed form (its ``geometry``) or the
    model of an MJCF."""
    if getattr(model, "geometry", None) is None and not _mjcf_model(model):
        raise ParameterError(f"controller {name!r}: the C export covers Sliding Star's closed-form model and the "
                             f"models of the family's MJCF robots, not a {type(model).__name__}")
    return model


def gpc_spec(ctrl: GPC, name: str) -> ExportSpec:
    """The constants of a GPC (``gpc-full`` or ``gpc-incremental``) after ``reset``.

    Raises
    ------
    ParameterError
        A configuration the export does not implement (named).
    """
    cfg = ctrl.config
    model = _check_model(ctrl._model, name)
    generic = _mjcf_model(model)
    refused = [("qu = 0", cfg.qu == 0), ("fault_aware", cfg.fault_aware),
               (f"delay = {cfg.delay}", cfg.delay not in (None, 0)),
               ("increment_limit", cfg.increment_limit is not None), ("output_bounds", cfg.output_bounds is not None),
               (f"velocity = {cfg.velocity!r}", cfg.velocity not in EXPORTED_VELOCITIES)]
    for what, bad in refused:
        if bad:
            raise ParameterError(f"controller {name!r}: {what} is not in the C export (it exports the GPC with "
                                 f"velocity {' or '.join(EXPORTED_VELOCITIES)}, bounds on the drive inputs, no delay)")
    k = int(model.n_outputs)
    n, n_o, n_u, nu = cfg.n, cfg.n_o, cfg.n_u_eff, ctrl._nu
    rows_g, cols = (n - n_o) * k, n_u * nu
    qy = np.asarray(ctrl._qy[:rows_g], dtype=float)  # the weights the controller steps with (per output row)
    qu = np.asarray(ctrl._qu, dtype=float)
    ric_qy = np.concatenate([np.zeros(k * n_o), qy])
    qu_sq = 0.0
    for v in qu.tolist():  # the kernel's order of summation
        qu_sq += v * v
    riccati = not (generic and cfg.bounds)  # the generic model's bounded GPC solves the QP alone
    spec = ExportSpec("gpc", name)
    spec.macros = {"SSC_N": n, "SSC_NO": n_o, "SSC_NUC": n_u, "SSC_NDESIGN": nu, "SSC_INCREMENTAL": int(cfg.incremental),
                   "SSC_BOUNDED": int(cfg.bounds), "SSC_RICCATI": int(riccati),
                   "SSC_TAIL": TAILS.index(cfg.tail), "SSC_TAIL_HOLD": int(cfg.tail == "hold"),
                   "SSC_DESIGN_FORCE": int(cfg.design == "force"),
                   "SSC_VELOCITY_MODEL": int(cfg.velocity == "disturbance"), "SSC_EPS": float(cfg.eps),
                   "SSC_ROWS_G": rows_g, "SSC_COLS": cols, "SSC_M": rows_g + cols,
                   "SSC_SERIES_ORDER": SERIES_ORDER, "SSC_SERIES_RADIUS": float(SERIES_RADIUS),
                   "SSC_RIC_WORK": riccati_workspace(n, n_u, nu, k, cfg.incremental, cfg.tail),
                   "SSC_QP_DOUBLES": qp_workspace(cols)}
    spec.arrays = {"ssc_qy": qy, "ssc_ric_qy": ric_qy, "ssc_qu": qu}
    if not generic:  # the closed-form prediction's series (k = 2)
        spec.arrays["ssc_coef"] = SecondOrderPredictor(n, cfg.incremental).coefficients.ravel()
    common = bool(np.all(qy == qy[0]))
    spec.scalars = {"ssc_qy_is_common": int(common), "ssc_qy_common": float(qy[0]) if common else 0.0,
                    "ssc_qu_min": float(qu.min()), "ssc_qu_sq": qu_sq,
                    "ssc_tol": float(max(rows_g + cols, cols) * 2.220446049250313e-16)}
    designed = f"drive inputs ({nu})" if cfg.design == "drives" else f"resultant F ({k}), distributed by (6)"
    spec.summary = [("horizons N, N_o, N_u", f"{n}, {n_o}, {n_u}"), ("incremental", str(cfg.incremental).lower()),
                    ("designed", designed), ("qy [1/m], qu [1/N]", f"{cfg.qy!r}, {cfg.qu!r}"), ("tail", cfg.tail),
                    ("bounds on the drive forces", str(cfg.bounds).lower()), ("velocity estimate", cfg.velocity),
                    ("eps [m/s]", repr(float(cfg.eps)))]
    if generic:
        spec.summary.append(("weights per output (qy) and designed input (qu)",
                             ", ".join(repr(float(v)) for v in ctrl._qy_c) + "; "
                             + ", ".join(repr(float(v)) for v in ctrl._qu_c)))
    spec.templates = (TEMPLATES["generic_gpc" if generic else "gpc"] + (TEMPLATES["gpc_riccati"] if riccati else [])
                      + (TEMPLATES["gpc_bounded"] if cfg.bounds else []))
    return spec


def riccati_workspace(n: int, n_u: int, nu: int, k: int, incremental: bool, tail: str) -> int:
    """Doubles of the Riccati recursion's workspace: ``ric_workspace_size`` of ``_riccati.h`` (its
    ``ric_layout_of``) for k outputs."""
    nx = 3 * k if incremental else 2 * k
    held = tail == "hold" and n_u < n
    nz = nx + (nu if held else 0)
    mmax, ncol = nz + nu + k, nu + nx + 1
    return mmax * ncol + nz * (nz + 1) + ncol + RIC_LAPACK_BLOCK * ncol + n_u * nu * ncol + 2 * nx


def qp_workspace(cols: int) -> int:
    """Doubles of the QP's workspace for ``cols`` designed moves in a box (no rows of D):
    ``qp_work_doubles(cols, 0) + cols`` of ``_qp.h`` (``qp_solve_least_squares``)."""
    return 2 * cols * cols + 6 * cols + cols


def psd_ff_spec(ctrl: PSDFeedforward, name: str) -> ExportSpec:
    """The constants of the PSD with model feedforward after ``reset``.

    Raises
    ------
    ParameterError
        A configuration the export does not implement (named).
    """
    fb = ctrl.feedback
    model = _check_model(fb._model, name)
    if fb.config.velocity != "difference":
        raise ParameterError(f"controller {name!r}: velocity = {fb.config.velocity!r} is not in the C export "
                             "(it exports the backward difference)")
    gains = [np.ndim(g) for g in (fb.kp, fb.ki, fb.kd)]
    if any(gains):
        raise ParameterError(f"controller {name!r}: per-drive gains are not in the C export")
    spec = ExportSpec("psd_ff", name)
    spec.macros = {"SSC_N": 1, "SSC_KP": float(fb.kp), "SSC_KI": float(fb.ki), "SSC_KD": float(fb.kd),
                   "SSC_ALPHA": float(fb._alpha), "SSC_ANTI_WINDUP": int(fb.config.anti_windup)}
    rotary = set(model.drive_units) == {"N m"}
    units = "Kp [N m/rad], Ki [N m/(rad s)], Kd [N m s/rad]" if rotary else "Kp [N/m], Ki [N/(m s)], Kd [N s/m]"
    spec.summary = [(units, f"{float(fb.kp)!r}, {float(fb.ki)!r}, {float(fb.kd)!r}"),
                    ("derivative filter a = T_f / (T_f + Ts)", repr(float(fb._alpha))),
                    ("anti-windup (clamping)", str(fb.config.anti_windup).lower())]
    spec.templates = list(TEMPLATES["generic_psd_ff" if _mjcf_model(model) else "psd_ff"])
    return spec


def _header(spec: ExportSpec, ts: float, model: object, tables: ModelTables | None) -> str:
    """``ssc_params.h``: sizes and scalar parameters as macros, the constants' declarations."""
    robot = "Sliding Star's nominal model" if tables is None else f"the nominal model of {model.name!r}"
    k, nu = int(model.n_outputs), int(model.n_drives)
    units = ", ".join(model.output_units)
    lines = ["/* The parameters of the exported controller step, generated by sliding-star export-c: do not edit.",
             f" * Controller {spec.name} on {robot}. */",
             "#ifndef SSC_PARAMS_H", "#define SSC_PARAMS_H", "",
             f'#define SSC_CONTROLLER "{spec.name}"',
             f"#define SSC_KIND_GPC {int(spec.kind == 'gpc')}",
             f"#define SSC_GENERIC {int(tables is not None)} /* 0: Sliding Star's closed form; 1: a model from its MJCF */",
             f"#define SSC_NQ {nu} /* encoder readings (drive positions) [{', '.join('rad' if u == 'N m' else 'm' for u in model.drive_units)}] */",
             f"#define SSC_NY {k} /* platform coordinates ({', '.join(model.output_names)}) [{units}] */",
             f"#define SSC_NU {nu} /* drive inputs [{', '.join(model.drive_units)}] */",
             f"#define SSC_TS {c_double(ts)} /* sampling period [s] */",
             f"#define SSC_FK_TOL {c_double(FK_TOL)} /* forward kinematics: step size at which it stops [m] */",
             f"#define SSC_FK_MAX_ITER {FK_MAX_ITER}"]
    macros = dict(spec.macros) if tables is None else {**tables.macros, **spec.macros}
    for key, value in macros.items():
        lines.append(f"#define {key} {c_double(value) if isinstance(value, float) else int(value)}")
    if tables is None:
        lines += ["", "/* Sliding Star's model in closed form (the compiled kernels' own C) and its constants. */",
                  '#include "ssc_closed_form.h"',
                  "extern const ModelConst ssc_model;      /* the nominal model: legs, platform, gravity (SI units) */",
                  "extern const double ssc_sensor_legs[15]; /* the platform sensor's legs: p0x, p0z, ex, ez, L each */",
                  "extern const double ssc_force_limit[3];  /* drive force limits [N] */"]
    else:
        lines += ["", "/* The model's tables (generated from the compiled MJCF; SI units, MuJoCo's conventions). */"]
        lines += [f"extern const int {key}[{np.size(v)}];" for key, v in tables.ints.items()]
        lines += [f"extern const double {key}[{np.size(v)}];" for key, v in tables.doubles.items()]
    for key, values in spec.arrays.items():
        lines.append(f"extern const double {key}[{len(values)}];")
    for key, value in spec.scalars.items():
        lines.append(f"extern const {'int' if isinstance(value, int) else 'double'} {key};")
    return "\n".join(lines + ["", "#endif /* SSC_PARAMS_H */", ""])


def _array(name: str, values: np.ndarray, per_line: int = 4) -> str:
    items = [c_double(v) for v in np.asarray(values, dtype=float).ravel().tolist()]
    rows = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return f"const double {name}[{len(items)}] = {{\n    " + ",\n    ".join(rows) + "};"


def _int_array(name: str, values: np.ndarray) -> str:
    items = [str(int(v)) for v in np.asarray(values).ravel().tolist()]
    rows = [", ".join(items[i:i + 16]) for i in range(0, len(items), 16)]
    return f"const int {name}[{len(items)}] = {{\n    " + ",\n    ".join(rows) + "};"


def _source(spec: ExportSpec, model: object, tables: ModelTables | None) -> str:
    """``ssc_params.c``: the constants' values."""
    parts = ["/* The constants of the exported controller step, generated by sliding-star export-c: do not edit. */",
             '#include "ssc_params.h"', ""]
    if tables is None:
        parts += [_model_const(model), _array("ssc_sensor_legs", _sensor_legs(model), per_line=5),
                  _array("ssc_force_limit", np.asarray(model.force_limit, dtype=float))]
    else:
        parts += [_int_array(k, v) for k, v in tables.ints.items()]
        parts += [_array(k, v) for k, v in tables.doubles.items()]
    parts += [_array(k, v) for k, v in spec.arrays.items()]
    for key, value in spec.scalars.items():
        parts.append(f"const int {key} = {value};" if isinstance(value, int) else f"const double {key} = {c_double(value)};")
    return "\n".join(parts) + "\n"


def params_files(spec: ExportSpec, model: Model, ts: float,
                 start: np.ndarray | None = None) -> dict[str, str]:
    """``ssc_params.h`` and ``ssc_params.c`` of a controller on its nominal model at Ts [s] (``start``: the
    platform position a run starts at, for a generic model's warm starts)."""
    tables = generic_tables(model, start) if _mjcf_model(model) else None
    return {"ssc_params.h": _header(spec, ts, model, tables), "ssc_params.c": _source(spec, model, tables)}
