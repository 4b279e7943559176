"""A foreign solver as a plug-in: nonlinear MPC with do-mpc (IPOPT) on the CasADi model (5).

The controller minimises the cost of the full-action GPC (the paper's criterion (17) with the
square-root weights ``qy``, ``qu`` of ``GPCConfig``),

    sum_{j=1..N} |qy (y(k+j) - w(k+j))|^2 + sum_{j=0..N-1} |qu F(k+j)|^2,

but on the nonlinear reduced model (5) y'' = f(y, y') + g(y) F itself (``CasadiModel``,
orthogonal collocation by do-mpc) instead of its linearization (7)-(9); the resultant F is
distributed by (6). It reports IPOPT's iterations and success per step as diagnostics.

Needs the extra ``do-mpc`` (``pip install -e '.[do-mpc]'``). Run::

    sliding-star run examples/dompc_nmpc.toml --duration 1
"""

from __future__ import annotations

import time
import warnings

import casadi as ca
import numpy as np

from sliding_star.controllers.api import BackwardDifference, ModelTerms, ReferenceWindow, check_ts, window_positions
from sliding_star.model.casadi_model import CasadiModel
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement

with warnings.catch_warnings():  # do-mpc warns at import about optional features (ONNX, OPC UA, torch)
    warnings.simplefilter("ignore")
    import do_mpc

#: Factor on the cost: errors of 0.01 mm weigh about 1 in IPOPT's terms (the optimum is unchanged).
COST_SCALE = 1e10


class DoMpcNMPC:
    """Nonlinear MPC by do-mpc: the model, the solver and its warm start are set up once in ``reset``."""

    def __init__(self, n: int, qy: float, qu: float, collocation_deg: int) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ParameterError(f"dompc-nmpc: n must be an integer >= 1, got {n!r}")
        if not (qy > 0 and qu >= 0 and np.isfinite(qy) and np.isfinite(qu)):
            raise ParameterError(f"dompc-nmpc: qy must be > 0 and qu >= 0, got qy={qy!r}, qu={qu!r}")
        self.horizon, self.qy, self.qu, self.deg = n, float(qy), float(qu), int(collocation_deg)
        self._window = np.zeros((n, 2))
        self._stats: dict[str, float] = {}

    def reset(self, model: RobotModel, ts: float) -> None:
        self.ts = check_ts(ts)
        self.terms, self.velocity = ModelTerms(model), BackwardDifference(self.ts)
        with warnings.catch_warnings():  # casadi 3.8's notice on numpy calls inside do-mpc 5.1
            warnings.simplefilter("ignore", FutureWarning)
            self.mpc = self._build(CasadiModel(model))
        self._first = True

    def _build(self, cm: CasadiModel) -> "do_mpc.controller.MPC":
        """The do-mpc model (5) and the MPC of the GPC criterion, set up for IPOPT."""
        m = do_mpc.model.Model("continuous", "SX")
        y, yd = m.set_variable("_x", "y", (2, 1)), m.set_variable("_x", "yd", (2, 1))
        force = m.set_variable("_u", "F", (2, 1))
        w = m.set_variable("_tvp", "w", (2, 1))
        f, g = cm.reduced(y, yd)
        m.set_rhs("y", yd)
        m.set_rhs("yd", f + g @ force)  # (5)
        m.setup()
        mpc = do_mpc.controller.MPC(m)
        mpc.settings.n_horizon, mpc.settings.t_step = self.horizon, self.ts
        mpc.settings.collocation_deg = self.deg
        mpc.settings.store_full_solution = False
        mpc.settings.store_lagr_multiplier = False
        mpc.settings.supress_ipopt_output()
        err = y - w
        stage = COST_SCALE * (self.qy**2 * ca.sumsqr(err) + self.qu**2 * ca.sumsqr(force))
        mpc.set_objective(lterm=stage, mterm=COST_SCALE * self.qy**2 * ca.sumsqr(err))
        mpc.set_rterm(F=0.0)  # the full-action criterion weighs F itself (in lterm), not its changes
        template = mpc.get_tvp_template()

        def tvp(t_now: float):
            for j in range(self.horizon + 1):  # stage j holds w(k+j); stage 0 (fixed x(k)) takes w(k+1)
                template["_tvp", j, "w"] = self._window[max(j, 1) - 1]
            return template

        mpc.set_tvp_fun(tvp)
        mpc.setup()
        return mpc

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        y = np.asarray(measurement.y, dtype=float)
        yd = self.velocity.update(y)  # backward difference, as the built-in controllers
        self._window = window_positions(reference, self.horizon)  # w(k+1) ... w(k+N)
        x0 = np.concatenate([y, yd]).reshape(-1, 1)
        if self._first:
            self.mpc.x0 = x0
            self.mpc.set_initial_guess()
            self._first = False
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            force = np.asarray(self.mpc.make_step(x0), dtype=float).reshape(-1)
        stats = self.mpc.solver_stats
        self._stats = {"ipopt_iterations": float(stats.get("iter_count", np.nan)),
                       "ipopt_success": 1.0 if stats.get("success", False) else 0.0,
                       "solve_ms": (time.perf_counter() - t0) * 1e3}
        return self.terms.distribute(y, force)  # (6)

    def diagnostics(self) -> dict[str, float]:
        """IPOPT's iteration count, success (1/0) and the solve's wall time [ms] of the last step."""
        return self._stats


def make_dompc_nmpc(n: int = 20, qy: float = 1.0, qu: float = 3e-6, collocation_deg: int = 2) -> DoMpcNMPC:
    """Nonlinear MPC by do-mpc and IPOPT on the reduced model (5), the full-action GPC's cost.

    Parameters
    ----------
    n : int
        Prediction horizon N [samples], >= 1.
    qy : float
        Square-root output weight [1/m], > 0.
    qu : float
        Square-root weight on the resultant F [1/N], >= 0.
    collocation_deg : int
        Degree of do-mpc's orthogonal collocation per sample (1 ... 5).
    """
    return DoMpcNMPC(n, qy, qu, collocation_deg)
