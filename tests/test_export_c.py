"""``sliding-star export-c``: the exported C step builds with strict C99 flags and, in lockstep on
the inputs a Python run recorded, gives the Python controller's drive inputs to 1e-9 of the
largest input; what cannot be exported is refused by name (exit 2), nothing written.

Each case records 1000 steps (a Python closed loop on the MuJoCo plant, one to three seconds) and
builds once (``cc``, about half a second). The deviations measured: 0 (bit for bit) for the
unbounded GPCs and the PSD with feedforward on Sliding Star, 1.2e-13 for its bounded GPC (its QR
is plain C, not LAPACK's blocked dgeqrf); on star4 and rotary_platform, whose C model is computed
from the MJCF's tables (MuJoCo's kinematics bit for bit, its dynamics to rounding), 1e-13 to 1e-11;
on a user's own file (examples/own_robot/rr3.toml: its tool site, the output body the loader adds
with its weight compensated) 1.9e-11 (gpc-full), 7.5e-11 (gpc-incremental), 2.3e-11 (psd-ff) and
1.3e-10 for the bounded GPC that saturates its 30 N m drives.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from sliding_star.scenarios import cli, config, export_c

STEPS = 1000
#: The largest C-against-Python deviation accepted: |u_C - u_Python| over the largest |u_Python|.
TOLERANCE = 1e-9
needs_cc = pytest.mark.skipif(export_c.compiler() is None, reason="no C compiler (cc, gcc or clang) on PATH")

#: A star4 run that saturates the drives (150 N) with the bounds inside the optimisation.
STAR4_BOUNDED = """[scenario]
description = "star4: a fast figure-eight with a payload the model does not know, bounded GPC"
[plant]
robot = "star4"
payload = 2.0
[reference]
planner = "test_trajectory"
v_max = 1.2
a_max = 40.0
laps = 1
[[controllers]]
name = "gpc-full"
label = "gpc-bounded"
design = "drives"
bounds = true
"""

#: A user's own robot (examples/own_robot/rr3.xml, output site ``tool``): a fast figure-eight with a
#: 5 kg payload the model does not know, so that the bounded GPC meets the drives' 30 N m.
RR3 = Path(__file__).resolve().parents[1] / "examples" / "own_robot" / "rr3.xml"
RR3_BOUNDED = f"""[scenario]
description = "rr3: a fast figure-eight with a payload the model does not know, bounded GPC"
[plant]
mjcf = "{RR3}"
output_site = "tool"
outputs = ["x", "z"]
payload = 5.0
[reference]
planner = "test_trajectory"
v_max = 1.2
a_max = 40.0
laps = 1
[[controllers]]
name = "gpc-full"
label = "gpc-bounded"
design = "drives"
bounds = true
"""
#: Each case's drive limit [N or N m].
LIMITS = {"rotary_platform": 40.0, "rr3": 30.0, "rr3_bounded": 30.0}
#: The scenarios written for the tests (name -> text), beside the shipped ones and rr3.toml.
WRITTEN = {"star4_bounded": STAR4_BOUNDED, "rr3_bounded": RR3_BOUNDED}

CASES = [  # scenario, --controller, the inputs reach the drive limit (the bounded QP active)
    ("paper_experiment", "gpc-full", False),
    ("paper_experiment", "gpc-incremental", False),
    ("paper_experiment", "psd-ff", False),
    ("saturation", "gpc-bounded", True),
    ("star4", "gpc-incremental", False),
    ("star4_bounded", "gpc-bounded", True),
    ("rotary_platform", "gpc-full", False),
    ("rotary_platform", "psd-ff", False),
    ("rr3", "gpc-incremental", False),
    ("rr3", "gpc-full", False),
    ("rr3", "psd-ff", False),
    ("rr3_bounded", "gpc-bounded", True),
]


def _key(scenario: str, label: str) -> str:
    return f"{scenario}-{label}"


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, export_c.Exported]:
    root = tmp_path_factory.mktemp("export")
    for name, text in WRITTEN.items():
        (root / f"{name}.toml").write_text(text, encoding="utf-8")
    out = {}
    for scn, label, _ in CASES:
        source = root / f"{scn}.toml" if scn in WRITTEN else RR3.with_suffix(".toml") if scn == "rr3" else scn
        out[_key(scn, label)] = export_c.export(config.load(source), label, root / _key(scn, label), steps=STEPS)
    return out


@needs_cc
@pytest.mark.parametrize("scenario, label, saturates", CASES)
def test_c_step_matches_python_in_lockstep(exported, scenario, label, saturates):
    done = exported[_key(scenario, label)]
    assert done.status == "ok" and done.steps == STEPS
    result = export_c.check(done.folder)
    assert result.steps == STEPS
    assert result.deviation <= TOLERANCE, f"{label}: C against Python {result.deviation:.3g}"
    forces = np.loadtxt(done.folder / "expected.csv", delimiter=",", skiprows=1)[:, 1:]
    limit = LIMITS.get(scenario, 150.0)  # [N m] on the rotary drives, [N] on the prismatic ones
    assert (np.abs(forces).max() >= limit - 1e-6) == saturates  # the bounded cases run their QP


@pytest.mark.parametrize("scenario, label, saturates", CASES)
def test_exported_sources_are_standalone(exported, scenario, label, saturates):
    """No allocation in the step, libm and the C library's headers only, no Python, MuJoCo or NumPy."""
    folder = exported[_key(scenario, label)].folder
    allowed = {"math.h", "string.h", "stddef.h", "float.h"}
    for path in folder.glob("*.[ch]"):
        text = path.read_text(encoding="utf-8")
        system = set(re.findall(r"#include <([^>]+)>", text))
        if path.name == "lockstep.c":  # the harness reads a file and times the step
            assert system <= allowed | {"stdio.h", "stdlib.h", "time.h"}, path.name
            continue
        assert system <= allowed, (path.name, system)
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", text), path.name
        unguarded = re.sub(r'#if SSC_\w+\n#include "\w+\.h"\n#endif', "", text)  # the QP or generic model where used
        local = set(re.findall(r'#include "([^"]+)"', unguarded))  # the folder's own headers only
        assert local <= {p.name for p in folder.glob("*.h")}, (path.name, local)
    header = (folder / "ssc_params.h").read_text(encoding="utf-8")
    assert "#define SSC_TS 0.002" in header
    readme = (folder / "README.md").read_text(encoding="utf-8")
    for needle in ("ssc_init", "ssc_step", "ssc_reset", "w(k+1)", "-Werror -pedantic"):
        assert needle in readme, needle


