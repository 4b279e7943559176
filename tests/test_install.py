"""The project installs under one import name, beside a package that owns a top-level ``planners``.

PyPI has other packages named ``controllers``, ``planners`` and ``scenarios``. This project
installs its folders of those names as ``sliding_star.controllers`` and so on
(pyproject.toml's ``package-dir``), so that installing one of them beside it breaks neither.
The test builds a tiny package that owns ``planners``, installs it and this project (a normal,
non-editable install, without the C extensions: ``SLIDING_STAR_NO_EXTENSIONS=1``, which is also
what a machine without a C compiler gets) into one fresh folder, and runs both from there with
an interpreter that sees nothing else of this checkout. Nothing downloads: the build runs
without isolation and without an index, with the setuptools of the test environment.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

from sliding_star.controllers import export
from sliding_star.scenarios import api

ROOT = Path(__file__).resolve().parents[1]

FAKE_PYPROJECT = """\
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "someone-elses-planners"
version = "1.0"

[tool.setuptools]
packages = ["planners"]
"""

CHECK = textwrap.dedent("""\
    import json, sys
    from pathlib import Path
    planners = __import__("planners")  # the other package's top-level planners
    import sliding_star, sliding_star.planners, sliding_star.controllers, sliding_star.scenarios
    from sliding_star.controllers import compiled, export
    from sliding_star.scenarios import api
    result = api.run("paper_experiment", controllers=["psd+gravity"], duration=0.05)
    print(json.dumps({
        "planners_owner": planners.OWNER,
        "planners_file": planners.__file__,
        "ours": sliding_star.planners.__file__,
        "project": sliding_star.__file__,
        "mjcf": str(Path(sliding_star.mjcf.__file__).parent / "scene.xml"),
        "compiled": compiled.available(),
        "rms_mm": result.metrics["psd+gravity"]["rms_error_mm"],
        "kernel_headers": {name: export.template(name) for name in export.generator.KERNEL_HEADERS},
    }))
""")


def _pip(*args: str, env: dict[str, str]) -> None:
    proc = subprocess.run([sys.executable, "-m", "pip", *args], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


def test_installs_beside_a_top_level_planners(tmp_path):
    fake = tmp_path / "fake"
    (fake / "planners").mkdir(parents=True)
    (fake / "pyproject.toml").write_text(FAKE_PYPROJECT)
    (fake / "planners" / "__init__.py").write_text('"""Someone else\'s planners."""\nOWNER = "someone else"\n')
    site = tmp_path / "site"
    env = {**os.environ, "SLIDING_STAR_NO_EXTENSIONS": "1", "PIP_NO_INDEX": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    # A copy of the sources (the build writes its build/ folder beside them, not in the checkout).
    source_tree = tmp_path / "source"
    shutil.copytree(ROOT, source_tree, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "runs", "*.so", "__pycache__", "*.egg-info", ".pytest_cache", ".hypothesis"))
    for source in (fake, source_tree):
        _pip("install", "--quiet", "--no-deps", "--no-build-isolation", "--target", str(site), str(source), env=env)
    # A fresh interpreter (-S: no site-packages, no editable install of this checkout) that sees
    # the new folder first, then the test environment's dependencies (numpy, mujoco, ...).
    deps = sysconfig.get_paths()["purelib"]
    run_env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), deps])}
    proc = subprocess.run([sys.executable, "-S", "-c", CHECK], capture_output=True, text=True, env=run_env,
                          cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["planners_owner"] == "someone else"
    assert Path(got["planners_file"]).parent == site / "planners"
    assert Path(got["ours"]).parent == site / "sliding_star" / "planners"
    assert Path(got["project"]).parent == site / "sliding_star"
    assert Path(got["mjcf"]).is_file()
    assert got["compiled"] is False  # built without the extensions: the Python reference runs
    # The compiled kernels' plain-C headers are package data: export-c copies them from the install.
    for name, text in got["kernel_headers"].items():
        package, path = export.generator.KERNEL_HEADERS[name]
        source = ROOT / ("controllers" if package == "sliding_star.controllers" else "sliding_star/model") / path
        assert text == export.generator.exported_header(source.read_text(encoding="utf-8")), name
    # The same run here, on the compiled kernels: the reference gives the same tracking.
    here = api.run("paper_experiment", controllers=["psd+gravity"], duration=0.05)
    assert got["rms_mm"] == pytest.approx(here.metrics["psd+gravity"]["rms_error_mm"], rel=1e-9)
