"""The throw with any MuJoCo arm (a robot description, throw_sim/robots): the
homework's DMP and PD controller on each joint theta drives, the ball held at the hand
until the release and ballistic after it, its landing on the floor (z up) measured
against the target.

What the engine adds to the model, through MuJoCo's model editing (mujoco.MjSpec):
- for each named joint, a position actuator (gain kp) and a velocity actuator (gain
  kd), together u = kp (qd - q) + kd (qd_dot - q_dot), and a sensor of its actuator
  torque; the model's own actuators, sensors and keyframes are removed;
- every other hinge or slide joint held at its start by an equality constraint;
- the ball (a sphere of the description's radius and mass, touching nothing) on a free
  joint, its centre held at the hand (a connect constraint) up to control step
  release_step;
- a floor plane (for the eye; nothing touches it) where the model has none, and the
  description's gravity and integrator where it gives them (implicitfast takes the PD
  controller's damping implicitly: light links at high kd stay stable).

The landing: the ball's position p and velocity v at the end of control step
release_step + 1 (the step it leaves with, as the homework's), then its ballistic flight
under the model's gravity g: the first time t >= 0 after which p_z + v_z t + g_z t^2 / 2
is the floor's height h (the larger root), so the landing is on the floor even when it
comes after the last model step; a ball released below the floor lands where it is
released. The return is the homework's, R = -w_u sum_k sum_j u_kj^2 - w_x |target -
landing|^2, over the named joints' torques and the landing's (x, y).
"""
from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from throw_protocols import EvaluatesAtOnce, Evaluated
from throw_sim.model import Rollout, ThrowConfig, desired_trajectory, model_fingerprint, reward_of
from throw_sim.mujoco_engine import (CHUNK, ROLLOUT_BYTES, MujocoError, check_referenced_files,
                                     compiled_hash, read_regular_file)
from throw_sim.robots import Robot
from throw_sim.shapes import shapes_of

BALL, GRIP, FLOOR = 'ball_throw_ball', 'ball_throw_grip', 'ball_throw_floor'
DRIVEN = ('hinge', 'slide')


def robot_of_config(cfg: ThrowConfig) -> Robot:
    """The robot a model's constants name: its description, with the model's model file
    (where given), joints, hand, start and gains (one a joint, or kp and kd for all)."""
    from dataclasses import replace

    from throw_sim.robots import load

    robot = load(cfg.robot)
    joints = len(cfg.joints)
    kp, kd = (cfg.gains[:joints], cfg.gains[joints:]) if cfg.gains else ((cfg.kp,), (cfg.kd,))
    return replace(robot, model_file=cfg.model_file or robot.model_file, joints=cfg.joints,
                   hand=cfg.hand, start=cfg.start, kp=kp, kd=kd, substeps=cfg.substeps)


@dataclass(frozen=True)
class Built:
    """A compiled arm and where the engine reads and writes it."""

    model: object
    start: np.ndarray  # the named joints' start
    floor: float
    grip: int  # the grip's index among the equalities
    ball_qpos: int
    ball_dof: int
    joint_qpos: np.ndarray
    joint_dof: np.ndarray


def joint_kinds(mujoco) -> dict:
    return {int(mujoco.mjtJoint.mjJNT_HINGE): 'hinge', int(mujoco.mjtJoint.mjJNT_SLIDE): 'slide',
            int(mujoco.mjtJoint.mjJNT_BALL): 'ball', int(mujoco.mjtJoint.mjJNT_FREE): 'free'}


def _model_of(mujoco, path: Path):
    """The description's model file, as a spec and compiled as it is (MuJoCo's message
    for one that does not compile)."""
    check_referenced_files(path, read_regular_file(path))
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        return spec, spec.compile()
    except (OSError, ValueError) as exc:
        raise MujocoError(f'cannot load the MuJoCo model {path}: '
                          f'{" ".join(str(exc).split())}') from None


