"""The robot: names and indices in the MJCF, and physical parameters read from the compiled MjModel.

The MJCF (`assets/twowheel.xml`) is the one source of truth: the analytic model, the LQR and the
environments all take their numbers from here, so they cannot drift apart.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

MJCF_PATH = Path(__file__).parent / "assets" / "twowheel.xml"

WHEEL_JOINTS = ("wheel_L", "wheel_R")
LEG_JOINTS = ("leg_L", "leg_R")
WHEEL_ACTUATORS = ("wheel_L", "wheel_R")
LEG_ACTUATORS = ("leg_L", "leg_R")
UPPER_BODIES = ("base", "leg_L", "leg_R")  # rigid above the wheel axles while the legs are held
CONTROL_DT = 0.02  # s, the controller's period (50 Hz), a property of the robot's electronics


@functools.cache
def load_model(path: str | Path = MJCF_PATH) -> mujoco.MjModel:
    """Compiled MjModel of the robot (cached; copy it before changing fields)."""
    return mujoco.MjModel.from_xml_path(str(path))


@dataclasses.dataclass(frozen=True)
class Layout:
    """Addresses of the robot's joints and actuators in qpos, qvel and ctrl."""

    wheel_qpos: np.ndarray  # [2] L, R
    wheel_qvel: np.ndarray  # [2]
    leg_qpos: np.ndarray  # [2]
    leg_qvel: np.ndarray  # [2]
    wheel_act: np.ndarray  # [2]
    leg_act: np.ndarray  # [2]
    base_body: int
    wheel_bodies: np.ndarray  # [2]

    @classmethod
    def of(cls, model: mujoco.MjModel) -> Layout:
        def jnt(names, table):
            return np.array([table[model.joint(n).id] for n in names])

        return cls(
            wheel_qpos=jnt(WHEEL_JOINTS, model.jnt_qposadr),
            wheel_qvel=jnt(WHEEL_JOINTS, model.jnt_dofadr),
            leg_qpos=jnt(LEG_JOINTS, model.jnt_qposadr),
            leg_qvel=jnt(LEG_JOINTS, model.jnt_dofadr),
            wheel_act=np.array([model.actuator(n).id for n in WHEEL_ACTUATORS]),
            leg_act=np.array([model.actuator(n).id for n in LEG_ACTUATORS]),
            base_body=model.body("base").id,
            wheel_bodies=np.array([model.body(n).id for n in WHEEL_JOINTS]),
        )


@dataclasses.dataclass(frozen=True)
class Params:
    """Lumped parameters of the legs-held (3-DOF) model at one leg extension. SI units."""

    leg: float  # slide-joint position of both legs [m]
    g: float  # gravity [m/s^2]
    wheel_radius: float  # r [m]
    track_width: float  # d, distance between the wheel contact points [m]
    wheel_mass: float  # m_w, each wheel [kg]
    wheel_inertia_axle: float  # I_w,yy about the axle [kg m^2]
    wheel_inertia_diam: float  # I_w,zz about a diameter [kg m^2]
    wheel_damping: float  # viscous friction of each wheel joint [N m s/rad]
    body_mass: float  # m_B, base and both legs [kg]
    com_height: float  # l, axle to the centre of mass of base + legs [m]
    body_inertia: tuple[float, float, float]  # I_B xx, yy, zz about that COM, base frame [kg m^2]
    torque_limit: float  # wheel motor peak torque [N m]
    base_height: float  # axle to base-frame origin [m]

    def as_dict(self) -> dict[str, float]:
        d = dataclasses.asdict(self)
        d["body_inertia_xx"], d["body_inertia_yy"], d["body_inertia_zz"] = d.pop("body_inertia")
        return d


def upright_qpos(model: mujoco.MjModel, leg: float) -> np.ndarray:
    """qpos standing upright at the origin with both legs at `leg`, wheels touching the floor."""
    layout = Layout.of(model)
    qpos = model.qpos0.copy()
    qpos[layout.leg_qpos] = leg
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    wheel_z = data.xpos[layout.wheel_bodies, 2].mean()
    radius = model.geom_size[model.geom(WHEEL_JOINTS[0]).id, 0]
    qpos[2] += radius - wheel_z
    return qpos


