"""The identification's least squares on the regressor against ``mujoco.sysid`` on the same experiment.

    python -m benchmarks.bench_identification [--noise 1e-6] [--chunk 0.1] [--json out.json]

One experiment of ``sliding-star identify`` on Sliding Star (payload 0.8 kg, carriage masses x1.2,
viscous friction 6 N s/m on each guide; the 6 s excitation tracked by full-action GPC), then the
eight parameters that enter the dynamics linearly (payload, carriage_mass_scale, viscous and
Coulomb friction per drive) estimated twice from the same drive forces and encoder readings:

- by the regressor (``scenarios.identify``: one bounded linear least squares);
- by ``mujoco.sysid`` (the optional extra ``mujoco[sysid]``): box-bounded nonlinear least squares
  over rollouts, MuJoCo's own optimiser (``optimizer="mujoco"``), from the nominal values; the
  recorded drive forces replayed open loop from states reconstructed from the encoders (the
  least-squares loop closure of the filtered readings and its time derivative) in chunks of
  ``--chunk`` seconds (an unstable closed-loop robot drifts away from its recording over longer
  replays), the encoders against the rollouts' drive positions (``jointpos`` sensors added to
  the spec); its confidence intervals from ``sysid.calculate_intervals``.

The arm lengths are the plant's (nominal) in both: they enter nonlinearly, and the regressor's
path calibrates them from the redundant encoders first (``scenarios.identify.calibration``).
Prints each estimate with its standard deviation, its error and the wall time of each path.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from sliding_star.builders import sliding_star_mjcf as mjcf  # noqa: E402
from sliding_star.scenarios import config  # noqa: E402
from sliding_star.scenarios.identify import core, estimate, excitation, experiment  # noqa: E402
from sliding_star.scenarios.identify import model as model_mod  # noqa: E402

try:
    from mujoco import sysid
    HAVE_SYSID = hasattr(sysid, "optimize")
except ImportError:  # mujoco without the extra's packages
    sysid, HAVE_SYSID = None, False

KEYS = ("payload", "carriage_mass_scale", "viscous_friction", "coulomb_friction")
PLANT = {"payload": 0.8, "carriage_mass_scale": 1.2, "viscous_friction": [6.0, 6.0, 6.0]}


def scenario(noise: float) -> config.Scenario:
    """The perturbed Sliding Star with the test trajectory's start as the excitation's centre."""
    raw = {"plant": PLANT, "reference": {"planner": "test_trajectory"}, "controllers": [{"name": "gpc-full"}]}
    if noise:
        raw["sensors"] = {"noise": noise}
    return config.from_raw(raw, config.SCENARIO_DIR / "identification_benchmark.toml")


def regressor_path(scn: config.Scenario) -> tuple[core.Identification, float]:
    t0 = time.perf_counter()
    ident = core.identify(scn, KEYS)
    return ident, time.perf_counter() - t0


def _spec() -> mujoco.MjSpec:
    """The nominal Sliding Star with a jointpos sensor on each drive."""
    spec = mujoco.MjSpec.from_file(str(mjcf.DEFAULT_MJCF))
    for i in mjcf.LEGS:
        spec.add_sensor(name=f"q{i}", type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                        objname=f"drive{i}")
    return spec


def _parameters(spec: mujoco.MjSpec) -> "sysid.ParameterDict":
    params = sysid.ParameterDict()
    m_platform = float(spec.body("platform").mass)
    m_carriage = [float(spec.body(f"carriage{i}").mass) for i in mjcf.LEGS]
    params.add(sysid.Parameter("payload", 0.0, 0.0, 5.0, modifier=lambda s, p: setattr(
        s.body("platform"), "mass", m_platform + p.value[0])))
    params.add(sysid.Parameter("carriage_mass_scale", 1.0, 0.1, 10.0, modifier=lambda s, p: [
        setattr(s.body(f"carriage{i}"), "mass", m_carriage[i - 1] * p.value[0]) for i in mjcf.LEGS]))
    for i in mjcf.LEGS:
        params.add(sysid.Parameter(f"viscous_friction{i}", 0.0, 0.0, 500.0, modifier=lambda s, p, i=i: setattr(
            s.joint(f"drive{i}"), "damping", [p.value[0], 0.0, 0.0])))
    for i in mjcf.LEGS:
        params.add(sysid.Parameter(f"coulomb_friction{i}", 0.0, 0.0, 50.0, modifier=lambda s, p, i=i: setattr(
            s.joint(f"drive{i}"), "frictionloss", p.value[0])))
    return params


def sysid_path(scn: config.Scenario, exp: experiment.Experiment, chunk: float) -> tuple[dict, dict, float]:
    """``mujoco.sysid`` on the experiment (module docstring): estimates, standard deviations, seconds.

    Long: the chunks' states, signals and the optimisation in order.
    """
    t0 = time.perf_counter()
    spec = _spec()
    model = spec.compile()
    ts, dt = float(exp.t[1] - exp.t[0]), model.opt.timestep
    sub = int(round(ts / dt))
    dyn = model_mod.JointDynamics("sliding_star", model_mod.nominal_values("sliding_star", KEYS))
    q = estimate.lowpass(exp.encoders, ts, estimate.FilterConfig())
    s = np.empty((q.shape[0], dyn.nv))
    guess = None
    for k in range(q.shape[0]):
        s[k] = guess = dyn.joint_state(q[k], guess)
    sd = np.gradient(s, ts, axis=0)
    steps = int(round(chunk / ts))
    states, controls, sensors = [], [], []
    for start in range(10, q.shape[0] - steps - 10, steps):  # leave the filter's ends out
        states.append(sysid.create_initial_state(model, s[start], sd[start]))
        u = np.repeat(exp.forces[start:start + steps], sub, axis=0)  # the zero-order hold at the physics step
        t_u = dt * np.arange(u.shape[0])  # each replay's clock starts at 0 (its initial state's time)
        controls.append(sysid.TimeSeries(t_u, u))
        t_q = ts * np.arange(1, steps + 1)  # the readings after each held force
        sensors.append(sysid.TimeSeries.from_names(t_q, exp.encoders[start + 1:start + steps + 1], model))
    ms = sysid.ModelSequences("sliding_star", spec, [f"chunk{i}" for i in range(len(states))], states, controls,
                              sensors)
    params = _parameters(spec)
    residual_fn = sysid.build_residual_fn(models_sequences=[ms])
    opt, result = sysid.optimize(initial_params=params, residual_fn=residual_fn, optimizer="mujoco", verbose=False,
                                 max_iters=50)
    residuals, _, _ = residual_fn(opt.as_vector(), opt)
    _, intervals = sysid.calculate_intervals(residuals, result.jac)
    wall = time.perf_counter() - t0
    values = dict(zip(opt.get_non_frozen_parameter_names(), opt.as_vector()))
    half = 1.959963984540054  # the 95 % interval's half width in standard deviations (n large)
    std = dict(zip(opt.get_non_frozen_parameter_names(), np.asarray(intervals) / half))
    return values, std, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", type=float, default=0.0, help="encoder noise [m] (default 0)")
    parser.add_argument("--chunk", type=float, default=0.1, help="length of sysid's replays [s]")
    parser.add_argument("--json", help="write the numbers here")
    args = parser.parse_args()
    scn = scenario(args.noise)
    ident, wall_regressor = regressor_path(scn)
    truth = {"payload": 0.8, "carriage_mass_scale": 1.2, **{f"viscous_friction{i}": 6.0 for i in (1, 2, 3)},
             **{f"coulomb_friction{i}": 0.0 for i in (1, 2, 3)}}
    flat = lambda d: {**{k: d[k] for k in ("payload", "carriage_mass_scale")},  # noqa: E731
                      **{f"{k}{i + 1}": d[k][i] for k in ("viscous_friction", "coulomb_friction") for i in range(3)}}
    rows = {"regressor": (flat(ident.parameters), flat(ident.std), wall_regressor)}
    if HAVE_SYSID:
        rows["mujoco.sysid"] = sysid_path(scn, ident.experiment, args.chunk)
    else:
        print("mujoco.sysid is not installed: pip install 'sliding-star[sysid]'")
    print(f"noise {args.noise:g} m; experiment {ident.experiment.t[-1]:.2f} s tracked by gpc-full "
          f"(the regressor's wall time includes the design and the experiment: {ident.timing})")
    print(f"{'parameter':22s}" + "".join(f"{name:>34s}" for name in rows))
    for key, true in truth.items():
        cells = "".join(f"{v[key]:>14.6g} ± {s[key]:<9.2g} ({v[key] - true:+.1e})" for v, s, _ in rows.values())
        print(f"{key:22s}{cells}")
    print("wall time [s]         " + "".join(f"{w:>34.2f}" for _, _, w in rows.values()))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({name: {"values": v, "std": s, "wall_s": w} for name, (v, s, w) in rows.items()}, f, indent=2)


if __name__ == "__main__":
    main()
