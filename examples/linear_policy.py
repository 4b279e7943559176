"""A small learned controller: a linear policy fit by least squares to GPC's drive forces on the
test trajectory, then run as a controller in a scenario file beside GPC and PSD.

Nothing heavy to train. The data come from the learning environment (``SlidingStar-v0``,
docs/learning.md) with full-action GPC driving the plant and a small random residual (5 N, white)
on top, so that the states leave the reference a little and GPC's corrections show how it feeds
back; on the reference alone GPC tracks to nanometres and its feedback cannot be told from its
feedforward (a fit to those data alone diverges in closed loop). The policy is

    u(k) = W o(k) + b

with o(k) the environment's observation (encoders, their backward difference, the platform
position from them and its backward difference, w(k+1) ... w(k+10) with their velocities and
accelerations), W (3, 70) and b (3,) the least-squares solution over the 2007 steps of the
test trajectory. ``linear_policy.json`` beside this file holds them (written by ``main``).

The scenario ``linear_policy.toml`` names the factory ``linear_policy:controller`` (a module
beside the scenario file, ``controllers.plugins``), which returns the built-in policy
controller (``controllers.policy.PolicyController``) around ``LinearPolicy``; its row appears in
the comparison table beside GPC's::

    python examples/linear_policy.py                 # fit (about 5 s), write the weights, run the table
    sliding-star run examples/linear_policy.toml      # the table again, from the stored weights
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import gymnasium
import numpy as np

import sliding_star  # noqa: F401  (registers SlidingStar-v0)
from sliding_star.controllers.policy import PolicyController
from sliding_star.scenarios import api, report

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "linear_policy.toml"
WEIGHTS = HERE / "linear_policy.json"
#: Reference samples in the observation, the random residual's standard deviation [N], its seed.
WINDOW, EXPLORATION, SEED = 10, 5.0, 1


@dataclass(frozen=True)
class LinearPolicy:
    """u = W o + b: drive forces (nu,) [N] of an observation o (size,).

    Attributes
    ----------
    weights : ndarray, shape (nu, size)
        W [N per unit of each observation entry].
    offset : ndarray, shape (nu,)
        b [N].
    window : int
        Reference samples N of the observation it was fit on.
    """

    weights: np.ndarray
    offset: np.ndarray
    window: int

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return self.weights @ observation + self.offset

    def save(self, path: Path) -> None:
        """Write the weights as JSON (full precision)."""
        text = {"window": self.window, "weights": self.weights.tolist(), "offset": self.offset.tolist()}
        path.write_text(json.dumps(text) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: Path) -> "LinearPolicy":
        """Read weights written by ``save``."""
        raw = json.loads(path.read_text(encoding="utf-8"))
        return cls(np.array(raw["weights"], dtype=float), np.array(raw["offset"], dtype=float), int(raw["window"]))


def collect(exploration: float = EXPLORATION, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """Observations o(k) (K, size) and GPC's drive forces u(k) (K, nu) [N] along the test trajectory,
    GPC driving with a white residual of ``exploration`` N on top."""
    env = gymnasium.make("SlidingStar-v0", scenario=str(SCENARIO), residual_on="gpc-full", window=WINDOW)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=0)
    observations, forces, done = [], [], False
    while not done:
        observations.append(obs)
        obs, _, terminated, truncated, info = env.step(rng.normal(0.0, exploration, env.action_space.shape))
        forces.append(info["base_command"])  # what GPC asked for at this observation
        done = terminated or truncated
    env.close()
    return np.array(observations), np.array(forces)


def fit(observations: np.ndarray, forces: np.ndarray) -> LinearPolicy:
    """The least-squares (W, b) of forces ~ W o + b (columns scaled to 1 for the solve)."""
    a = np.hstack([observations, np.ones((observations.shape[0], 1))])
    scale = np.abs(a).max(axis=0)
    scale[scale == 0.0] = 1.0
    coef = np.linalg.lstsq(a / scale, forces, rcond=None)[0] / scale[:, None]
    return LinearPolicy(coef[:-1].T.copy(), coef[-1].copy(), WINDOW)


def controller(weights: str = "linear_policy.json") -> PolicyController:
    """The linear policy as a controller (the scenario file's ``linear_policy:controller``).

    Parameters
    ----------
    weights : str
        The weights file (JSON of ``LinearPolicy.save``), relative to this module's folder.
    """
    policy = LinearPolicy.load(HERE / weights)
    return PolicyController(policy, window=policy.window)


def main() -> str:
    """Fit the policy, write its weights, run the scenario; return the comparison table."""
    observations, forces = collect()
    policy = fit(observations, forces)
    residual = policy.weights @ observations.T + policy.offset[:, None] - forces.T
    print(f"fit on {len(forces)} steps: residual {np.sqrt(np.mean(residual ** 2)):.2f} N RMS")
    policy.save(WEIGHTS)
    result = api.run(SCENARIO)
    return report.table(result.metrics)


if __name__ == "__main__":
    print(main())