def leg_range(model: mujoco.MjModel) -> tuple[float, float]:
    """Travel of the leg slide joints [m]."""
    lo, hi = model.jnt_range[model.joint(LEG_JOINTS[0]).id]
    return float(lo), float(hi)


def gravity(model: mujoco.MjModel) -> float:
    """|g| of the MJCF [m/s^2] (a slope tilts its direction, envs/terrain.py, not its size)."""
    return float(np.linalg.norm(model.opt.gravity))


def params_at(model: mujoco.MjModel, leg: float) -> Params:
    """Lumped parameters of the model with both legs at slide position `leg` [m]."""
    lo, hi = leg_range(model)
    leg = float(np.clip(leg, lo, hi))  # soft joint limits let a loaded leg sit a little past them
    layout = Layout.of(model)
    data = mujoco.MjData(model)
    data.qpos[:] = upright_qpos(model, leg)
    mujoco.mj_kinematics(model, data)

    # Composite mass, COM and inertia (about the COM, world frame = base frame when upright).
    bodies = [model.body(n).id for n in UPPER_BODIES]
    masses = model.body_mass[bodies]
    coms = data.xipos[bodies]
    com = masses @ coms / masses.sum()
    inertia = np.zeros((3, 3))
    for b, m, c in zip(bodies, masses, coms, strict=True):
        rot = data.ximat[b].reshape(3, 3)
        r = c - com
        inertia += rot @ np.diag(model.body_inertia[b]) @ rot.T + m * (r @ r * np.eye(3) - np.outer(r, r))

    wheel = layout.wheel_bodies[0]
    wheel_rot = data.ximat[wheel].reshape(3, 3)
    wheel_inertia = wheel_rot @ np.diag(model.body_inertia[wheel]) @ wheel_rot.T
    axle = data.xpos[layout.wheel_bodies].mean(axis=0)
    wheel_jnt = model.joint(WHEEL_JOINTS[0]).id
    act = model.actuator(WHEEL_ACTUATORS[0]).id
    return Params(
        leg=float(leg),
        g=gravity(model),
        wheel_radius=float(model.geom_size[model.geom(WHEEL_JOINTS[0]).id, 0]),
        track_width=float(np.ptp(data.xpos[layout.wheel_bodies, 1])),
        wheel_mass=float(model.body_mass[wheel]),
        wheel_inertia_axle=float(wheel_inertia[1, 1]),
        wheel_inertia_diam=float(wheel_inertia[2, 2]),
        wheel_damping=float(model.dof_damping[model.jnt_dofadr[wheel_jnt]]),
        body_mass=float(masses.sum()),
        com_height=float(com[2] - axle[2]),
        body_inertia=(float(inertia[0, 0]), float(inertia[1, 1]), float(inertia[2, 2])),
        torque_limit=float(model.actuator_ctrlrange[act, 1] * model.actuator_gear[act, 0]),
        base_height=float(data.xpos[layout.base_body, 2] - axle[2]),
    )


@dataclasses.dataclass(frozen=True)
class LeggedParams:
    """Parameters of the full model (envs/full_dynamics.py): base, legs and wheels apart. SI units."""

    g: float  # gravity [m/s^2]
    wheel_radius: float  # r [m]
    track_width: float  # d, distance between the wheel centres along the base's y axis [m]
    hip_to_axle: float  # c, axle below the base origin with the legs at 0 [m]
    wheel_mass: float  # m_w, each wheel [kg]
    wheel_inertia_axle: float  # about the axle [kg m^2]
    wheel_inertia_diam: float  # about a diameter [kg m^2]
    wheel_damping: float  # b, viscous friction of each wheel joint [N m s/rad]
    base_mass: float  # m_b [kg]
    base_inertia: tuple[float, float, float]  # about its COM (the base origin), base frame [kg m^2]
    leg_mass: float  # m_l, each leg [kg]
    leg_inertia: tuple[float, float, float]  # about its COM, base frame [kg m^2]
    leg_com_above_axle: float  # e_l [m]
    leg_kp: float  # leg servo stiffness [N/m]
    leg_kv: float  # leg servo damping plus the slide joint's own [N s/m]
    leg_force_limit: float  # leg servo peak force [N]
    torque_limit: float  # wheel motor peak torque [N m]


