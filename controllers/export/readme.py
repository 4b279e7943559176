"""README.md of an exported controller folder: what it is, how to build it, its API."""

from __future__ import annotations

from sliding_star.controllers.export.generator import KERNEL_HEADERS, ExportSpec

__all__ = ["text"]

_GPC = """\
The GPC of *Predictive Control of Redundant Parallel Robots and Trajectory Planning* for {robot},
one step per call: the platform position y(k) from the encoders (forward kinematics of the nominal
model), the velocity estimate, the difference linearization (7)-(9) of the nominal model (5) at
X(k), the exact zero-order-hold model (10) (incremental: (13)-(16) with the extended state (15) and
model (14)), criterion (17)-(19) by a square-root Riccati recursion{bounded}, and the minimum-norm
distribution (6) to the {nu} drives."""

_BOUNDED = (", with the drive-force bounds inside the optimisation: if the recursion's moves leave the box, "
            "the stacked system (19) from the prediction (11)-(12) and a dual active-set QP on its QR "
            "(warm-started from the previous step's active set)")

_PSD_FF = """\
The PSD with model feedforward for {robot}, one step per call:
u(k) = sat(u_ff(k) + PID(e(k))), e(k) = IK(w(k)) - q(k) per drive; u_ff is the nominal model's inverse
dynamics (4)-(6) of the reference at the middle of the period the force is held over (the mean of
w(k) and w(k+1), of their velocities and accelerations); the PID has a filtered derivative and
anti-windup by clamping."""

_API = """\
## API (`ssc.h`)

```c
#include "ssc.h"

static ssc_controller c;                 /* all the state and workspace: sizeof(ssc_controller) bytes */
ssc_init(&c);                            /* at rest; ssc_reset(&c) starts a new run */
int rc = ssc_step(&c, q, w, wd, wdd, u); /* once per sampling instant k */
if (rc != SSC_OK) ... ssc_error_text(rc) ...
```

| argument | shape | unit | what |
|---|---|---|---|
| `q` | `SSC_NQ` = {nu} | {q_units} | drive encoder readings q(k) at the sampling instant k |
| `w` | `SSC_N` x `SSC_NY` = {n} x {k}, row-major | {y_units} | reference positions w(k+1) ... w(k+N) ({y_names}) |
| `wd`, `wdd` | the same | /s, /s^2 | their velocities and accelerations ({derivs}) |
| `u` | `SSC_NU` = {nu} | {u_units} | drive inputs u(k), held by the drives over [k Ts, (k+1) Ts) |

Sample conventions: at step k the controller receives the encoder readings taken at k and the
reference window of the *next* N samples, w(k+1) first (past the end of a reference its last
sample repeated); it returns u(k) at once. Ts = {ts} s. Velocities are not measured: the first
step after `ssc_init` or `ssc_reset` is taken at rest (the run starts at rest). The controller
sees only q, never the plant's state{gpc_y}. `ssc_step` returns `SSC_OK` (0) or a negative code
(`ssc.h`, `ssc_error_text`): a reading without a platform position, a position out of reach, the
linearized model beyond the closed-form prediction's radius, a criterion possibly rank deficient,
a bounded criterion without optimum, non-finite forces; then `u` is not written and the run is to
be stopped or the controller reset. Where the Python controller would fall back to its reference
implementation on such a step, this one reports the code instead.

No allocation: `ssc_controller` holds every array (sizes are compile-time constants of
`ssc_params.h`); the step calls libm only. One `ssc_controller` per controlled robot; the
functions keep no other state (no globals but the constants), so several controllers can run side
by side.
"""


def text(spec: ExportSpec, ts: float, files: list[str], flags: str, lockstep_note: str, model: object) -> str:
    """The README.md of one exported folder (``model``: the nominal model it was generated from)."""
    gpc = spec.kind == "gpc"
    bounded = bool(spec.macros.get("SSC_BOUNDED"))
    robot = "Sliding Star" if model.name == "sliding_star" else f"the robot {model.name!r} (its model generated from its MJCF)"
    nu, k = int(model.n_drives), int(model.n_outputs)
    what = (_GPC.format(bounded=_BOUNDED if bounded else "", robot=robot, nu=nu) if gpc
            else _PSD_FF.format(robot=robot))
    table = "\n".join(f"| {k} | {v} |" for k, v in spec.summary)
    api = _API.format(n=spec.macros["SSC_N"], ts=repr(float(ts)), nu=nu, k=k, y_names=", ".join(model.output_names),
                      y_units=", ".join(dict.fromkeys(model.output_units)),
                      q_units=", ".join(dict.fromkeys("rad" if u == "N m" else "m" for u in model.drive_units)),
                      u_units=", ".join(dict.fromkeys(model.drive_units)),
                      derivs="not read by the GPC: pass NULL" if gpc else "w(k+1), w'(k+1), w''(k+1): the PSD reads row 0",
                      gpc_y=" (the platform position y is computed from q inside the step)" if gpc else "")
    listing = "\n".join(f"- `{f}`" for f in files + ["inputs.csv", "expected.csv"])
    shared = [f"`{f}` (`{KERNEL_HEADERS[f][1].rsplit('/', 1)[-1]}`)" for f in files if f in KERNEL_HEADERS]
    if shared:
        listing += (f"\n\n{', '.join(shared)}: the package's compiled kernels' own plain C, copied as they are "
                    "(their includes of one another by the names here); the package's compiled model and "
                    "controllers run the same code.")
    if model.name != "sliding_star":
        api += ("\nThe model's loop closures are warm-started as the Python model's are: from home, from the run's "
                "first platform position `ssc_start` (`ssc_params.c`: the scenario's reference start) and then from "
                "the configurations of the last steps; a run that starts elsewhere works too (its first closure then "
                "starts from the home configuration `ssc_qpos0`).\n")
    return f"""# Exported controller: {spec.name}

{what}

Every parameter is baked into `ssc_params.h` and `ssc_params.c` (generated by
`sliding-star export-c`; the other sources are the same for every export):

| parameter | value |
|---|---|
{table}

## Build

```bash
cc {flags} DIR/*.c -lm -o lockstep     # builds the lockstep harness with the step
./lockstep DIR/inputs.csv > forces.csv   # the drive forces per step, as CSV
./lockstep DIR/inputs.csv 20             # ... and the time per step (fastest of 20 passes) on stderr
```

To use the step in a drive controller, compile every `.c` file but `lockstep.c` with your sources
(C99, libm only; no Python, MuJoCo or NumPy headers).

{api}
## Lockstep check

{lockstep_note}

## Files

{listing}
"""