def test_inputs_hold_what_the_controller_received(exported):
    """inputs.csv: k, t, the encoders and the window w(k+1) ... w(k+N) of each step, N = 20 for the GPC."""
    folder = exported["paper_experiment-gpc-full"].folder
    lines = (folder / "inputs.csv").read_text(encoding="utf-8").splitlines()
    head = lines[0].split(",")
    assert head[:5] == ["k", "t", "q1", "q2", "q3"] and head[-1] == "w20_z" and len(head) == 5 + 40
    assert len(lines) == STEPS + 1
    rows = np.array([line.split(",") for line in lines[1:]], dtype=float)
    assert np.array_equal(rows[:, 0], np.arange(STEPS))
    assert np.allclose(rows[:, 1], np.arange(STEPS) * 0.002, rtol=0, atol=1e-12)
    psd = (exported["paper_experiment-psd-ff"].folder / "inputs.csv").read_text(encoding="utf-8").splitlines()[0]
    assert psd.split(",") == ["k", "t", "q1", "q2", "q3", "w1_x", "w1_z", "wd1_x", "wd1_z", "wdd1_x", "wdd1_z"]
    rotary = (exported["rotary_platform-psd-ff"].folder / "inputs.csv").read_text(encoding="utf-8").splitlines()[0]
    assert rotary.split(",")[:9] == ["k", "t", "q1", "q2", "q3", "q4", "w1_x", "w1_z", "w1_phi"]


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


@pytest.mark.parametrize("options, message", [
    ('velocity = "observer"', "velocity = 'observer' is not in the C export"),
    ("fault_aware = true", "fault_aware is not in the C export"),
    ("increment_limit = 5.0\ndesign = \"drives\"", "increment_limit is not in the C export"),
])
def test_unsupported_options_are_refused(tmp_path, capsys, options, message):
    scenario = tmp_path / "options.toml"
    scenario.write_text(f'[plant]\nrobot = "star4"\n[reference]\nplanner = "test_trajectory"\n[[controllers]]\n'
                        f'name = "gpc-full"\n{options}\n', encoding="utf-8")
    code, _, err = run_cli(["export-c", str(scenario), "--controller", "gpc-full", "--out", str(tmp_path / "o")],
                           capsys)
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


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


@needs_cc
def test_a_users_file_exports_from_the_command_line_and_checks(tmp_path, capsys):
    """``sliding-star export-c examples/own_robot/rr3.toml --controller psd-ff --check``: exit 0,
    the C model of the file's tables built from the file's own scenario, within 1e-9 of Python."""
    out = tmp_path / "rr3-psd-ff"
    code, stdout, _ = run_cli(["export-c", str(RR3.with_suffix(".toml")), "--controller", "psd-ff", "--out", str(out),
                               "--check", "--format", "json", "--quiet"], capsys)
    summary = json.loads(stdout)
    assert code == 0 and summary["status"] == "ok" and summary["steps"] == STEPS  # its 25 mm move held to 1000
    assert summary["deviation"] <= TOLERANCE and "ssc_gmodel.c" in summary["files"]
    tables = (out / "ssc_params.c").read_text(encoding="utf-8")
    assert "ssc_body_weight" in tables  # its output body's weight compensated (gravcomp 1)


def test_what_a_users_file_has_beyond_the_c_model_is_refused_by_name(tmp_path, capsys):
    """rr3 with damping in its joints (a passive force the C model does not compute): exit 2, one
    line naming the robot and the feature, nothing written."""
    text = RR3.read_text(encoding="utf-8").replace('<joint axis="0 -1 0"/>', '<joint axis="0 -1 0" damping="0.01"/>')
    assert "damping" in text
    (tmp_path / "rr3.xml").write_text(text, encoding="utf-8")
    scenario = tmp_path / "rr3.toml"
    scenario.write_text(RR3.with_suffix(".toml").read_text(encoding="utf-8"), encoding="utf-8")
    out = tmp_path / "x"
    code, stdout, err = run_cli(["export-c", str(scenario), "--controller", "gpc-full", "--out", str(out)], capsys)
    assert code == 2 and stdout == "" and err.count("\n") == 1
    assert "robot 'rr3': dof_damping is not in the C export of a generic model" in err
    assert not out.exists()
