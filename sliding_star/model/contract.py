"""What the testbed asks of a closed-loop MJCF file, checked point by point with what to change.

``inspect_file`` reads a user's file (``sliding_star.builders.user_mjcf.build``) and finds its
contract: the drives (actuators on hinge or slide joints, a symmetric ``ctrlrange`` each), the
outputs (platform joints or a site's coordinates), the loop closures (``connect``, ``weld``,
``joint`` equalities) and their residual at home, the degrees of freedom from MuJoCo's
constraint Jacobian (nv - rank Phi_s at home, eq. (1)) and the degree of redundancy. Every point
that fails is a ``Problem`` naming the element and what to change in the file; ``require`` turns
them into one ``ModelError`` line (what a scenario is refused with), ``sliding-star robots check``
prints them all.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from sliding_star.builders import mjcf_files, user_mjcf
from sliding_star.errors import ModelError, SlidingStarError
from sliding_star.model.mjcf_model import MIN_CONDITIONING, GenericModel

__all__ = ["HOME_TOLERANCE", "RANK_TOLERANCE", "Contract", "Drive", "Problem", "inspect_file", "inspect_model"]

#: Largest loop residual at home [m for a gap, rad for a turn] of a usable file.
HOME_TOLERANCE = 1e-4
#: Singular values of Phi_s below this count as zero in its rank (scaled by the largest).
RANK_TOLERANCE = 1e-9

_SIMPLE = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))
_JOINT_KIND = {int(mujoco.mjtJoint.mjJNT_FREE): "free", int(mujoco.mjtJoint.mjJNT_BALL): "ball",
               int(mujoco.mjtJoint.mjJNT_SLIDE): "slide", int(mujoco.mjtJoint.mjJNT_HINGE): "hinge"}


@dataclass(frozen=True)
class Problem:
    """One failed point of the contract: the element, what is wrong and what to change."""

    element: str
    what: str
    fix: str

    def line(self) -> str:
        return f"{self.element}: {self.what}" + (f" - {self.fix}" if self.fix else "")


@dataclass(frozen=True)
class Drive:
    """One drive: the actuator, its joint, ``"prismatic"`` or ``"rotary"``, its limit [N or N m]."""

    actuator: str
    joint: str
    kind: str
    limit: float


@dataclass
class Contract:
    """The contract found in a file (module docstring).

    Attributes
    ----------
    source : str
    drives : list of Drive
    outputs, output_units : tuple of str
        The outputs y and their units, in order.
    output_from : str
        ``"platform joints"`` or ``"site 'NAME'"``.
    loops : list of mjcf_files.EqualityResidual
        Every loop closure of the file with its residual at home.
    home_from : str
        ``"keyframe 'home'"`` or ``"qpos0"``.
    nq, nv, dof : int
        Joint coordinates of the file, its velocities and its degrees of freedom nv - rank Phi_s.
    problems : list of Problem
    models : user_mjcf.FileModels or None
        The file compiled with its outputs (None if MuJoCo could not load it).
    """

    source: str
    drives: list[Drive] = field(default_factory=list)
    outputs: tuple[str, ...] = ()
    output_units: tuple[str, ...] = ()
    output_from: str = ""
    loops: list[mjcf_files.EqualityResidual] = field(default_factory=list)
    home_from: str = "qpos0"
    nq: int = 0
    nv: int = 0
    dof: int = 0
    problems: list[Problem] = field(default_factory=list)
    models: user_mjcf.FileModels | None = None
    #: Whether the loops and the DOF were measured (they are once the joints, loops and drives are right).
    measured: bool = False

    @property
    def usable(self) -> bool:
        return not self.problems

    @property
    def redundancy(self) -> int:
        """Drives beyond the degrees of freedom (nu - dof)."""
        return len(self.drives) - self.dof

    @property
    def home_residual(self) -> float:
        """The largest loop residual at home [m or rad]."""
        return max((r.worst for r in self.loops), default=0.0)

    def require(self) -> None:
        """Raise ``ModelError`` naming the file and every problem in one line, if there is one."""
        if self.problems:
            raise ModelError(f"{self.source}: " + "; ".join(p.line() for p in self.problems))

    def as_dict(self) -> dict:
        """JSON-ready: everything but the compiled models."""
        return {"file": self.source, "usable": self.usable, "nq": self.nq, "nv": self.nv,
                "dof": self.dof if self.measured else None,
                "drives": [{**d.__dict__, "limit": d.limit if np.isfinite(d.limit) else None} for d in self.drives], "redundancy": self.redundancy,
                "outputs": list(self.outputs), "output_units": list(self.output_units), "output_from": self.output_from,
                "home_from": self.home_from, "home_residual": self.home_residual, "home_tolerance": HOME_TOLERANCE,
                "loops": [{"name": r.name, "kind": r.kind, "distance": r.distance, "angle": r.angle} for r in self.loops],
                "problems": [{"element": p.element, "what": p.what, "fix": p.fix} for p in self.problems]}


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, obj, i) or f"#{i}"


def _in_loop(model: mujoco.MjModel, body: int) -> bool:
    """Whether a body lies on the path from the world to a body an equality holds."""
    ends = set()
    for e in range(model.neq):
        for obj in (model.eq_obj1id[e], model.eq_obj2id[e]):
            kind = int(model.eq_objtype[e])
            if kind == int(mujoco.mjtObj.mjOBJ_SITE):
                ends.add(int(model.site_bodyid[obj]))
            elif kind == int(mujoco.mjtObj.mjOBJ_BODY):
                ends.add(int(obj))
    for b in ends:
        while b > 0:
            if b == body:
                return True
            b = int(model.body_parentid[b])
    return False


def _joint_problems(model: mujoco.MjModel) -> list[Problem]:
    out = []
    for j in range(model.njnt):
        kind = int(model.jnt_type[j])
        if kind in _SIMPLE:
            continue
        where = "inside a loop" if _in_loop(model, int(model.jnt_bodyid[j])) else "outside the loops"
        out.append(Problem(f"joint '{_name(model, mujoco.mjtObj.mjOBJ_JOINT, j)}'",
                           f"a {_JOINT_KIND.get(kind, 'other')} joint {where}",
                           "use hinges and slides only (a ball joint is three hinges about x, y and z; close a "
                           "loop with a connect equality instead of a free body)"))
    return out


def _equality_problems(model: mujoco.MjModel) -> list[Problem]:
    active = [e for e in range(model.neq) if model.eq_active0[e]]
    if not active:
        return [Problem("<equality>", "no active equality: the mechanism has no closed loop",
                        "cut each loop at a joint and close it with a connect (a point), weld or joint equality")]
    out = []
    for e in active:
        kind = mjcf_files.EQUALITY_KINDS.get(int(model.eq_type[e]), "other")
        if kind not in ("connect", "weld", "joint"):
            out.append(Problem(f"equality '{_name(model, mujoco.mjtObj.mjOBJ_EQUALITY, e)}'",
                               f"a {kind} equality is not a loop closure",
                               "close loops with connect, weld or joint equalities only"))
    return out


def _drives(model: mujoco.MjModel) -> tuple[list[Drive], list[Problem]]:
    drives, out = [], []
    if model.nu == 0:
        out.append(Problem("<actuator>", "no actuator: the mechanism has no drive",
                           "add a motor per drive on its joint (<motor joint=\"...\" ctrlrange=\"-F F\"/>)"))
    for a in range(model.nu):
        name = f"actuator '{_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)}'"
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            out.append(Problem(name, "does not act on a joint", "give it joint=\"...\", the joint it drives"))
            continue
        j = int(model.actuator_trnid[a, 0])
        kind = "rotary" if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) else "prismatic"
        unit = "N m" if kind == "rotary" else "N"
        lo, hi = (float(v) for v in model.actuator_ctrlrange[a])
        if not model.actuator_ctrllimited[a] or not lo < 0.0 < hi:
            given = f"ctrlrange {lo:g} {hi:g}" if model.actuator_ctrllimited[a] or lo or hi else \
                "ctrlrange 0 0 (or none)"
            out.append(Problem(name, f"{given} leaves it no force in both directions",
                               f"give ctrlrange=\"-F F\" with F its largest {'torque' if unit == 'N m' else 'force'} "
                               f"[{unit}]"))
        elif lo != -hi:
            out.append(Problem(name, f"ctrlrange {lo:g} {hi:g} is not symmetric (the plant and the controllers "
                               "take one limit per drive)", f"give ctrlrange=\"-F F\" [{unit}]"))
        gear = float(model.actuator_gear[a, 0])
        drives.append(Drive(_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a), _name(model, mujoco.mjtObj.mjOBJ_JOINT, j),
                            kind, max(abs(lo), abs(hi)) * abs(gear) if model.actuator_ctrllimited[a] else float("inf")))
    return drives, out


def degrees_of_freedom(model: mujoco.MjModel, qpos: np.ndarray) -> int:
    """nv - rank Phi_s at ``qpos`` (MuJoCo's equality rows of efc_J)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_fwdPosition(model, data)
    phi = np.asarray(data.efc_J).reshape(-1, model.nv)[: data.ne]
    if phi.size == 0:
        return int(model.nv)
    sv = np.linalg.svd(phi, compute_uv=False)
    return int(model.nv - np.sum(sv > RANK_TOLERANCE * max(sv[0], 1.0)))


def _home_problems(loops: list[mjcf_files.EqualityResidual], home_from: str) -> list[Problem]:
    out = []
    for r in loops:
        if r.worst <= HOME_TOLERANCE:
            continue
        gap = f"open by {r.distance * 1e3:.3g} mm" if r.distance > HOME_TOLERANCE else f"turned by {r.angle:.3g} rad"
        out.append(Problem(f"equality '{r.name}'", f"the loop is {gap} at home ({home_from})",
                           f"move its {'sites' if r.kind == 'connect' else 'bodies'} or the joints' ref (or the "
                           f"keyframe 'home') so that it closes there, within {HOME_TOLERANCE * 1e3:g} mm"))
    return out


def _output_problems(c: Contract, models: user_mjcf.FileModels) -> list[Problem]:
    """Outputs as many as the degrees of freedom, and determining the pose at home."""
    if len(c.outputs) != c.dof:
        return [Problem(f"outputs {list(c.outputs)}", f"{len(c.outputs)} output(s), but the mechanism has {c.dof} "
                        "degree(s) of freedom", f"name {c.dof} outputs (coordinates of the platform or of output_site)")]
    try:
        g = GenericModel(models.model, c.source, outputs=models.outputs, home=models.home)
        y0 = models.home[g.platform_index]
        conditioning = g.conditioning(y0)
    except SlidingStarError as exc:
        return [Problem(f"outputs {list(c.outputs)}", f"do not determine the mechanism's pose at home ({exc})",
                        "choose outputs (or an output site) that the drives move independently")]
    if conditioning < MIN_CONDITIONING:
        return [Problem("home", f"the drives are near a singularity there (conditioning {conditioning:.3g} < "
                        f"{MIN_CONDITIONING})", "give a home pose (keyframe 'home') away from singular poses")]
    return []


def inspect_model(models: user_mjcf.FileModels, raw: mujoco.MjModel, raw_home: np.ndarray, source: str,
                  output_site: str | None, home_from: str) -> Contract:
    """The contract of a compiled file (``raw`` as the file gives it, ``models`` with its outputs)."""
    c = Contract(source=source, models=models, nq=int(raw.nq), nv=int(raw.nv), home_from=home_from,
                 outputs=models.outputs, output_units=tuple(user_mjcf.OUTPUT_UNITS[n] for n in models.outputs),
                 output_from=f"site '{output_site}'" if output_site else "platform joints")
    c.problems += _joint_problems(raw) + _equality_problems(raw)
    c.drives, drive_problems = _drives(raw)
    c.problems += drive_problems
    if c.problems:  # the rest needs a model of hinges, slides and loop closures
        return c
    c.loops = mjcf_files.equality_residuals(raw, raw_home)
    c.dof, c.measured = degrees_of_freedom(raw, raw_home), True
    if len(c.drives) < c.dof:
        c.problems.append(Problem("<actuator>", f"{len(c.drives)} drive(s) for {c.dof} degrees of freedom",
                                  f"add {c.dof - len(c.drives)} drive(s): at least one per degree of freedom"))
    c.problems += _home_problems(c.loops, home_from)
    if not c.problems:
        c.problems += _output_problems(c, models)
    return c


def inspect_file(path: str | Path, output_site: str | None = None, outputs: object = None) -> Contract:
    """The contract of a user's MJCF file (module docstring); a file MuJoCo cannot load, a bad
    home keyframe or bad outputs are its one problem."""
    source = str(path)
    try:
        raw = mjcf_files.compile_spec(mjcf_files.read_spec(path), source)
        structure = _joint_problems(raw) + _equality_problems(raw)
        if structure:  # the file's joints and loops first: the rest follows from them
            return Contract(source=source, nq=int(raw.nq), nv=int(raw.nv), problems=structure)
        raw, raw_home, home_from = mjcf_files.compile_with_home(mjcf_files.read_spec(path), source)
        models = user_mjcf.build(path, output_site, outputs)
    except ModelError as exc:
        text = str(exc).removeprefix(f"{source}: ")
        element, _, what = text.partition(": ")
        return Contract(source=source, problems=[Problem(element, what, "") if what else Problem("file", text, "")])
    return inspect_model(models, raw, raw_home, source, output_site, home_from)