def _checked_joints(mujoco, robot: Robot, m, path: Path) -> list[int]:
    kinds = joint_kinds(mujoco)
    names = [m.joint(i).name for i in range(m.njnt)]
    listed = ', '.join(f'{n or f"#{i}"} ({kinds[int(m.jnt_type[i])]})' for i, n in enumerate(names))
    ids = []
    for joint in robot.joints:
        if joint not in names:
            raise MujocoError(f'{path} has no joint {joint!r}; its joints: {listed}')
        i = names.index(joint)
        if kinds[int(m.jnt_type[i])] not in DRIVEN:
            raise MujocoError(f'the joint {joint!r} of {path} is a {kinds[int(m.jnt_type[i])]} '
                              f'joint; a DMP drives hinge and slide joints; its joints: {listed}')
        ids.append(i)
    return ids


def rest_pose(m) -> np.ndarray:
    """The model's qpos at rest: its keyframe `home`, else qpos0."""
    home = [k for k in range(m.nkey) if m.key(k).name == 'home']
    return m.key_qpos[home[0]] if home else m.qpos0


def _start(mujoco, robot: Robot, m, ids: list[int], path: Path) -> np.ndarray:
    """The named joints' start: the description's, else the keyframe home's, else qpos0."""
    adr = m.jnt_qposadr[ids]
    if robot.start:
        start = np.asarray(robot.start, dtype=float)
        if len(start) != len(ids):
            raise MujocoError(f'start has {len(start)} angles for {len(ids)} joints')
    else:
        start = rest_pose(m)[adr].astype(float)
    for i, value in zip(ids, start):
        low, high = m.jnt_range[i]
        if m.jnt_limited[i] and not low <= value <= high:
            raise MujocoError(f'the start {value:g} of the joint {m.joint(i).name!r} is outside '
                              f'its range [{low:g}, {high:g}] in {path}')
    return start


def _hand(m, robot: Robot, path: Path):
    """(the hand's body name, the ball's pose in that body's frame) of a site or a body."""
    sites = [m.site(i).name for i in range(m.nsite)]
    bodies = [m.body(i).name for i in range(m.nbody)]
    if robot.hand in sites:
        site = m.site(robot.hand)
        return bodies[int(m.site_bodyid[site.id])], m.site_pos[site.id].copy()
    if robot.hand in bodies and robot.hand != bodies[0]:
        return robot.hand, np.zeros(3)
    raise MujocoError(f'the hand {robot.hand!r} is neither a site nor a body of {path}; its '
                      f'sites: {", ".join(sites) or "none"}; its bodies: {", ".join(bodies[1:])}')


def _gains(values: tuple, default: float, count: int) -> np.ndarray:
    values = values or (default,)
    return np.asarray(values if len(values) == count else values * count, dtype=float)


def build(mujoco, robot: Robot, cfg: ThrowConfig) -> Built:
    """The arm of `robot` ready to throw (module docstring), or MujocoError naming what
    the model has."""
    path = Path(robot.model_file)
    spec, as_given = _model_of(mujoco, path)
    ids = _checked_joints(mujoco, robot, as_given, path)
    start = _start(mujoco, robot, as_given, ids, path)
    hand_body, hand_offset = _hand(as_given, robot, path)
    kp = _gains(robot.kp, cfg.kp, len(ids))
    kd = _gains(robot.kd, cfg.kd, len(ids))
    held = _rest_of(mujoco, as_given, ids)
    for element in [*spec.actuators, *spec.sensors, *spec.keys]:
        spec.delete(element)
    for name, value in held.items():
        spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                          name1=name, data=[value] + [0.0] * 11)
    _add_drives(mujoco, spec, robot.joints, kp, kd)
    _add_ball(mujoco, spec, robot, hand_body, hand_offset, cfg)
    floor = _floor(mujoco, spec, as_given, robot)
    spec.option.timestep = cfg.dt / cfg.substeps
    if robot.gravity is not None:
        spec.option.gravity = [0.0, 0.0, -robot.gravity]
    if robot.integrator:
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f'mjINT_{robot.integrator.upper()}')
    try:
        m = spec.compile()
    except ValueError as exc:
        raise MujocoError(f'cannot add the throw to {path}: {" ".join(str(exc).split())}') from None
    # the compiler puts the ball's end of the connect where the hand is in the reference
    # pose; the ball is held by its centre wherever the hand starts
    m.eq_data[m.equality(GRIP).id][3:6] = 0.0
    if not m.opt.gravity[2] < 0:
        raise MujocoError(f'{path} has a gravity of {m.opt.gravity.tolist()}: a ball lands on '
                          'the floor only under a gravity along -z; give the description one '
                          '(gravity: 9.81)')
    return Built(m, start, floor, m.equality(GRIP).id, int(m.jnt_qposadr[m.joint(BALL).id]),
                 int(m.jnt_dofadr[m.joint(BALL).id]),
                 np.array([m.jnt_qposadr[m.joint(j).id] for j in robot.joints]),
                 np.array([m.jnt_dofadr[m.joint(j).id] for j in robot.joints]))


