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
the number of threads.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from throw_sim.engines import model_fingerprint
from throw_sim.model import (NUM_BASIS, NUM_JOINTS, Rollout, ThrowConfig, desired_trajectory,
                             forward_kinematics, reward_of)

MODEL_FILE = Path(__file__).resolve().parent / 'arm.xml'
# Rows rolled out at once: the rollout keeps every physics step's state, about 140 kB a
# row at 10 substeps.
CHUNK = 256
JOINTS = ('shoulder', 'elbow')


class MujocoError(ValueError):
    """A model file that cannot be loaded, or is not an arm this engine can drive."""


def model_file_of(cfg: ThrowConfig) -> Path:
    return Path(cfg.model_file) if cfg.model_file else MODEL_FILE


class MujocoEngine:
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
        try:
            text = path.read_bytes()
            self.model = mujoco.MjModel.from_xml_path(str(path))
        except (OSError, ValueError) as exc:
            raise MujocoError(f'cannot load the MuJoCo model {path}: '
                              f'{" ".join(str(exc).split())}') from None
        self.model_hash = hashlib.sha256(text).hexdigest()[:16]
        self.fingerprint = model_fingerprint(cfg, self.model_hash)
        self._check_and_set(cfg)
        self.physics_steps = (cfg.steps - 1) * cfg.substeps
        self.datas = [mujoco.MjData(self.model) for _ in range(threads or os.cpu_count() or 1)]
        self.state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_EQ_ACTIVE
        self.initial = self._initial_state()
        # the DMP's desired angle and velocity for each unit weight, from rest at 0
        self._dmp = desired_trajectory(np.eye(NUM_BASIS), np.zeros(NUM_BASIS), cfg)

    def _check_and_set(self, cfg: ThrowConfig) -> None:
        """Refuse a model file that is not the spec's arm; set the model's gains, timestep
        and gravity from cfg."""
        m, mujoco = self.model, self.mujoco
        try:
            joints = [m.joint(name) for name in JOINTS]
            ball, grip = m.body('ball'), m.equality('grip')
            actuators = [m.actuator(f'{j}_{kind}') for j in JOINTS for kind in ('p', 'v')]
            sensors = [m.sensor(name) for name in ('u_shoulder', 'u_elbow', 'ball')]
            hand = m.site('hand')
        except KeyError as exc:
            raise MujocoError(f'{model_file_of(cfg)} is not the arm this engine drives: it '
                              f'lacks {exc}; see throw_sim/arm.xml') from None
        if [int(j.type[0]) for j in joints] != [mujoco.mjtJoint.mjJNT_HINGE] * 2 or \
                m.nq != 9 or m.nv != 8 or m.nu != 4 or m.neq != 1:
            raise MujocoError(f'{model_file_of(cfg)} is not the arm this engine drives: two '
                              'hinges, a free ball, four actuators and one weld')
        del ball, grip, sensors
        lengths = (float(m.body('fore').pos[1]), float(hand.pos[1]))
        if not np.allclose(lengths, cfg.link_lengths):
            raise MujocoError(f'{model_file_of(cfg)} has links of {lengths} m, the model '
                              f'{cfg.link_lengths} m')
        m.opt.timestep = cfg.dt / cfg.substeps
        m.opt.gravity[:] = (0.0, -cfg.gravity, 0.0)
        for actuator in actuators:
            gain = cfg.kp if actuator.name.endswith('_p') else cfg.kd
            actuator.gainprm[0] = gain
            actuator.biasprm[1 if actuator.name.endswith('_p') else 2] = -gain
        self._qpos = slice(1, 1 + m.nq)
        self._qvel = slice(1 + m.nq, 1 + m.nq + m.nv)

    def _initial_state(self) -> np.ndarray:
        """The arm at the start, at rest, the ball at the hand and the weld on."""
        mujoco, m = self.mujoco, self.model
        d = mujoco.MjData(m)
        d.qpos[:NUM_JOINTS] = self.cfg.start
        mujoco.mj_kinematics(m, d)
        d.qpos[2:5] = d.site('hand').xpos
        d.qpos[5:9] = d.body('fore').xquat
        d.eq_active[:] = 1
        mujoco.mj_forward(m, d)
        state = np.empty(mujoco.mj_stateSize(m, self.state_spec))
        mujoco.mj_getState(m, d, state, self.state_spec)
        return state

    def controls(self, thetas: np.ndarray) -> np.ndarray:
        """(rows, physics steps, 5): the desired angle and velocity of each joint, and the
        weld's activity, held over each control step's substeps.

        The DMP is linear in its weights, so its response to each unit weight is read
        off once (self._dmp) and a row's trajectory is their sum in a fixed order, by
        element-wise operations only: a row's controls do not depend on its batch (a
        matrix product would pick its kernel, and its rounding, by the batch's shape)."""
        cfg = self.cfg
        weights = thetas.reshape(-1, NUM_JOINTS, NUM_BASIS)
        rows, steps = len(weights), cfg.steps - 1
        control = np.empty((rows, steps, 5))
        with np.errstate(over='ignore', invalid='ignore'):
            for j in range(NUM_JOINTS):
                for column, response in ((2 * j, self._dmp[0]), (2 * j + 1, self._dmp[1])):
                    acc = weights[:, j, 0, None] * response[:steps, 0]
                    for i in range(1, NUM_BASIS):
                        acc = acc + weights[:, j, i, None] * response[:steps, i]
                    control[:, :, column] = acc + (cfg.start[j] if column == 2 * j else 0.0)
        control[:, :, 4] = np.arange(steps) <= cfg.release_step
        return np.repeat(control, cfg.substeps, axis=1)

    def _roll(self, thetas: np.ndarray):
        """(states, sensor data) of every physics step of each row."""
        from mujoco import rollout

        rows = len(thetas)
        with np.errstate(over='ignore', invalid='ignore'):
            return rollout.rollout(self.model, self.datas, np.tile(self.initial, (rows, 1)),
                                   self.controls(thetas), control_spec=self.control_spec,
                                   initial_warmstart=np.zeros((rows, self.model.nv)))

    def _torques(self, sensordata: np.ndarray) -> np.ndarray:
        """(rows, steps, 2) torques of each control step (the mean over its substeps), 0
        at the last step."""
        cfg = self.cfg
        rows = len(sensordata)
        u = sensordata[:, :, :2].reshape(rows, cfg.steps - 1, cfg.substeps, 2).mean(axis=2)
        return np.concatenate([u, np.zeros((rows, 1, 2))], axis=1)

    def evaluate(self, thetas) -> tuple[np.ndarray, np.ndarray]:
        """Rewards (B,) and final ball positions (B, 2) of thetas with shape (B, 10)."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        rewards, balls = [], []
        for start in range(0, len(thetas), CHUNK):
            state, sensordata = self._roll(thetas[start:start + CHUNK])
            ball = state[:, -1, self._qpos][:, 2:4]
            rewards.append(reward_of(self._torques(sensordata), ball, self.cfg))
            balls.append(ball)
        return np.concatenate(rewards), np.concatenate(balls)

    def step_by_step(self, theta) -> tuple[float, np.ndarray]:
        """(reward, ball_final) of one theta by a Python loop of mj_step: the reference
        that the batched path is held to (bit for bit), and the baseline it is timed
        against. Each step sets the controls with mj_setState and reads the torques off
        the sensors, as mujoco.rollout does in C."""
        mujoco, m, cfg = self.mujoco, self.model, self.cfg
        d = mujoco.MjData(m)
        control = self.controls(np.asarray(theta, dtype=float).reshape(1, -1))[0]
        torques = np.empty((len(control), 2))
        mujoco.mj_setState(m, d, self.initial, self.state_spec)
        for i, step in enumerate(control):
            mujoco.mj_setState(m, d, step, self.control_spec)
            mujoco.mj_step(m, d)
            torques[i] = d.sensordata[:2]
        ball = d.qpos[2:4].copy()
        return float(reward_of(self._torques(torques[None])[0], ball, cfg)), ball

    def rollout(self, theta) -> Rollout:
        """One throw, every quantity at each control step, in the spec's conventions."""
        cfg = self.cfg
        theta = np.asarray(theta, dtype=float).reshape(1, -1)
        state, sensordata = self._roll(theta)
        at_steps = np.vstack([self.initial[None], state[0, cfg.substeps - 1::cfg.substeps]])
        qpos, qvel = at_steps[:, self._qpos], at_steps[:, self._qvel]
        q, q_dot = qpos[:, :NUM_JOINTS], qvel[:, :NUM_JOINTS]
        u = self._torques(sensordata)[0]
        ball, ball_dot = qpos[:, 2:4], qvel[:, 2:4]
        elbow, hand = forward_kinematics(q, cfg)
        return Rollout(theta=theta.ravel(), time=np.arange(cfg.steps) * cfg.dt, q=q,
                       q_dot=q_dot, u=u, ball=ball, ball_dot=ball_dot,
                       reward=float(reward_of(u, ball[-1], cfg)), elbow=elbow, hand=hand)