def legged_params(model: mujoco.MjModel) -> LeggedParams:
    """The full model's parameters, read from the compiled MJCF.

    The model assumes the MJCF's layout: base COM at its origin, legs sliding along the base's -z
    with their COM and wheel on the slide axis, wheels at the legs' ends, at +-y symmetric.
    """
    base, leg, wheel = (model.body(n).id for n in ("base", LEG_JOINTS[0], WHEEL_JOINTS[0]))
    leg_jnt, wheel_jnt = model.joint(LEG_JOINTS[0]).id, model.joint(WHEEL_JOINTS[0]).id
    leg_act, wheel_act = model.actuator(LEG_ACTUATORS[0]).id, model.actuator(WHEEL_ACTUATORS[0]).id
    for what, vec in [
        ("base COM", model.body_ipos[base]),
        ("leg COM", model.body_ipos[leg][:2]),
        ("wheel on the leg axis", model.body_pos[wheel][:2]),
        ("wheel COM", model.body_ipos[wheel]),
        ("leg slide axis", model.jnt_axis[leg_jnt] - (0, 0, -1)),
        ("wheel axle", model.jnt_axis[wheel_jnt] - (0, 1, 0)),
        ("hip in x", model.body_pos[leg][:1]),
        ("inertia axes", model.body_iquat[[base, leg, wheel]] - (1, 0, 0, 0)),
    ]:
        if np.abs(vec).max() > 1e-9:
            raise ValueError(f"the full model assumes a zero {what} offset; the MJCF has {vec}")
    return LeggedParams(
        g=gravity(model),
        wheel_radius=float(model.geom_size[model.geom(WHEEL_JOINTS[0]).id, 0]),
        track_width=float(2 * abs(model.body_pos[leg][1])),
        hip_to_axle=float(-(model.body_pos[leg][2] + model.body_pos[wheel][2])),
        wheel_mass=float(model.body_mass[wheel]),
        wheel_inertia_axle=float(model.body_inertia[wheel][1]),
        wheel_inertia_diam=float(model.body_inertia[wheel][0]),
        wheel_damping=float(model.dof_damping[model.jnt_dofadr[wheel_jnt]]),
        base_mass=float(model.body_mass[base]),
        base_inertia=tuple(float(i) for i in model.body_inertia[base]),
        leg_mass=float(model.body_mass[leg]),
        leg_inertia=tuple(float(i) for i in model.body_inertia[leg]),
        leg_com_above_axle=float(model.body_ipos[leg][2] - model.body_pos[wheel][2]),
        leg_kp=float(model.actuator_gainprm[leg_act, 0]),
        leg_kv=float(-model.actuator_biasprm[leg_act, 2] + model.dof_damping[model.jnt_dofadr[leg_jnt]]),
        leg_force_limit=float(model.actuator_forcerange[leg_act, 1]),
        torque_limit=float(model.actuator_ctrlrange[wheel_act, 1] * model.actuator_gear[wheel_act, 0]),
    )


def leg_sag(model: mujoco.MjModel) -> float:
    """How far each leg servo sits short of its target standing still [m]: its static load over kp.

    The legs are position servos (force = kp (target - q) - kv q'); each carries half the weight of
    the base above it, so at rest q = target - (m_base g / 2) / kp.
    """
    act = model.actuator(LEG_ACTUATORS[0]).id
    load = model.body_mass[model.body("base").id] * -model.opt.gravity[2] / 2
    return float(load / model.actuator_gainprm[act, 0])


def physics_sha256(path: str | Path = MJCF_PATH) -> str:
    """sha256 of the MJCF's physics: the XML without comments, `<visual>` and class="visual" geoms.

    Checkpoints record it and refuse a robot that differs, so a change of looks (a visual geom, a
    colour of one, the render buffer) keeps every trained policy valid while any change of mass,
    geometry that collides, joint, actuator or option does not.
    """
    root = ET.parse(path).getroot()
    for parent in root.iter():
        for child in list(parent):
            if child.tag == "visual" or (child.tag == "geom" and child.get("class") == "visual"):
                parent.remove(child)
    for el in root.iter():
        el.text = el.tail = None  # whitespace only (comments are dropped by the parser)
    return hashlib.sha256(ET.tostring(root)).hexdigest()