def _rest_of(mujoco, m, ids) -> dict:
    """{joint: its start} of the model's hinge and slide joints theta does not drive: the
    keyframe home's, else qpos0."""
    rest = rest_pose(m)
    kinds = joint_kinds(mujoco)
    return {m.joint(i).name: float(rest[m.jnt_qposadr[i]]) for i in range(m.njnt)
            if i not in ids and kinds[int(m.jnt_type[i])] in DRIVEN}


def _add_drives(mujoco, spec, joints, kp, kd) -> None:
    """Each joint's PD controller (a position and a velocity actuator) and torque sensor."""
    for joint, p, d in zip(joints, kp, kd):
        spec.add_actuator(name=f'{joint}_p', target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gainprm=[p] + [0.0] * 9, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          biasprm=[0.0, -p] + [0.0] * 8)
        spec.add_actuator(name=f'{joint}_v', target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gainprm=[d] + [0.0] * 9, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          biasprm=[0.0, 0.0, -d] + [0.0] * 7)
        spec.add_sensor(name=f'{joint}_u', type=mujoco.mjtSensor.mjSENS_JOINTACTFRC,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=joint)


def _add_ball(mujoco, spec, robot: Robot, hand_body: str, hand_offset, cfg: ThrowConfig) -> None:
    """The ball, free, its centre held at the hand while the grip is active."""
    ball = spec.worldbody.add_body(name=BALL)
    ball.add_freejoint(name=BALL)
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[robot.ball_radius, 0, 0],
                  mass=robot.ball_mass, contype=0, conaffinity=0, rgba=[0.84, 0.15, 0.16, 1])
    # a connect, not a weld: the ball's centre is held at the hand and its spin left free
    # (a weld's rotation would couple the ball's tiny inertia to the hand, stiffly)
    # held as stiffly as the physics step allows (MuJoCo's least time constant: two steps)
    spec.add_equality(name=GRIP, type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_BODY,
                      name1=hand_body, name2=BALL, data=[*hand_offset] + [0.0] * 9,
                      solref=[2.0 * cfg.dt / cfg.substeps, 1.0])


def _floor(mujoco, spec, m, robot: Robot) -> float:
    """The floor's height: the description's, else the model's lowest plane in the world,
    else 0 (and a plane is added to show it)."""
    planes = [float(m.geom_pos[g][2]) for g in range(m.ngeom)
              if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE) and m.geom_bodyid[g] == 0]
    height = robot.floor if robot.floor is not None else (min(planes) if planes else 0.0)
    if not planes:
        spec.worldbody.add_geom(name=FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1],
                                pos=[0, 0, height], contype=0, conaffinity=0,
                                rgba=[0.9, 0.9, 0.9, 1])
    return height


def landing(position: np.ndarray, velocity: np.ndarray, gravity: np.ndarray,
            floor: float) -> np.ndarray:
    """(B, 2): where balls at (B, 3) positions with (B, 3) velocities first reach the
    floor's height under `gravity` (g_z < 0) from then on (module docstring)."""
    a = 0.5 * gravity[2]
    b, c = velocity[:, 2], position[:, 2] - floor
    with np.errstate(over='ignore', invalid='ignore'):
        root = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
        t = np.where(c > 0, (-b - root) / (2.0 * a), 0.0)
        return position[:, :2] + velocity[:, :2] * t[:, None] + 0.5 * gravity[:2] * t[:, None] ** 2


