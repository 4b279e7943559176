"""What a recording draws of a robot of the family, from its MuJoCo model and its joint coordinates.

Any model of the naming contract of :mod:`sliding_star.model.mjcf_model` (hinge and slide joints in a
tree, loops closed by equalities, platform joints ``platform_x``, ``platform_z`` and optionally
``platform_phi``, drives = the actuated joints) is drawn the same way:

- static: the guide of every prismatic drive (the line its body's origin sweeps over the joint
  range) and the base of every rotary drive (its joint axis at home);
- per control step, from the logged joint coordinates s = qpos (K, nq): every box geom on a moving
  body other than the platform (the carriages) and every capsule or cylinder geom there (arms and
  links) as its centre line, and, when the platform turns, its outline through its anchor sites.

The world poses of the bodies come from the forward kinematics of the tree, vectorised over the K
steps (the same recursion as MuJoCo's ``mj_kinematics``: body offset, then each joint of the body
in order, hinges about their anchor), so drawing a run costs a few array operations per body,
not one MuJoCo call per step. Positions in metres, in the model's world frame (plane x-z, z up).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sliding_star.errors import ModelError
from sliding_star.model.mjcf_model import OUTPUT_NAMES, PLATFORM_JOINT_NAMES

__all__ = ["RobotDrawing", "RobotFrames", "rotation_quaternions"]

_SLIDE, _HINGE = int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE)
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_LINKS = (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER))
#: World rotations that differ by less than this over a run count as constant (static quaternions).
_CONSTANT_ROTATION = 1e-12


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) (w, x, y, z)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (K, 3, 3) by ``angle`` (K,) [rad] about the unit ``axis`` (3,) (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    cross = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * cross + (1.0 - c) * (cross @ cross)


def rotation_quaternions(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) as (x, y, z, w), Rerun's order, of rotation matrices (..., 3, 3)."""
    rot = np.asarray(rot, dtype=float)
    flat = rot.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, m in enumerate(flat):
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, m.reshape(-1))
        out[i] = (q[1], q[2], q[3], q[0])
    return out.reshape(rot.shape[:-2] + (4,))


@dataclass(frozen=True)
class RobotFrames:
    """The animated parts of a robot over K steps [m].

    Attributes
    ----------
    box_centers : ndarray, shape (K, nb, 3)
        Centres of the box geoms (carriages).
    box_quaternions : ndarray, shape (K, nb, 4)
        Their world rotations as unit quaternions (x, y, z, w), Rerun's order.
    links : ndarray, shape (K, nl, 2, 3)
        End points of the centre lines of the capsule and cylinder geoms (arms, links).
    outline : ndarray, shape (K, na + 1, 3) or None
        The closed outline of a turning platform through its anchor sites (None if it does not turn).
    """

    box_centers: np.ndarray
    box_quaternions: np.ndarray
    links: np.ndarray
    outline: np.ndarray | None


