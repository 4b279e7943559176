"""The constants of a robot's generic model for its C (``c/ssc_gmodel.c``), read from the compiled MJCF.

What ``sliding_star.model.mjcf_model.GenericModel`` computes with MuJoCo, the C computes from
these tables alone: the kinematic tree (each body's parent, position and orientation in it, its
hinge and slide joints with their axes, anchors and reference positions qpos0), the body masses,
com positions and principal inertias, the joint armature, gravity, the ``<connect>`` loop
closures between sites (the sites' bodies and positions; the residual rows the model keeps), the
platform and drive coordinates and the drives' gears and limits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from sliding_star.errors import ParameterError
from sliding_star.model.mjcf_model import GenericModel

__all__ = ["ModelTables", "generic_tables"]


@dataclass
class ModelTables:
    """The C constants of one nominal model: ``#define``s, ``const double`` and ``const int`` arrays."""

    macros: dict = field(default_factory=dict)
    doubles: dict = field(default_factory=dict)
    ints: dict = field(default_factory=dict)


def _refuse(model: GenericModel, why: str) -> None:
    raise ParameterError(f"robot {model.name!r}: {why} is not in the C export of a generic model")


def _check(model: GenericModel) -> mujoco.MjModel:
    """The MJCF features the C model implements; anything else refused by name."""
    m = model.model
    hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
    if any(int(t) not in (hinge, slide) for t in m.jnt_type) or m.nq != m.nv:
        _refuse(model, "a joint other than hinge or slide")
    if not (np.array_equal(m.jnt_qposadr, np.arange(m.njnt)) and np.array_equal(m.jnt_dofadr, np.arange(m.njnt))):
        _refuse(model, "a joint order other than the coordinates'")
    connect, site = int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtObj.mjOBJ_SITE)
    if any(int(t) != connect for t in m.eq_type) or any(int(t) != site for t in m.eq_objtype) \
            or not np.all(m.eq_active0):
        _refuse(model, "a loop closure other than an active <connect> between sites")
    passive = ("dof_damping", "jnt_stiffness", "dof_frictionloss")
    for name in passive:
        if np.any(getattr(m, name)):
            _refuse(model, name)
    if np.any(m.body_gravcomp) and np.any(getattr(m, "jnt_actgravcomp", 0)):
        _refuse(model, "gravity compensation through actuators (jnt_actgravcomp)")
    if m.opt.viscosity or m.opt.density or m.ntendon or np.any(m.actuator_trntype != 0):
        _refuse(model, "a tendon, a fluid or a transmission other than a joint's")
    if model.n_constraints != m.nv - model.n_outputs:
        _refuse(model, "a loop-closure system that is not square in the non-platform coordinates")
    return m


def _chains(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per body the dofs from the root to it (ancestors' joints first), and per dof its body and
    its place in that body's chain."""
    nv, nb = m.nv, m.nbody
    chain = np.zeros((nb, nv), dtype=int)
    length = np.zeros(nb, dtype=int)
    for b in range(1, nb):
        path, c = [], b
        while c != 0:
            path.append(c)
            c = int(m.body_parentid[c])
        dofs = [j for body in reversed(path) for j in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body])]
        chain[b, :len(dofs)] = dofs
        length[b] = len(dofs)
    dof_body = np.array(m.jnt_bodyid, dtype=int)
    dof_pos = np.array([list(chain[dof_body[j], :length[dof_body[j]]]).index(j) for j in range(nv)], dtype=int)
    return chain, length, dof_body, dof_pos


def generic_tables(model: GenericModel, start: np.ndarray | None = None) -> ModelTables:
    """The C tables of a generic model (refusing what the C model does not implement); ``start``: the
    platform position a run starts at (default home), where the loop closures' warm starts begin."""
    m = _check(model)
    chain, length, dof_body, dof_pos = _chains(m)
    sites = np.array([[int(m.eq_obj1id[e]), int(m.eq_obj2id[e])] for e in range(m.neq)], dtype=int).ravel()
    rows = np.asarray(model._rows, dtype=int)  # the kept residual rows (3 per connect, planar zero rows dropped)
    other = np.setdiff1d(np.arange(m.nv), model.platform_index)
    free = np.setdiff1d(np.arange(m.nv), model.drive_index)
    t = ModelTables()
    t.macros = {"SSC_NV": m.nv, "SSC_NB": m.nbody, "SSC_NC": int(rows.size), "SSC_NSITE": int(sites.size)}
    t.ints = {"ssc_body_parent": m.body_parentid, "ssc_body_jntadr": np.maximum(m.body_jntadr, 0),
              "ssc_body_jntnum": m.body_jntnum, "ssc_jnt_hinge": (m.jnt_type == int(mujoco.mjtJoint.mjJNT_HINGE)),
              "ssc_chain": chain.ravel(), "ssc_chain_len": length, "ssc_dof_body": dof_body, "ssc_dof_pos": dof_pos,
              "ssc_site_body": m.site_bodyid[sites], "ssc_row_eq": rows // 3, "ssc_row_axis": rows % 3,
              "ssc_platform": model.platform_index, "ssc_drive": model.drive_index, "ssc_other": other,
              "ssc_free": free}
    t.doubles = {"ssc_body_pos": m.body_pos.ravel(), "ssc_body_quat": m.body_quat.ravel(),
                 "ssc_body_ipos": m.body_ipos.ravel(), "ssc_body_iquat": m.body_iquat.ravel(),
                 "ssc_body_mass": m.body_mass, "ssc_body_inertia": m.body_inertia.ravel(),
                 "ssc_body_weight": m.body_mass * (1.0 - m.body_gravcomp),  # gravcomp's share taken off its weight
                 "ssc_jnt_axis": m.jnt_axis.ravel(), "ssc_jnt_pos": m.jnt_pos.ravel(), "ssc_qpos0": m.qpos0,
                 "ssc_armature": m.dof_armature, "ssc_gravity": m.opt.gravity, "ssc_site_pos": m.site_pos[sites].ravel(),
                 "ssc_gear": m.actuator_gear[:, 0], "ssc_force_limit": model.force_limit,
                 "ssc_start": np.zeros(model.n_outputs) if start is None else np.asarray(start, dtype=float)}
    return t
