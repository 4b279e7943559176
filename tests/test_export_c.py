"""``sliding-star export-c``: the exported C step builds with strict C99 flags and, in lockstep on
the inputs a Python run recorded, gives the Python controller's drive forces to 1e-9 of the
largest force; what cannot be exported is refused by name (exit 2), nothing written.

Each case records 1000 steps (a Python closed loop on the MuJoCo plant, about a second) and
builds once (``cc``, about half a second); the deviations measured are 0 (bit for bit) for the
unbounded GPCs and the PSD with feedforward, about 1e-13 for the bounded GPC (its QR is plain C,
not LAPACK's blocked dgeqrf).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from sliding_star.scenarios import cli, config, export_c

STEPS = 1000
#: The largest C-against-Python deviation accepted: |u_C - u_Python| over the largest |u_Python|.
TOLERANCE = 1e-9
needs_cc = pytest.mark.skipif(export_c.compiler() is None, reason="no C compiler (cc, gcc or clang) on PATH")

CASES = [  # scenario, --controller, the forces reach the drive limit (the bounded QP active)
    ("paper_experiment", "gpc-full", False),
    ("paper_experiment", "gpc-incremental", False),
    ("paper_experiment", "psd-ff", False),
    ("saturation", "gpc-bounded", True),
]


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, export_c.Exported]:
    root = tmp_path_factory.mktemp("export")
    return {label: export_c.export(config.load(scn), label, root / label, steps=STEPS) for scn, label, _ in CASES}


@needs_cc
@pytest.mark.parametrize("scenario, label, saturates", CASES)
def test_c_step_matches_python_in_lockstep(exported, scenario, label, saturates):
    done = exported[label]
    assert done.status == "ok" and done.steps == STEPS
    result = export_c.check(done.folder)
    assert result.steps == STEPS
    assert result.deviation <= TOLERANCE, f"{label}: C against Python {result.deviation:.3g}"
    forces = np.loadtxt(done.folder / "expected.csv", delimiter=",", skiprows=1)[:, 1:]
    assert (np.abs(forces).max() >= 150.0 - 1e-6) == saturates  # the bounded case runs its QP


@pytest.mark.parametrize("scenario, label, saturates", CASES[:2] + CASES[3:])
def test_exported_sources_are_standalone(exported, scenario, label, saturates):
    """No allocation in the step, libm and the C library's headers only, no Python, MuJoCo or NumPy."""
    folder = exported[label].folder
    allowed = {"math.h", "string.h", "stddef.h", "float.h"}
    for path in folder.glob("*.[ch]"):
        text = path.read_text(encoding="utf-8")
        system = set(re.findall(r"#include <([^>]+)>", text))
        if path.name == "lockstep.c":  # the harness reads a file and times the step
            assert system <= allowed | {"stdio.h", "stdlib.h", "time.h"}, path.name
            continue
        assert system <= allowed, (path.name, system)
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", text), path.name
        assert not re.search(r"Python\.h|numpy|mujoco", text, re.IGNORECASE), path.name
    header = (folder / "ssc_params.h").read_text(encoding="utf-8")
    assert "#define SSC_TS 0.002" in header
    readme = (folder / "README.md").read_text(encoding="utf-8")
    for needle in ("ssc_init", "ssc_step", "ssc_reset", "w(k+1)", "-Werror -pedantic"):
        assert needle in readme, needle


def test_inputs_hold_what_the_controller_received(exported):
    """inputs.csv: k, t, the encoders and the window w(k+1) ... w(k+N) of each step, N = 20 for the GPC."""
    folder = exported["gpc-full"].folder
    lines = (folder / "inputs.csv").read_text(encoding="utf-8").splitlines()
    head = lines[0].split(",")
    assert head[:5] == ["k", "t", "q1", "q2", "q3"] and head[-1] == "w20_z" and len(head) == 5 + 40
    assert len(lines) == STEPS + 1
    rows = np.array([line.split(",") for line in lines[1:]], dtype=float)
    assert np.array_equal(rows[:, 0], np.arange(STEPS))
    assert np.allclose(rows[:, 1], np.arange(STEPS) * 0.002, rtol=0, atol=1e-12)
    psd = (exported["psd-ff"].folder / "inputs.csv").read_text(encoding="utf-8").splitlines()[0].split(",")
    assert psd == ["k", "t", "q1", "q2", "q3", "w1_x", "w1_z", "wd1_x", "wd1_z", "wdd1_x", "wdd1_z"]


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("controller, why", [
    ("psd+gravity", "a composition"),
    ("gpc-corridor", "a built-in without a C template"),
    ("no-such-controller", "a plug-in or an unknown name"),
    ("user_controller:make_task_pd", "a plug-in"),
])
def test_what_cannot_be_exported_is_refused_by_name(tmp_path, capsys, controller, why):
    out = tmp_path / "x"
    code, stdout, err = run_cli(["export-c", "paper_experiment", "--controller", controller, "--out", str(out)], capsys)
    assert code == 2 and stdout == ""
    assert err.count("\n") == 1 and f"controller {controller!r} cannot be exported as C ({why})" in err
    assert not out.exists()


def test_other_robots_and_unsupported_options_are_refused(tmp_path, capsys):
    code, _, err = run_cli(["export-c", "star4", "--controller", "gpc-full", "--out", str(tmp_path / "s")], capsys)
    assert code == 2 and "covers Sliding Star only, not 'star4'" in err and err.count("\n") == 1
    scenario = tmp_path / "observer.toml"
    scenario.write_text('[reference]\nplanner = "test_trajectory"\n[[controllers]]\nname = "gpc-full"\n'
                        'velocity = "observer"\n', encoding="utf-8")
    code, _, err = run_cli(["export-c", str(scenario), "--controller", "gpc-full", "--out", str(tmp_path / "o")],
                           capsys)
    assert code == 2 and "velocity = 'observer' is not in the C export" in err
    assert not (tmp_path / "s").exists() and not (tmp_path / "o").exists()


def test_an_existing_folder_is_refused_unless_force(tmp_path, capsys):
    out = tmp_path / "e"
    out.mkdir()
    (out / "keep.txt").write_text("x", encoding="utf-8")
    args = ["export-c", "paper_experiment", "--controller", "psd-ff", "--steps", "5", "--out", str(out)]
    code, _, err = run_cli(args, capsys)
    assert code == 2 and "exists and is not empty" in err and (out / "keep.txt").exists()
    code, stdout, _ = run_cli(args + ["--force", "--format", "json", "--quiet"], capsys)
    assert code == 0 and not (out / "keep.txt").exists()
    assert '"steps": 5' in stdout and (out / "inputs.csv").read_text(encoding="utf-8").count("\n") == 6
    assert sorted(p.name for p in Path(out).iterdir())[:2] == ["README.md", "expected.csv"]
