"""The throw on MuJoCo: the spec's DMP and PD controller driving a rigid-body arm
(throw_sim/arm.xml), the ball held by a weld until the release, every batch rolled
out by mujoco.rollout in C on a thread per core.

The DMP's desired angle and velocity of each control step k are the controls of a
position and a velocity actuator per joint (gains kp and kd: the spec's PD
controller), held for the `substeps` physics steps of that control step; the weld is
active up to control step release_step and off after it, so the ball leaves with the
hand's state at step release_step + 1, as in the spec. The return is the spec's:

    R = -w_u sum_k sum_j u_kj^2 - w_x |target - b_T|^2

with u_kj the torque joint j's actuators applied, averaged over the substeps of
control step k (u of the last step is 0: there is no control after it), and b_T the
ball at the last step. Each rollout starts from the same state with the solver's
warm start at zero, so its answer does not depend on its batch, the batch's split or
the number of threads. A rollout that MuJoCo could not follow has diverged, and its
return is -inf, as an overflow's is on the homework's model: MuJoCo resets the state
when a position, velocity or acceleration is not finite or beyond 1e10 (mjMAXVAL),
and zeroes a control beyond it, and in either case goes on.

An engine is safe to share between threads: batches and single throws roll out on
MjData of their own, each set used by one call at a time.
"""
from __future__ import annotations

import hashlib
import os
import stat
import threading
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from throw_protocols import EvaluatesAtOnce, Evaluated
from throw_sim import robot
from throw_sim.following import Followed, HomeworkArm
from throw_sim.model import (NUM_JOINTS, Rollout, ThrowConfig, desired_trajectory,
                             forward_kinematics, model_fingerprint, reward_of)

MODEL_FILE = Path(__file__).resolve().parent / 'arm.xml'
# The most a model file (or a file it includes) may hold: an arm's MJCF is a few kB.
MAX_MODEL_BYTES = 4 << 20
# The most memory one rollout call may hold: the rollout keeps every physics step's
# state, sensors and controls (224 bytes a step here, 220 kB a row at the default
# 10 substeps). A model whose single row needs more is refused; batches are cut to fit.
ROLLOUT_BYTES = 256 << 20
# Rows rolled out at once at most (within ROLLOUT_BYTES): also the slice a simulator
# computes of one request before it turns to the next one (throw_sim.serving), about
# 0.1 s on two cores.
CHUNK = 64
JOINTS = ('shoulder', 'elbow')
LINKS = ('upper', 'fore')
# Control columns: desired angle and velocity of each joint, and the weld's activity.
CONTROLS = 2 * NUM_JOINTS + 1
# Physics switched off by a flag would make another task of the same file.
NEEDED_PHYSICS = ('GRAVITY', 'ACTUATION', 'EQUALITY', 'CONSTRAINT', 'SENSOR')


class MujocoError(ValueError):
    """A model file that cannot be loaded, or is not an arm this engine can drive."""


def model_file_of(cfg: ThrowConfig) -> Path:
    return Path(cfg.model_file) if cfg.model_file else MODEL_FILE


