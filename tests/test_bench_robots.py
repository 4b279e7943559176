"""``python -m benchmarks.bench_robots --mjcf FILE`` builds its scenario through the scenario loader
(no timing here: speed is measured by the benchmark itself). Needs the ``bench`` extra."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("threadpoolctl", reason="the bench extra: pip install -e '.[bench]'")

from benchmarks import bench_robots  # noqa: E402
from sliding_star.errors import SlidingStarError  # noqa: E402
from sliding_star.scenarios.schema import ScenarioError  # noqa: E402


def test_bench_robots_builds_a_users_mjcf_through_the_scenario_loader(tmp_path):
    """The scenario around the file is the loader's (``[plant] mjcf``): the shipped Sliding Star
    file loads, a file that is not the model of a robot is refused with a one-line error, so is
    a missing file."""
    scene = Path(__file__).resolve().parents[1] / "mjcf" / "scene.xml"
    scn = bench_robots.user_scenario(scene)
    assert scn.plant["mjcf"] == str(scene) and [c["name"] for c in scn.controllers] == ["gpc-incremental", "psd-ff"]
    bad = tmp_path / "robot.xml"
    bad.write_text("<mujoco><worldbody/></mujoco>")
    with pytest.raises(SlidingStarError):
        bench_robots.prepared({"mine": bench_robots.user_scenario(bad)})
    with pytest.raises(ScenarioError, match="not found"):
        bench_robots.prepared({"mine": bench_robots.user_scenario(tmp_path / "missing.xml")})