class RobotDrawing:
    """The drawing of one robot model: what is static, what moves, and its forward kinematics.

    Parameters
    ----------
    model : mujoco.MjModel
        The plant's model (naming contract of :mod:`sliding_star.model.mjcf_model`).

    Raises
    ------
    ModelError
        If a joint is neither a hinge nor a slide, or the model has no platform joint.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        joints = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        bad = [n or f"#{j}" for j, n in enumerate(joints) if int(model.jnt_type[j]) not in (_SLIDE, _HINGE)]
        if bad:
            raise ModelError(f"cannot draw the model: joints {', '.join(bad)} are neither "
                             "hinges nor slides")
        present = [n for n in PLATFORM_JOINT_NAMES if n in joints]
        if not present:
            raise ModelError("cannot draw a model without platform joints (" + ", ".join(PLATFORM_JOINT_NAMES) + ")")
        self.model = model
        #: Name of the model (MuJoCo's ``<mujoco model=...>``).
        self.name = model.names[: model.names.index(b"\0")].decode() if model.names else "robot"
        #: Names and units of the platform coordinates y ("x", "z"[, "phi"]; "m", "m"[, "rad"]).
        self.output_names = tuple(OUTPUT_NAMES[n][0] for n in present)
        self.output_units = tuple(OUTPUT_NAMES[n][1] for n in present)
        drive_joints = self._drive_joints()
        #: Unit of each drive input, "N" (slide) or "N m" (hinge), and each drive position, "m" or "rad".
        self.drive_units = tuple("N m" if j >= 0 and int(model.jnt_type[j]) == _HINGE else "N" for j in drive_joints)
        self.drive_position_units = tuple("rad" if u == "N m" else "m" for u in self.drive_units)
        #: Largest drive input magnitude (nu,) [N or N m] (inf where unlimited).
        self.force_limit = np.array([max(abs(lo), abs(hi)) if model.actuator_ctrllimited[a] else np.inf
                                     for a, (lo, hi) in enumerate(model.actuator_ctrlrange)], dtype=float)
        self.platform_body = int(model.jnt_bodyid[joints.index(present[0])])
        self.turns = "platform_phi" in present
        moving = self._moving_bodies()
        drawn = [g for g in range(model.ngeom)
                 if moving[model.geom_bodyid[g]] and model.geom_bodyid[g] != self.platform_body]
        self._boxes = np.array([g for g in drawn if int(model.geom_type[g]) == _BOX], dtype=int)
        self._links = np.array([g for g in drawn if int(model.geom_type[g]) in _LINKS], dtype=int)
        #: Half sizes (nb, 3) of the box geoms [m].
        self.box_half_sizes = np.asarray(model.geom_size[self._boxes], dtype=float).reshape(-1, 3)
        self._anchors = self._outline_sites() if self.turns else np.zeros(0, dtype=int)
        self._parent = np.asarray(model.body_parentid, dtype=int)
        #: Whether every rotation of the tree is about the y axis (the plane x-z): the fast 2-D recursion.
        self.planar, self._body_angle, self._geom_angle = self._plane_angles()
        self._guides, self._bases = self._static(drive_joints)

    # ------------------------------------------------------------------------------ structure
    def _moving_bodies(self) -> np.ndarray:
        """Whether each body moves (has a joint on its path from the world)."""
        m = self.model
        moving = np.zeros(m.nbody, dtype=bool)
        for b in range(1, m.nbody):
            moving[b] = bool(m.body_jntnum[b]) or moving[m.body_parentid[b]]
        return moving

    def _plane_angles(self) -> tuple[bool, np.ndarray, np.ndarray]:
        """Whether the model is planar (every body frame and drawn box turned about y only, every
        hinge axis along y), and each body's and geom's turn about -y in its parent's frame [rad]."""
        m = self.model
        body_rot, geom_rot = _quat_matrix(m.body_quat), _quat_matrix(m.geom_quat)
        hinges = [j for j in range(m.njnt) if int(m.jnt_type[j]) == _HINGE]
        planar = (np.allclose(body_rot[:, 1, 1], 1.0, rtol=0, atol=1e-12)
                  and np.allclose(geom_rot[self._boxes, 1, 1], 1.0, rtol=0, atol=1e-12)
                  and all(abs(abs(m.jnt_axis[j][1]) - 1.0) <= 1e-12 for j in hinges))
        return (planar, np.arctan2(body_rot[:, 2, 0], body_rot[:, 0, 0]),
                np.arctan2(geom_rot[:, 2, 0], geom_rot[:, 0, 0]))

    def _outline_sites(self) -> np.ndarray:
        """Sites on the platform body away from its origin (the anchors), the first of the model first,
        the others by their angle about the origin counter-clockwise from it."""
        m = self.model
        sites = [s for s in range(m.nsite) if m.site_bodyid[s] == self.platform_body
                 and np.linalg.norm(m.site_pos[s]) > 1e-9]
        angles = [np.arctan2(m.site_pos[s][2], m.site_pos[s][0]) for s in sites]
        turn = [(a - angles[0]) % (2 * np.pi) for a in angles]
        return np.array([s for _, s in sorted(zip(turn, sites))], dtype=int)

    def _drive_joints(self) -> list[int]:
        """The joint each actuator drives: its target joint, or for a site transmission (a motor
        body pushed along a direction) the first joint of the site's body; -1 where there is none."""
        m = self.model
        out = []
        for a in range(m.nu):
            target, kind = int(m.actuator_trnid[a, 0]), int(m.actuator_trntype[a])
            if kind == int(mujoco.mjtTrn.mjTRN_JOINT):
                out.append(target)
            elif kind == int(mujoco.mjtTrn.mjTRN_SITE) and m.body_jntnum[m.site_bodyid[target]]:
                out.append(int(m.body_jntadr[m.site_bodyid[target]]))
            else:
                out.append(-1)
        return out

    def _static(self, drive_joints: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Guides (ng, 2, 3) of the limited prismatic drives and bases (nr, 3) of the rotary ones [m]."""
        m = self.model
        guides, bases = [], []
        for j in (j for j in drive_joints if j >= 0):
            adr, body = int(m.jnt_qposadr[j]), int(m.jnt_bodyid[j])
            if int(m.jnt_type[j]) == _SLIDE and m.jnt_limited[j]:
                qpos = np.repeat(m.qpos0[None, :], 2, axis=0)
                qpos[:, adr] = m.jnt_range[j]
                pos, _ = self.body_poses(qpos)
                guides.append(pos[:, body])
            elif int(m.jnt_type[j]) == _HINGE:
                pos, rot = self.body_poses(m.qpos0[None, :])
                bases.append(pos[0, body] + rot[0, body] @ m.jnt_pos[j])
        return np.asarray(guides, dtype=float).reshape(-1, 2, 3), np.asarray(bases, dtype=float).reshape(-1, 3)

    @property
    def guides(self) -> np.ndarray:
        """Line segments (ng, 2, 3) swept by the prismatic drives' bodies over their joint ranges [m]."""
        return self._guides

    @property
    def bases(self) -> np.ndarray:
        """Axis points (nr, 3) of the rotary drives at home [m]."""
        return self._bases

    # ----------------------------------------------------------------------------- kinematics
    def body_poses(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (K, nbody, 3) [m] and rotations (K, nbody, 3, 3) of every body at the
        joint coordinates ``qpos`` (K, nq), MuJoCo's recursion of ``mj_kinematics`` over the tree."""
        m = self.model
        qpos = np.asarray(qpos, dtype=float)
        if qpos.ndim != 2 or qpos.shape[1] != m.nq:
            raise ModelError(f"joint coordinates must have shape (K, {m.nq}), got {qpos.shape}")
        k = qpos.shape[0]
        pos = np.zeros((k, m.nbody, 3))
        rot = np.zeros((k, m.nbody, 3, 3))
        rot[:, 0] = np.eye(3)
        body_rot = _quat_matrix(m.body_quat)
        for b in range(1, m.nbody):
            parent = m.body_parentid[b]
            p = pos[:, parent] + rot[:, parent] @ m.body_pos[b]
            r = rot[:, parent] @ body_rot[b]
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                value = qpos[:, m.jnt_qposadr[j]] - m.qpos0[m.jnt_qposadr[j]]
                if int(m.jnt_type[j]) == _SLIDE:
                    p = p + (r @ m.jnt_axis[j]) * value[:, None]
                else:  # hinge about the axis through its anchor: the anchor stays where it is
                    anchor = p + r @ m.jnt_pos[j]
                    r = r @ _axis_rotation(m.jnt_axis[j], value)
                    p = anchor - r @ m.jnt_pos[j]
            pos[:, b], rot[:, b] = p, r
        return pos, rot

    def _planar_poses(self, qpos: np.ndarray) -> tuple[np.ndarray, ...]:
        """World positions x, y, z [m], angles [rad], their cosines and sines, each (nbody, K), of
        every body of a planar model: the rotation of body b is the turn by ``angle[b]`` about -y
        (counter-clockwise from +x towards +z). The recursion of :meth:`body_poses` in 2-D."""
        m, k = self.model, qpos.shape[0]
        x, y, z = np.zeros((m.nbody, k)), np.zeros((m.nbody, k)), np.zeros((m.nbody, k))
        psi = np.zeros((m.nbody, k))
        cos, sin = np.ones((m.nbody, k)), np.zeros((m.nbody, k))
        for b in range(1, m.nbody):
            a = self._parent[b]
            ox, oy, oz = m.body_pos[b]
            bx, bz = x[a] + cos[a] * ox - sin[a] * oz, z[a] + sin[a] * ox + cos[a] * oz
            by, angle = y[a] + oy, psi[a] + self._body_angle[b]
            turned = self._body_angle[b] != 0.0
            c, s = (np.cos(angle), np.sin(angle)) if turned else (cos[a], sin[a])
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                value = qpos[:, m.jnt_qposadr[j]] - m.qpos0[m.jnt_qposadr[j]]
                ax, ay, az = m.jnt_axis[j]
                if int(m.jnt_type[j]) == _SLIDE:
                    bx, by, bz = bx + (c * ax - s * az) * value, by + ay * value, bz + (s * ax + c * az) * value
                    continue
                px, pz = m.jnt_pos[j][0], m.jnt_pos[j][2]
                anchor_x, anchor_z = bx + c * px - s * pz, bz + s * px + c * pz
                angle = angle - ay * value  # axis -y turns counter-clockwise
                c, s = np.cos(angle), np.sin(angle)
                bx, bz = anchor_x - (c * px - s * pz), anchor_z - (s * px + c * pz)
            x[b], y[b], z[b], psi[b], cos[b], sin[b] = bx, by, bz, angle, c, s
        return x, y, z, psi, cos, sin

    def _link_ends(self) -> tuple[np.ndarray, np.ndarray]:
        """Bodies (2 nl,) and body-frame end points (2 nl, 3) of the link geoms' centre lines."""
        m, links = self.model, self._links
        axis = _quat_matrix(m.geom_quat[links])[:, :, 2] * m.geom_size[links, 1][:, None]  # half length along z
        ends = np.stack([m.geom_pos[links] - axis, m.geom_pos[links] + axis], axis=1).reshape(-1, 3)
        return np.repeat(m.geom_bodyid[links], 2), ends

    def _planar_frames(self, qpos: np.ndarray) -> RobotFrames:
        """:meth:`frames` of a planar model, with the 2-D recursion."""
        m, k = self.model, qpos.shape[0]
        x, y, z, psi, cos, sin = self._planar_poses(qpos)

        def place(bodies: np.ndarray, local: np.ndarray) -> np.ndarray:
            """World points (K, n, 3) of the body-frame points ``local`` (n, 3) of ``bodies`` (n,)."""
            c, s = cos[bodies], sin[bodies]
            lx, ly, lz = local[:, 0, None], local[:, 1, None], local[:, 2, None]
            out = np.empty((k, bodies.size, 3))
            out[..., 0] = (x[bodies] + c * lx - s * lz).T
            out[..., 1] = (y[bodies] + ly).T
            out[..., 2] = (z[bodies] + s * lx + c * lz).T
            return out

        boxes = self._boxes
        half = 0.5 * (psi[m.geom_bodyid[boxes]] + self._geom_angle[boxes, None]).T  # (K, nb)
        if half.size and np.ptp(half, axis=0).max() <= _CONSTANT_ROTATION:
            half = np.broadcast_to(half[:1], half.shape)  # the same turn at every step: one quaternion each
        # a turn by psi about -y is the quaternion (x, y, z, w) = (0, -sin(psi/2), 0, cos(psi/2))
        quat = np.stack([np.zeros_like(half), -np.sin(half), np.zeros_like(half), np.cos(half)], axis=-1)
        bodies, ends = self._link_ends()
        outline = None
        if self.turns:
            anchors = place(np.full(self._anchors.size, self.platform_body), m.site_pos[self._anchors])
            outline = np.concatenate([anchors, anchors[:, :1]], axis=1)
        return RobotFrames(place(m.geom_bodyid[boxes], m.geom_pos[boxes]), quat,
                           place(bodies, ends).reshape(k, -1, 2, 3), outline)

    def frames(self, qpos: np.ndarray) -> RobotFrames:
        """The animated parts at the joint coordinates ``qpos`` (K, nq) [m]."""
        m = self.model
        qpos = np.asarray(qpos, dtype=float)
        if qpos.ndim != 2 or qpos.shape[1] != m.nq:
            raise ModelError(f"joint coordinates must have shape (K, {m.nq}), got {qpos.shape}")
        if self.planar:
            return self._planar_frames(qpos)
        pos, rot = self.body_poses(qpos)
        k = pos.shape[0]

        def place(bodies: np.ndarray, local: np.ndarray) -> np.ndarray:
            return pos[:, bodies] + np.einsum("knij,nj->kni", rot[:, bodies], local)

        boxes = self._boxes
        quat = rotation_quaternions(rot[:, m.geom_bodyid[boxes]] @ _quat_matrix(m.geom_quat[boxes]))
        bodies, ends = self._link_ends()
        outline = None
        if self.turns:
            anchors = place(np.full(self._anchors.size, self.platform_body), m.site_pos[self._anchors])
            outline = np.concatenate([anchors, anchors[:, :1]], axis=1)
        return RobotFrames(place(m.geom_bodyid[boxes], m.geom_pos[boxes]), quat.reshape(k, -1, 4),
                           place(bodies, ends).reshape(k, -1, 2, 3), outline)

    @staticmethod
    def constant_rotations(frames: RobotFrames) -> bool:
        """Whether every box keeps its world rotation over the run (then its quaternions are static)."""
        q = frames.box_quaternions
        return bool(q.shape[0] == 0 or np.abs(q - q[:1]).max(initial=0.0) <= _CONSTANT_ROTATION)