def read_regular_file(path: Path, what: str = 'the MuJoCo model') -> bytes:
    """The bytes of a regular file of at most MAX_MODEL_BYTES, or MujocoError. Opened
    without blocking and checked before it is read: a FIFO would block the open, a
    device (/dev/zero) never ends."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise MujocoError(f'cannot load {what} {path}: {exc.strerror}') from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise MujocoError(f'cannot load {what} {path}: not a regular file')
        if info.st_size > MAX_MODEL_BYTES:
            raise MujocoError(f'cannot load {what} {path}: {info.st_size} bytes, over the '
                              f'{MAX_MODEL_BYTES >> 20} MiB a model file may hold')
        with os.fdopen(os.dup(fd), 'rb') as f:
            data = f.read(MAX_MODEL_BYTES + 1)
    except OSError as exc:
        raise MujocoError(f'cannot load {what} {path}: {exc.strerror or exc}') from None
    finally:
        os.close(fd)
    if len(data) > MAX_MODEL_BYTES:
        raise MujocoError(f'cannot load {what} {path}: over {MAX_MODEL_BYTES >> 20} MiB')
    return data


def check_referenced_files(path: Path, text: bytes, depth: int = 0) -> None:
    """Every file the MJCF names (<include>, meshes, textures, height fields) that
    exists must be a regular file of bounded size, as the model file itself: MuJoCo
    opens them with a blocking read. Includes are followed (relative to the main
    file's folder, as MuJoCo resolves them)."""
    if depth > 20:
        raise MujocoError(f'{path}: includes nest more than 20 deep')
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError:
        return  # MuJoCo's own parser says what is wrong
    folder = MODEL_FILE.parent if depth == 0 and path == MODEL_FILE else path.parent
    compiler = root.find('compiler')
    bases = {folder}
    if compiler is not None:
        for key in ('assetdir', 'meshdir', 'texturedir'):
            if compiler.get(key):
                bases.add(folder / compiler.get(key))
    for element in root.iter():
        name = element.get('file')
        if not name:
            continue
        for base in bases:
            candidate = base / name
            if os.path.lexists(candidate):
                data = read_regular_file(candidate, f'the file {name!r} named by')
                if element.tag == 'include':
                    check_referenced_files(candidate, data, depth + 1)
                break


def compiled_hash(mujoco, model) -> str:
    """A hash of the compiled model (MuJoCo's binary MJB form): it covers every number
    of every file the model was built from."""
    buffer = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return hashlib.sha256(buffer.tobytes()).hexdigest()[:16]


class MujocoEngine(HomeworkArm, EvaluatesAtOnce):
    """evaluate(thetas) -> (rewards, ball_final) and rollout(theta) on MuJoCo."""

    name = 'mujoco'

    def __init__(self, cfg: ThrowConfig, threads: int | None = None):
        import mujoco

        self.mujoco = mujoco
        self.cfg = cfg
        # an unstable rollout's warning goes to stderr only: by default MuJoCo also
        # appends it to MUJOCO_LOG.TXT in whatever folder the process runs in
        log = mujoco.MjLogConfig.get()
        log.logto_file = False
        log.set()
        path = model_file_of(cfg)
        check_referenced_files(path, read_regular_file(path))
        try:
            self.model = mujoco.MjModel.from_xml_path(str(path))
        except (OSError, ValueError) as exc:
            raise MujocoError(f'cannot load the MuJoCo model {path}: '
                              f'{" ".join(str(exc).split())}') from None
        ArmCheck(mujoco, self.model, cfg, path).check()
        self._set_from(cfg)
        self.physics_steps = (cfg.steps - 1) * cfg.substeps
        # a torque disturbance (throw_sim.robot) is applied through qfrc_applied
        pushed = self.model.nv if cfg.action_noise > 0 else 0
        self.row_bytes = self.physics_steps * 8 * (
            mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            + self.model.nsensordata + CONTROLS + pushed)
        if self.row_bytes > ROLLOUT_BYTES:
            raise MujocoError(
                f'steps {cfg.steps} x substeps {cfg.substeps} make {self.physics_steps} physics '
                f'steps a rollout, which would hold {self.row_bytes / 2**30:.3g} GiB; this '
                f'engine holds at most {ROLLOUT_BYTES >> 20} MiB a rollout (lower steps or '
                'substeps)')
        self.chunk = max(1, min(CHUNK, ROLLOUT_BYTES // self.row_bytes))
        self.fingerprint = model_fingerprint(cfg, compiled_hash(mujoco, self.model))
        self.state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_EQ_ACTIVE
        if pushed:  # its vector: ctrl, qfrc_applied, eq_active (mjtState's order)
            self.control_spec |= mujoco.mjtState.mjSTATE_QFRC_APPLIED
        self.initial = self._initial_state()
        # the DMP's desired angle and velocity for each unit weight, from rest at 0
        self._dmp = desired_trajectory(np.eye(cfg.basis), np.zeros(cfg.basis), cfg)
        # one set of MjData per kind of call, each used by one call at a time
        self._batch = ([mujoco.MjData(self.model) for _ in range(threads or os.cpu_count() or 1)],
                       threading.Lock())
        self._single = ([mujoco.MjData(self.model)], threading.Lock())

    @property
    def datas(self) -> list:
        """The MjData that batches roll out on, one per thread."""
        return self._batch[0]

    def _set_from(self, cfg: ThrowConfig) -> None:
        """Set the model's gains, timestep and gravity from cfg."""
        m = self.model
        m.opt.timestep = cfg.dt / cfg.substeps
        m.opt.gravity[:] = (0.0, -cfg.gravity, 0.0)
        for j in JOINTS:
            for kind, gain in (('p', cfg.kp), ('v', cfg.kd)):
                actuator = m.actuator(f'{j}_{kind}')
                actuator.gainprm[0] = gain
                actuator.biasprm[1 if kind == 'p' else 2] = -gain
        self._qpos = slice(1, 1 + m.nq)
        self._qvel = slice(1 + m.nq, 1 + m.nq + m.nv)
        self._torque = [int(m.sensor_adr[m.sensor(f'u_{j}').id]) for j in JOINTS]
        self._ball = int(m.jnt_qposadr[m.joint('ball').id])
        self._ball_dof = int(m.jnt_dofadr[m.joint('ball').id])

    def _initial_state(self) -> np.ndarray:
        """The arm at the start, at rest, the ball at the hand and the weld on."""
        mujoco, m = self.mujoco, self.model
        d = mujoco.MjData(m)
        d.qpos[[m.jnt_qposadr[m.joint(j).id] for j in JOINTS]] = self.cfg.start
        mujoco.mj_kinematics(m, d)
        d.qpos[self._ball:self._ball + 3] = d.site('hand').xpos
        d.qpos[self._ball + 3:self._ball + 7] = d.body('fore').xquat
        d.eq_active[:] = 1
        mujoco.mj_forward(m, d)
        state = np.empty(mujoco.mj_stateSize(m, self.state_spec))
        mujoco.mj_getState(m, d, state, self.state_spec)
        return state

    def controls(self, thetas: np.ndarray, disturbance=None) -> np.ndarray:
        """(rows, physics steps, 5): the desired angle and velocity of each joint, and the
        weld's activity, held over each control step's substeps (in the model's
        actuator order); with a torque `disturbance` (rows, steps - 1, 2), (rows, physics
        steps, 5 + nv), each control step's disturbance applied to the arm's joints as
        qfrc_applied between the actuators' controls and the weld's.

        The DMP is linear in its weights, so its response to each unit weight is read
        off once (self._dmp) and a row's trajectory is their sum in a fixed order, by
        element-wise operations only: a row's controls do not depend on its batch (a
        matrix product would pick its kernel, and its rounding, by the batch's shape)."""
        cfg, m = self.cfg, self.model
        weights = thetas.reshape(-1, NUM_JOINTS, cfg.basis)
        rows, steps = len(weights), cfg.steps - 1
        control = np.empty((rows, steps, CONTROLS))
        with np.errstate(over='ignore', invalid='ignore'):
            for j, joint in enumerate(JOINTS):
                for kind, response in (('p', self._dmp[0]), ('v', self._dmp[1])):
                    acc = weights[:, j, 0, None] * response[:steps, 0]
                    for i in range(1, cfg.basis):
                        acc = acc + weights[:, j, i, None] * response[:steps, i]
                    column = m.actuator(f'{joint}_{kind}').id
                    control[:, :, column] = acc + (cfg.start[j] if kind == 'p' else 0.0)
        control[:, :, CONTROLS - 1] = np.arange(steps) <= cfg.release_step
        if disturbance is not None:
            pushed = np.zeros((rows, steps, m.nv))
            for j, joint in enumerate(JOINTS):
                pushed[:, :, m.jnt_dofadr[m.joint(joint).id]] = disturbance[:, :, j]
            control = np.concatenate([control[:, :, :CONTROLS - 1], pushed,
                                      control[:, :, CONTROLS - 1:]], axis=2)
        return np.repeat(control, cfg.substeps, axis=1)

    def bad_controls(self, control: np.ndarray) -> np.ndarray:
        """Which rows of controls MuJoCo would refuse (NaN, or beyond mjMAXVAL: it zeroes
        them and goes on, as if the arm were told to hold still)."""
        with np.errstate(invalid='ignore'):
            return ~(np.abs(control[:, :, :CONTROLS - 1]) <= self.mujoco.mjMAXVAL).all(axis=(1, 2))

    def _draws(self, seeds, rows: int):
        """What rows of these seeds (None: the machine's own) draw on a robot's model;
        None on the exact model."""
        return None if self.cfg.exact else robot.draws(self.cfg, seeds, rows)

    def _roll(self, thetas: np.ndarray, datas, drawn=None):
        """(states, sensor data, diverged) of every physics step of each row, on `datas`
        (a set of MjData and its lock), under its draws; diverged: the rows MuJoCo could
        not follow."""
        from mujoco import rollout

        rows = len(thetas)
        data, lock = datas
        control = self.controls(thetas, None if drawn is None else drawn.disturbance)
        with lock, np.errstate(over='ignore', invalid='ignore'):
            state, sensordata = rollout.rollout(
                self.model, data, np.tile(self.initial, (rows, 1)), control,
                control_spec=self.control_spec, initial_warmstart=np.zeros((rows, self.model.nv)))
        return state, sensordata, self.diverged(state[:, :, 0]) | self.bad_controls(control)

    def _torques(self, sensordata: np.ndarray) -> np.ndarray:
        """(rows, steps, 2) torques of each control step (the mean over its substeps), 0
        at the last step."""
        cfg = self.cfg
        rows = len(sensordata)
        u = sensordata[:, :, self._torque].reshape(rows, cfg.steps - 1, cfg.substeps, 2).mean(axis=2)
        return np.concatenate([u, np.zeros((rows, 1, 2))], axis=1)

    @staticmethod
    def diverged(times: np.ndarray) -> np.ndarray:
        """Which rows (times: each physics step's time, per row) MuJoCo reset on the way:
        their time went back (it restarts at 0 after an instability)."""
        times = np.atleast_2d(times)
        return (np.diff(times, axis=1) <= 0).any(axis=1) | ~(times[:, 0] > 0)

    def _returns(self, torques, ball, diverged, targets=None) -> np.ndarray:
        return np.where(diverged, -np.inf, reward_of(torques, ball, self.cfg, targets))

    def evaluate(self, thetas, seeds=None, targets=None) -> Evaluated:
        """Rewards (B,) and final ball positions (B, 2) of thetas with shape (B, 10), and
        each row's status; `seeds` (B,) are the rows' on a robot's model, `targets` (B, 2)
        the rows' own targets (None: cfg.target)."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        parts = []
        for start in range(0, len(thetas), self.chunk):
            rows = thetas[start:start + self.chunk]
            drawn = self._draws(None if seeds is None else seeds[start:start + self.chunk],
                                len(rows))
            parts.append(self._outcome(rows, drawn, self._batch,
                                       None if targets is None else targets[start:start + self.chunk]))
        return Evaluated.joined(parts)

    def _outcome(self, thetas, drawn, datas, targets=None) -> Evaluated:
        """One roll of a chunk: the exact model's answers, or a robot's (drawn)."""
        state, sensordata, diverged = self._roll(thetas, datas, drawn)
        ball = state[:, -1, self._qpos][:, self._ball:self._ball + 2]
        torques = self._torques(sensordata)
        rewards = self._returns(torques, ball, diverged, targets)
        if drawn is None:
            return Evaluated(rewards, ball)
        return Evaluated(*self._robot_answer(drawn, torques, ball, self._arm_angles(state),
                                             rewards, diverged, targets))

    def _robot_answer(self, drawn, torques, ball, angles, rewards, diverged, targets=None):
        """robot.outcome() of rows rolled out (torques and angles (B, steps, 2)), a row
        MuJoCo could not follow -inf whatever it drew."""
        with np.errstate(over='ignore', invalid='ignore'):
            effort = np.sum(torques ** 2, axis=(1, 2))
        rewards, seen, status, why = robot.outcome(self.cfg, drawn, effort, ball, angles,
                                                   torques, rewards, targets)
        return np.where(diverged, -np.inf, rewards), seen, status, why

    def _arm_angles(self, state) -> np.ndarray:
        """(rows, steps, 2): the joint angles at each control step, the start's first."""
        m, cfg = self.model, self.cfg
        arm = [m.jnt_qposadr[m.joint(j).id] for j in JOINTS]
        at_steps = state[:, cfg.substeps - 1::cfg.substeps, self._qpos][:, :, arm]
        start = np.broadcast_to(self.initial[self._qpos][arm], (len(state), 1, len(arm)))
        return np.concatenate([start, at_steps], axis=1)

    def _stepped(self, control: np.ndarray):
        """(states, sensor data, times) of every physics step of one row's controls, by a
        Python loop of mj_step."""
        mujoco, m = self.mujoco, self.model
        d = mujoco.MjData(m)
        sensors = np.empty((len(control), m.nsensordata))
        times = np.empty(len(control))
        states = np.empty((len(control), len(self.initial)))
        mujoco.mj_setState(m, d, self.initial, self.state_spec)
        with np.errstate(over='ignore', invalid='ignore'):
            for i, step in enumerate(control):
                mujoco.mj_setState(m, d, step, self.control_spec)
                mujoco.mj_step(m, d)
                sensors[i] = d.sensordata
                times[i] = d.time
                mujoco.mj_getState(m, d, states[i], self.state_spec)
        return states, sensors, times

    def follow(self, qd, qd_dot, release_step):
        """The arm following desired angles and velocities (steps, 2) from rest at the
        start, the weld on until release_step (None: never let go); the ball at the last
        step is where it came down, as the homework's (following.Followed)."""
        cfg, m = self.cfg, self.model
        steps = cfg.steps - 1
        control = np.empty((steps, CONTROLS))
        for j, joint in enumerate(JOINTS):
            control[:, m.actuator(f'{joint}_p').id] = qd[:steps, j]
            control[:, m.actuator(f'{joint}_v').id] = qd_dot[:steps, j]
        held = steps if release_step is None else release_step
        control[:, CONTROLS - 1] = np.arange(steps) <= held
        states, sensors, _times = self._stepped(np.repeat(control, cfg.substeps, axis=0))
        at_steps = np.vstack([self.initial[None], states[cfg.substeps - 1::cfg.substeps]])
        arm = [m.jnt_qposadr[m.joint(j).id] for j in JOINTS]
        arm_dof = [m.jnt_dofadr[m.joint(j).id] for j in JOINTS]
        ball = at_steps[-1, self._qpos][self._ball:self._ball + 2]
        return Followed(at_steps[:, self._qpos][:, arm], at_steps[:, self._qvel][:, arm_dof],
                        self._torques(sensors[None])[0],
                        None if release_step is None else (float(ball[0]), float(ball[1])))

    def step_by_step(self, theta, seed: int | None = None,
                     target=None) -> tuple[float, np.ndarray]:
        """(reward, ball_final) of one theta by a Python loop of mj_step: the reference
        that the batched path is held to (bit for bit), and the baseline it is timed
        against. Each step sets the controls with mj_setState and reads the torques off
        the sensors, as mujoco.rollout does in C. On a robot's model, with the draws of
        `seed` (its status is the batch's: see evaluate()); of `target` where given."""
        drawn = self._draws(None if seed is None else [seed], 1)
        control = self.controls(np.asarray(theta, dtype=float).reshape(1, -1),
                                None if drawn is None else drawn.disturbance)[0]
        states, sensors, times = self._stepped(control)
        ball = states[-1, self._qpos][self._ball:self._ball + 2].copy()
        diverged = self.diverged(times) | self.bad_controls(control[None])
        torques = self._torques(sensors[None])
        targets = None if target is None else np.asarray(target, dtype=float).reshape(1, 2)
        reward = self._returns(torques, ball[None], diverged, targets)[0]
        if drawn is not None:
            rewards, seen, _status, _why = self._robot_answer(
                drawn, torques, ball[None], self._arm_angles(states[None]), reward[None],
                diverged, targets)
            reward, ball = rewards[0], seen[0]
        return float(reward), ball

    def rollout(self, theta, seed: int | None = None, target=None) -> Rollout:
        """One throw, every quantity at each control step, in the spec's conventions; on
        a robot's model with the draws of `seed`; its return of `target` where given."""
        cfg, m = self.cfg, self.model
        theta = np.asarray(theta, dtype=float).reshape(1, -1)
        drawn = self._draws(None if seed is None else [seed], 1)
        state, sensordata, diverged = self._roll(theta, self._single, drawn)
        at_steps = np.vstack([self.initial[None], state[0, cfg.substeps - 1::cfg.substeps]])
        qpos, qvel = at_steps[:, self._qpos], at_steps[:, self._qvel]
        arm = [m.jnt_qposadr[m.joint(j).id] for j in JOINTS]
        arm_dof = [m.jnt_dofadr[m.joint(j).id] for j in JOINTS]
        q, q_dot = qpos[:, arm], qvel[:, arm_dof]
        u = self._torques(sensordata)[0]
        ball = qpos[:, self._ball:self._ball + 2]
        ball_dot = qvel[:, self._ball_dof:self._ball_dof + 2]
        elbow, hand = forward_kinematics(q, cfg)
        targets = None if target is None else np.asarray(target, dtype=float).reshape(1, 2)
        reward = float(self._returns(u[None], ball[-1][None], diverged, targets)[0])
        status, why, landing = 0, '', ball[-1]
        if drawn is not None:
            rewards, seen, statuses, whys = self._robot_answer(
                drawn, u[None], ball[-1][None], q[None], np.array([reward]), diverged, targets)
            reward = float(rewards[0])
            status, why, landing = int(statuses[0]), whys[0], seen[0]
        return Rollout(theta=theta.ravel(), time=np.arange(cfg.steps) * cfg.dt, q=q,
                       q_dot=q_dot, u=u, ball=ball, ball_dot=ball_dot, reward=reward,
                       elbow=elbow, hand=hand, status=status, why=why, landing=landing)


class ArmCheck:
    """Whether a compiled model is the arm of docs/mujoco.md, each part looked up by its
    name: two hinges about -z at their bodies' origins, links of the model's lengths
    (in 3-D) and masses, a free ball held by a weld of the forearm, a position and a
    velocity actuator on each joint, a torque sensor on each joint, and the physics the
    throw needs switched on."""

    def __init__(self, mujoco, model, cfg: ThrowConfig, path: Path):
        self.mujoco, self.m, self.cfg, self.path = mujoco, model, cfg, path

    def fail(self, why: str):
        raise MujocoError(f'{self.path} is not the arm this engine drives: {why}; see '
                          'throw_sim/arm.xml')

    def check(self) -> None:
        mujoco, m = self.mujoco, self.m
        try:
            joints = [m.joint(name) for name in JOINTS]
            links = [m.body(name) for name in LINKS]
            ball, grip, hand = m.joint('ball'), m.equality('grip'), m.site('hand')
            actuators = {(j, kind): m.actuator(f'{j}_{kind}') for j in JOINTS for kind in 'pv'}
            sensors = [m.sensor(f'u_{j}') for j in JOINTS]
        except KeyError as exc:
            self.fail(f'it lacks {exc}')
        if m.nu != 4 or m.neq != 1 or m.njnt != 3:
            self.fail(f'it has {m.njnt} joints, {m.nu} actuators and {m.neq} equalities; the '
                      'arm has 3 (two hinges and the ball\'s), 4 and 1 (the weld)')
        self.check_links(joints, links, hand)
        if int(m.jnt_type[ball.id]) != mujoco.mjtJoint.mjJNT_FREE:
            self.fail('the joint ball is not a free joint')
        if int(m.eq_type[grip.id]) != mujoco.mjtEq.mjEQ_WELD or \
                int(m.eq_objtype[grip.id]) != mujoco.mjtObj.mjOBJ_BODY or \
                {int(m.eq_obj1id[grip.id]), int(m.eq_obj2id[grip.id])} != \
                {links[1].id, int(m.jnt_bodyid[ball.id])}:
            self.fail('the equality grip is not a weld of the body fore and the ball')
        for (joint, kind), actuator in actuators.items():
            self.check_actuator(actuator, m.joint(joint), kind)
        for joint, sensor in zip(joints, sensors):
            if int(m.sensor_type[sensor.id]) != mujoco.mjtSensor.mjSENS_JOINTACTFRC or \
                    int(m.sensor_objid[sensor.id]) != joint.id:
                self.fail(f'the sensor {m.sensor(sensor.id).name} is not the actuator torque '
                          f'(jointactuatorfrc) of the joint {joint.name}')
        off = [flag.lower() for flag in NEEDED_PHYSICS
               if m.opt.disableflags & int(getattr(mujoco.mjtDisableBit, f'mjDSBL_{flag}'))]
        if off:
            self.fail(f'it disables {", ".join(off)} (option/flag)')

    def check_links(self, joints, links, hand) -> None:
        m, cfg = self.m, self.cfg
        for joint, link, parent in zip(joints, links, (0, links[0].id)):
            if int(m.jnt_type[joint.id]) != self.mujoco.mjtJoint.mjJNT_HINGE or \
                    int(m.jnt_bodyid[joint.id]) != link.id:
                self.fail(f'the joint {joint.name} is not a hinge of the body {link.name}')
            if not np.allclose(m.jnt_axis[joint.id], (0, 0, -1)) or \
                    not np.allclose(m.jnt_pos[joint.id], 0):
                self.fail(f'the joint {joint.name} turns about {m.jnt_axis[joint.id].tolist()} '
                          f'at {m.jnt_pos[joint.id].tolist()}; the arm\'s turn about (0, 0, -1) '
                          'at their bodies\' origins')
            if int(m.body_parentid[link.id]) != parent or \
                    not np.allclose(m.body_quat[link.id], (1, 0, 0, 0)):
                self.fail(f'the body {link.name} is not where the arm has it (the upper arm in '
                          'the world, the forearm in it, neither rotated)')
        if int(m.site_bodyid[hand.id]) != links[1].id:
            self.fail('the site hand is not on the body fore')
        offsets = [m.body_pos[links[0].id], m.body_pos[links[1].id], m.site_pos[hand.id]]
        wanted = [(0.0, 0.0, 0.0)] + [(0.0, length, 0.0) for length in cfg.link_lengths]
        if not np.allclose(offsets, wanted, rtol=0, atol=1e-9):
            self.fail(f'the shoulder, elbow and hand are at {[o.tolist() for o in offsets]}; '
                      f'the model\'s links of {cfg.link_lengths} m put them at {wanted}')
        masses = tuple(float(m.body_mass[link.id]) for link in links)
        if not np.allclose(masses, cfg.masses, rtol=1e-9, atol=0):
            self.fail(f'its links weigh {masses} kg; the model\'s weigh {cfg.masses} kg')

    def check_actuator(self, actuator, joint, kind: str) -> None:
        mujoco, m, i = self.mujoco, self.m, actuator.id
        name = m.actuator(i).name
        if int(m.actuator_trntype[i]) != mujoco.mjtTrn.mjTRN_JOINT or \
                int(m.actuator_trnid[i][0]) != joint.id:
            self.fail(f'the actuator {name} does not drive the joint {joint.name}')
        if not np.allclose(m.actuator_gear[i], (1, 0, 0, 0, 0, 0)) or \
                int(m.actuator_dyntype[i]) != mujoco.mjtDyn.mjDYN_NONE or \
                int(m.actuator_gaintype[i]) != mujoco.mjtGain.mjGAIN_FIXED or \
                int(m.actuator_biastype[i]) != mujoco.mjtBias.mjBIAS_AFFINE or \
                m.actuator_ctrllimited[i] or m.actuator_forcelimited[i]:
            self.fail(f'the actuator {name} is not a plain {"position" if kind == "p" else "velocity"}'
                      ' actuator (gear 1, no dynamics, no control or force limits)')
        bias = m.actuator_biasprm[i][:3]
        if (kind == 'p' and not (bias[1] < 0 and bias[2] == 0)) or \
                (kind == 'v' and not (bias[1] == 0 and bias[2] < 0)):
            self.fail(f'the actuator {name} is not a {"position" if kind == "p" else "velocity"}'
                      ' actuator')