class AnyArmEngine(EvaluatesAtOnce):
    """evaluate(thetas) -> Evaluated and rollout(theta) of a robot description's arm."""

    name = 'mujoco'

    def __init__(self, cfg: ThrowConfig, robot: Robot, threads: int | None = None):
        import mujoco

        self.mujoco, self.cfg, self.robot = mujoco, cfg, robot
        log = mujoco.MjLogConfig.get()
        log.logto_file = False
        log.set()
        self.built = built = build(mujoco, robot, cfg)
        m = self.model = built.model
        self.joints = len(robot.joints)
        self.physics_steps = (cfg.steps - 1) * cfg.substeps
        self.state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_EQ_ACTIVE
        self.row_bytes = self.physics_steps * 8 * (
            mujoco.mj_stateSize(m, self.state_spec) + m.nsensordata + m.nu + m.neq)
        if self.row_bytes > ROLLOUT_BYTES:
            raise MujocoError(f'steps {cfg.steps} x substeps {cfg.substeps} would hold '
                              f'{self.row_bytes / 2**30:.3g} GiB a rollout; this engine holds at '
                              f'most {ROLLOUT_BYTES >> 20} MiB (lower steps or substeps)')
        self.chunk = max(1, min(CHUNK, ROLLOUT_BYTES // self.row_bytes))
        facts = {k: v for k, v in robot.facts.items() if k != 'model_file'}
        self.fingerprint = model_fingerprint(cfg, f'{compiled_hash(mujoco, m)} {facts}')
        self.initial = self._initial_state()
        self._dmp = desired_trajectory(np.eye(cfg.basis), np.zeros(cfg.basis), cfg)
        self._qpos = slice(1, 1 + m.nq)
        self._qvel = slice(1 + m.nq, 1 + m.nq + m.nv)
        self._batch = ([mujoco.MjData(m) for _ in range(threads or os.cpu_count() or 1)],
                       threading.Lock())
        self._single = ([mujoco.MjData(m)], threading.Lock())

    @property
    def datas(self) -> list:
        return self._batch[0]

    def _initial_state(self) -> np.ndarray:
        mujoco, m, b = self.mujoco, self.model, self.built
        d = mujoco.MjData(m)
        d.qpos[b.joint_qpos] = b.start
        for i in range(m.neq):  # a held joint starts where its constraint holds it
            if int(m.eq_type[i]) == int(mujoco.mjtEq.mjEQ_JOINT):
                d.qpos[m.jnt_qposadr[m.eq_obj1id[i]]] = m.eq_data[i][0]
        mujoco.mj_kinematics(m, d)
        d.qpos[b.ball_qpos:b.ball_qpos + 3] = self.hand_point(d)
        d.qpos[b.ball_qpos + 3:b.ball_qpos + 7] = d.xquat[m.eq_obj1id[b.grip]]
        d.eq_active[:] = 1
        mujoco.mj_forward(m, d)
        state = np.empty(mujoco.mj_stateSize(m, self.state_spec))
        mujoco.mj_getState(m, d, state, self.state_spec)
        return state

    def controls(self, thetas: np.ndarray) -> np.ndarray:
        """(rows, physics steps, nu + neq): each joint's desired angle and velocity (the
        DMP's, summed over its weights in a fixed order, so a row's controls do not depend
        on its batch) and every equality's activity, the weld's off after release_step."""
        cfg, b = self.cfg, self.built
        weights = thetas.reshape(-1, self.joints, cfg.basis)
        rows, steps = len(weights), cfg.steps - 1
        desired = np.empty((2, rows, steps, self.joints))  # angles, velocities
        with np.errstate(over='ignore', invalid='ignore'):
            for j in range(self.joints):
                for kind, response in enumerate(self._dmp):
                    acc = weights[:, j, 0, None] * response[:steps, 0]
                    for i in range(1, cfg.basis):
                        acc = acc + weights[:, j, i, None] * response[:steps, i]
                    desired[kind, :, :, j] = acc + (b.start[j] if kind == 0 else 0.0)
        return self.controls_of(desired[0], desired[1], cfg.release_step)

    def controls_of(self, qd: np.ndarray, qd_dot: np.ndarray, release_step: int | None):
        """(rows, physics steps, nu + neq) of desired angles and velocities (rows, control
        steps, joints), held over each control step's substeps, every equality on and the
        grip off after release_step (None: never)."""
        m, b = self.model, self.built
        rows, steps = qd.shape[:2]
        control = np.ones((rows, steps, m.nu + m.neq))
        control[:, :, 0:2 * self.joints:2] = qd
        control[:, :, 1:2 * self.joints:2] = qd_dot
        if release_step is not None:
            control[:, :, m.nu + b.grip] = np.arange(steps) <= release_step
        return np.repeat(control, self.cfg.substeps, axis=1)

    def _roll(self, thetas: np.ndarray, datas):
        from mujoco import rollout

        data, lock = datas
        control = self.controls(thetas)
        with lock, np.errstate(over='ignore', invalid='ignore'):
            state, sensordata = rollout.rollout(
                self.model, data, np.tile(self.initial, (len(thetas), 1)), control,
                control_spec=self.control_spec,
                initial_warmstart=np.zeros((len(thetas), self.model.nv)))
        with np.errstate(invalid='ignore'):
            bad = ~(np.abs(control[:, :, :self.model.nu]) <= self.mujoco.mjMAXVAL).all(axis=(1, 2))
        times = state[:, :, 0]
        diverged = (np.diff(times, axis=1) <= 0).any(axis=1) | ~(times[:, 0] > 0) | bad
        return state, sensordata, diverged

    def _torques(self, sensordata: np.ndarray) -> np.ndarray:
        cfg, rows = self.cfg, len(sensordata)
        u = sensordata[:, :, :self.joints].reshape(rows, cfg.steps - 1, cfg.substeps,
                                                   self.joints).mean(axis=2)
        return np.concatenate([u, np.zeros((rows, 1, self.joints))], axis=1)

    def _landing(self, state: np.ndarray, release_step: int | None = None) -> np.ndarray:
        """(rows, 2): where each row's ball lands, from its state at the end of control
        step release_step + 1 (cfg's by default), the state it leaves with."""
        b, cfg = self.built, self.cfg
        release = cfg.release_step if release_step is None else release_step
        leave = state[:, min((release + 2) * cfg.substeps, state.shape[1]) - 1]
        position = leave[:, self._qpos][:, b.ball_qpos:b.ball_qpos + 3]
        velocity = leave[:, self._qvel][:, b.ball_dof:b.ball_dof + 3]
        return landing(position, velocity, self.model.opt.gravity, b.floor)

    def evaluate(self, thetas, seeds=None, targets=None) -> Evaluated:
        """Returns (B,) and landings (B, 2) of thetas (B, joints x basis); `targets` (B, 2)
        the rows' own (None: cfg.target). The arm's model is exact: seeds draw nothing."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        parts = []
        for start in range(0, len(thetas), self.chunk):
            rows = thetas[start:start + self.chunk]
            state, sensordata, diverged = self._roll(rows, self._batch)
            ball = self._landing(state)
            torques = self._torques(sensordata)
            rewards = reward_of(torques, ball, self.cfg,
                                None if targets is None else targets[start:start + self.chunk])
            parts.append(Evaluated(np.where(diverged, -np.inf, rewards), ball))
        return Evaluated.joined(parts)

    def _stepped(self, control: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(states, sensor data) of every physics step of one row's controls, by a Python
        loop of mj_step."""
        mujoco, m = self.mujoco, self.model
        d = mujoco.MjData(m)
        states = np.empty((len(control), len(self.initial)))
        sensors = np.empty((len(control), m.nsensordata))
        mujoco.mj_setState(m, d, self.initial, self.state_spec)
        for i, step in enumerate(control):
            mujoco.mj_setState(m, d, step, self.control_spec)
            mujoco.mj_step(m, d)
            sensors[i] = d.sensordata
            mujoco.mj_getState(m, d, states[i], self.state_spec)
        return states, sensors

    def step_by_step(self, theta, target=None) -> tuple[float, np.ndarray]:
        """(return, landing) of one theta by a Python loop of mj_step: the reference the
        batched path is held to."""
        control = self.controls(np.asarray(theta, dtype=float).reshape(1, -1))[0]
        states, sensors = self._stepped(control)
        ball = self._landing(states[None])
        targets = None if target is None else np.asarray(target, dtype=float).reshape(1, 2)
        reward = reward_of(self._torques(sensors[None]), ball, self.cfg, targets)[0]
        return float(reward), ball[0]

    @property
    def joint_names(self) -> tuple:
        return self.robot.joints

    @property
    def start(self) -> np.ndarray:
        return self.built.start

    @property
    def floor(self) -> float:
        return self.built.floor

    def follow(self, qd, qd_dot, release_step):
        """The arm following desired angles and velocities (steps, joints) from rest at
        the start, the ball held until release_step (None: never let go): what the robot
        stand-in drives (following.Followed)."""
        from throw_sim.following import Followed

        cfg, b = self.cfg, self.built
        steps = cfg.steps - 1
        control = self.controls_of(qd[None, :steps], qd_dot[None, :steps], release_step)[0]
        with np.errstate(over='ignore', invalid='ignore'):
            states, sensors = self._stepped(control)
        at_steps = np.vstack([self.initial[None], states[cfg.substeps - 1::cfg.substeps]])
        qpos, qvel = at_steps[:, self._qpos], at_steps[:, self._qvel]
        landing_at = None
        if release_step is not None:
            landing_at = tuple(float(v) for v in self._landing(states[None], release_step)[0])
        return Followed(qpos[:, b.joint_qpos], qvel[:, b.joint_dof],
                        self._torques(sensors[None])[0], landing_at)

    def rollout(self, theta, seed: int | None = None, target=None) -> Rollout:
        """One throw at each control step: the named joints' angles, velocities and
        torques, the ball's position in 3-D (ball, ball_dot: (steps, 3)), the hand's."""
        cfg, b = self.cfg, self.built
        theta = np.asarray(theta, dtype=float).reshape(1, -1)
        state, sensordata, diverged = self._roll(theta, self._single)
        at_steps = np.vstack([self.initial[None], state[0, cfg.substeps - 1::cfg.substeps]])
        qpos, qvel = at_steps[:, self._qpos], at_steps[:, self._qvel]
        u = self._torques(sensordata)[0]
        ball = qpos[:, b.ball_qpos:b.ball_qpos + 3]
        landed = self._landing(state)
        targets = None if target is None else np.asarray(target, dtype=float).reshape(1, 2)
        reward = float(np.where(diverged, -np.inf, reward_of(u[None], landed, cfg, targets))[0])
        return Rollout(theta=theta.ravel(), time=np.arange(cfg.steps) * cfg.dt,
                       q=qpos[:, b.joint_qpos], q_dot=qvel[:, b.joint_dof], u=u, ball=ball,
                       ball_dot=qvel[:, b.ball_dof:b.ball_dof + 3], reward=reward,
                       landing=landed[0], joint_names=self.robot.joints,
                       chain=self.chain(qpos), floor=b.floor,
                       shapes=shapes_of(self.mujoco, self.model, qpos,
                                        {int(self.model.body(BALL).id)}))

    def chain(self, qpos: np.ndarray) -> np.ndarray:
        """(steps, joints + 1, 3): each named joint's anchor and the hand at each step's
        qpos, the points a drawing of the arm joins."""
        mujoco, m = self.mujoco, self.model
        d = mujoco.MjData(m)
        ids = [m.joint(j).id for j in self.robot.joints]
        out = np.empty((len(qpos), len(ids) + 1, 3))
        for k, q in enumerate(qpos):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            out[k, :-1] = d.xanchor[ids]
            out[k, -1] = self.hand_point(d)
        return out

    def hand_point(self, d) -> np.ndarray:
        """Where the ball is held, in the world, at d's kinematics: the grip's point on
        the hand's body."""
        m, b = self.model, self.built
        hand = m.eq_obj1id[b.grip]
        return d.xpos[hand] + d.xmat[hand].reshape(3, 3) @ m.eq_data[b.grip][:3]
