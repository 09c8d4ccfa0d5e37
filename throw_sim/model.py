"""The throwing model of docs/task.md, with no ROS in it.

Two implementations live here:

* the *oracle* (``simulate``): a plain step-by-step loop that mirrors the spec's
  equations line by line, quirks included. It is the reference that every faster
  path is tested against, and it produces the full trajectory for plots and topics;
* ``BatchEvaluator``: an exact, vectorised evaluator of many parameter vectors.
  The DMP, the PD controller and the plant are linear and start at rest at the
  DMP goal, so every joint state up to the release and every control is a linear
  function of that joint's five weights. Those linear maps are computed once by
  running the oracle's own recursions on unit weight vectors; per rollout only the
  release kinematics and the ballistic flight (closed form) remain.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from throw_contract.evaluate import fingerprint_of
from throw_protocols import EvaluatesAtOnce, Evaluated

NUM_JOINTS = 2
# The homework's basis functions per joint, and its theta's length; `basis` sets others.
NUM_BASIS = 5
ENGINES = ('hw4', 'mujoco')
NUM_PARAMS = NUM_JOINTS * NUM_BASIS
MAX_BASIS = 100
# The most joints a robot's theta may drive (an arm has 6 or 7).
MAX_JOINTS = 32
# The best return of the default model (the spec: about -1.598), and a policy that
# reaches it: python -m throw_experiments.optimum (gn polished by BFGS and Nelder-Mead on
# the exact evaluator).
OPTIMUM = -1.5979644
BEST_POLICY = (1.404977, -243.3554, -1028.751, -1416.758, -2743.054,
               1.378229, -167.854, -765.2671, -1060.68, -2065.957)


@dataclass(frozen=True)
class ThrowConfig:
    """Every constant of the model. The defaults are the spec's."""

    target: tuple[float, float] = (2.0, 1.0)
    # The ball stays in the hand for steps k = 0 ... release_step and leaves with
    # the hand's state of step release_step + 1 (the spec's "step 51").
    release_step: int = 50
    kp: float = 1400.0
    kd: float = 2.0 * math.sqrt(1400.0)
    dt: float = 0.01
    steps: int = 100
    start: tuple[float, float] = (-math.pi, 0.0)
    link_lengths: tuple[float, float] = (1.0, 1.0)
    masses: tuple[float, float] = (1.0, 1.0)
    gravity: float = 10.0
    alpha_z: float = 8.0 / 3.0
    alpha: float = 25.0
    beta: float = 25.0 / 4.0
    tau: float = 1.0
    # Gaussian basis functions of each joint's DMP (docs/task.md): theta holds `basis`
    # weights a joint, joint-major.
    basis: int = NUM_BASIS
    control_weight: float = 1e-4
    target_weight: float = 1e4
    # Which physics computes the throw (throw_sim.engines): the equations above, exact
    # ('hw4'), or a rigid-body arm on MuJoCo ('mujoco', with its physics steps per
    # control step and its model file, '' for the packaged one).
    engine: str = 'hw4'
    substeps: int = 10
    model_file: str = ''
    # A robot's imperfections (throw_sim.robot), all off by default: the std of the
    # landing seen (m) and of a torque disturbance on each joint at each control step
    # (N m), the probability that a rollout fails for a reason theta does not control,
    # and limits that stop a rollout: (q1 low, q1 high, q2 low, q2 high) in rad, and
    # |u| in N m (0: none).
    landing_noise: float = 0.0
    action_noise: float = 0.0
    failure_rate: float = 0.0
    joint_limits: tuple = ()
    torque_limit: float = 0.0
    # Another arm than the homework's (throw_sim.robots, throw_sim.any_arm): the robot
    # description it comes from, the joints theta drives in theta's order and the hand
    # the ball leaves from; `start` is then those joints' (empty: the model's).
    robot: str = ''
    joints: tuple = ()
    hand: str = ''
    # a robot's gains a joint, (kp of each joint, then kd of each); empty: kp and kd
    gains: tuple = ()

    @property
    def num_params(self) -> int:
        """The length of theta: `basis` weights for each joint."""
        return (len(self.joints) if self.robot else NUM_JOINTS) * self.basis

    @property
    def noisy(self) -> bool:
        """The same theta can give other returns (a row's seed decides)."""
        return self.landing_noise > 0 or self.action_noise > 0 or self.failure_rate > 0

    @property
    def exact(self) -> bool:
        """No noise, failure or limit: the homework's model."""
        return not self.noisy and not self.joint_limits and not self.torque_limit > 0

    def problems(self) -> list[str]:
        """Human-readable reasons this configuration cannot be simulated (empty if fine)."""
        out = []
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(f.default, str) or f.name == 'joints':
                continue
            values = value if isinstance(value, tuple) else (value,)
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
                out.append(f'{f.name} must be numbers, got {value!r}')
            elif not all(math.isfinite(v) for v in values):
                out.append(f'{f.name} must be finite, got {value!r}')
        if out:
            return out  # the checks below compare numbers
        if self.robot and not (self.joints and all(isinstance(j, str) for j in self.joints)):
            out.append(f'the robot {self.robot!r} needs the names of the joints theta drives, '
                       f'got {list(self.joints)!r}')
        if self.gains and (len(self.gains) != 2 * len(self.joints) or min(self.gains) < 0):
            out.append(f'gains must be {2 * len(self.joints)} numbers >= 0 (kp of each joint, '
                       f'then kd of each), got {list(self.gains)}')
        if self.engine not in ENGINES:
            out.append(f'engine must be one of {", ".join(ENGINES)}, got {self.engine!r}')
        if isinstance(self.basis, bool) or not isinstance(self.basis, int) \
                or not 2 <= self.basis <= MAX_BASIS:
            out.append(f'basis must be a whole number from 2 to {MAX_BASIS}, got {self.basis!r}')
        if not 1 <= self.substeps <= 1000:
            out.append(f'substeps must be 1 to 1000, got {self.substeps}')
        if self.steps < 3:
            out.append(f'steps must be at least 3, got {self.steps}')
        if not 0 <= self.release_step <= self.steps - 2:
            out.append(f'release_step must be in [0, steps - 2] = [0, {self.steps - 2}], '
                       f'got {self.release_step}')
        if not self.dt > 0:
            out.append(f'dt must be positive, got {self.dt}')
        if self.kp < 0 or self.kd < 0:
            out.append(f'gains must be non-negative, got kp={self.kp}, kd={self.kd}')
        if min(self.masses) <= 0:
            out.append(f'masses must be positive, got {self.masses}')
        for name in ('landing_noise', 'action_noise', 'torque_limit'):
            if not getattr(self, name) >= 0:
                out.append(f'{name} must be >= 0, got {getattr(self, name)}')
        if not 0 <= self.failure_rate <= 1:
            out.append(f'failure_rate must be in [0, 1], got {self.failure_rate}')
        limits = self.joint_limits
        if limits and (len(limits) != 4 or not (limits[0] < limits[1] and limits[2] < limits[3])):
            out.append('joint_limits must be empty or (q1 low, q1 high, q2 low, q2 high) with '
                       f'each low below its high, got {list(limits)}')
        return out

    def validated(self) -> 'ThrowConfig':
        problems = self.problems()
        if problems:
            raise ValueError('invalid model configuration: ' + '; '.join(problems))
        return self


def best_return(cfg: ThrowConfig) -> float | None:
    """The best return reachable on a model, where it is known (the homework's)."""
    return OPTIMUM if cfg == ThrowConfig() else None


def config_of(facts: dict) -> ThrowConfig:
    """The ThrowConfig of its asdict() read back from JSON (lists become tuples), or of a
    simulator's model parameters; a constant it predates keeps its default, and so do a
    robot's (its joints, hand and start) on the homework's arm, whose simulator declares
    them empty."""
    names = {f.name for f in fields(ThrowConfig)}
    if not facts.get('robot'):
        names -= {'joints', 'hand', 'gains'} | ({'start'} if facts.get('start') in ([], ())
                                                 else set())
    return ThrowConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in facts.items()
                          if k in names})


# Constants added after fingerprints were first given out, and their defaults: at the
# default a constant is left out of the fingerprint, so a model that predates it keeps
# its fingerprint (and its checkpoints and bags theirs).
LATER_CONSTANTS = {'basis': NUM_BASIS, 'robot': '', 'joints': (), 'hand': '', 'gains': ()}


def model_fingerprint(cfg: ThrowConfig, extra: str = '') -> str:
    """What a successful evaluate answer carries in `message`: the model that computed
    it (its every constant, and what else identifies it, such as a compiled model's hash)."""
    shown = ', '.join(f'{f.name}={getattr(cfg, f.name)!r}' for f in fields(cfg)
                      if not (f.name in LATER_CONSTANTS
                              and getattr(cfg, f.name) == LATER_CONSTANTS[f.name]))
    return fingerprint_of(f'{type(cfg).__qualname__}({shown})' + extra)  # as repr() shows it


# ----------------------------------------------------------------------------
# The oracle: the spec's equations, one step at a time.
# ----------------------------------------------------------------------------

def dmp_phase(cfg: ThrowConfig) -> np.ndarray:
    """x_0 = 1, x_{k+1} = x_k - alpha_z * x_k * tau * dt, for k = 0 ... steps-1."""
    x = np.empty(cfg.steps)
    x[0] = 1.0
    for k in range(cfg.steps - 1):
        x[k + 1] = x[k] - cfg.alpha_z * x[k] * cfg.tau * cfg.dt
    return x


def dmp_basis(cfg: ThrowConfig) -> tuple[np.ndarray, np.ndarray]:
    """Centres c_i = exp(-alpha_z i / (B - 1)) and widths h_i (h_{B-1} = h_{B-2}, the
    spec's quirk), B = cfg.basis."""
    count = cfg.basis
    centres = np.exp(-cfg.alpha_z * np.arange(count) / (count - 1))
    widths = np.empty(count)
    for i in range(count - 1):
        widths[i] = 0.5 / (0.65 * (centres[i + 1] - centres[i]) ** 2)
    widths[-1] = widths[-2]
    return centres, widths


def dmp_forcing(weights: np.ndarray, x: float, cfg: ThrowConfig) -> np.ndarray:
    """f_j(x) = x * sum_i w_{j,i} psi_i(x) / sum_i psi_i(x), for each row j of weights."""
    centres, widths = dmp_basis(cfg)
    psi = np.exp(-widths * (x - centres) ** 2)
    return x * (weights @ psi) / psi.sum()


def desired_trajectory(weights: np.ndarray, start: np.ndarray, cfg: ThrowConfig):
    """The DMP's desired angles and velocities, shape (steps, J), for J rows of weights.

    The goal is the start, as in the spec. Rows are independent, so this also
    runs on unit weight vectors to read off the DMP's linear map.
    """
    weights = np.atleast_2d(weights)
    x = dmp_phase(cfg)
    goal = np.asarray(start, dtype=float)
    qd = np.empty((cfg.steps, weights.shape[0]))
    qd_dot = np.empty_like(qd)
    qd[0], qd_dot[0] = goal, 0.0
    for k in range(cfg.steps - 1):
        qd_ddot = cfg.tau ** 2 * (cfg.alpha * (cfg.beta * (goal - qd[k]) - qd_dot[k] / cfg.tau)
                                  + dmp_forcing(weights, x[k], cfg))
        qd_dot[k + 1] = qd_dot[k] + qd_ddot * cfg.dt
        qd[k + 1] = qd[k] + qd_dot[k + 1] * cfg.dt
    return qd, qd_dot


def track(qd: np.ndarray, qd_dot: np.ndarray, start: np.ndarray, mass, cfg: ThrowConfig,
          disturbance: np.ndarray | None = None):
    """PD control of unit-free double integrators along (qd, qd_dot), with an external
    torque `disturbance` (steps - 1, J) added to the controller's at each step.

    Returns q, q_dot and u (the controller's torque), each (steps, J); u at the last
    step is 0.
    """
    q = np.empty_like(qd)
    q_dot = np.empty_like(qd)
    u = np.zeros_like(qd)
    q[0], q_dot[0] = start, 0.0
    for k in range(cfg.steps - 1):
        u[k] = cfg.kp * (qd[k] - q[k]) + cfg.kd * (qd_dot[k] - q_dot[k])
        applied = u[k] if disturbance is None else u[k] + disturbance[k]
        q_dot[k + 1] = q_dot[k] + (applied / mass) * cfg.dt
        q[k + 1] = q[k] + q_dot[k + 1] * cfg.dt
    return q, q_dot, u


def forward_kinematics(q: np.ndarray, cfg: ThrowConfig) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and hand positions for angles q[..., 0:2], measured from the +y axis."""
    l1, l2 = cfg.link_lengths
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    elbow = np.stack([l1 * np.sin(q1), l1 * np.cos(q1)], axis=-1)
    hand = elbow + np.stack([l2 * np.sin(q12), l2 * np.cos(q12)], axis=-1)
    return elbow, hand


def hand_jacobian(q: np.ndarray, cfg: ThrowConfig) -> np.ndarray:
    """d(hand)/dq, shape (..., 2, 2)."""
    l1, l2 = cfg.link_lengths
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    return np.stack([
        np.stack([l1 * np.cos(q1) + l2 * np.cos(q12), l2 * np.cos(q12)], axis=-1),
        np.stack([-l1 * np.sin(q1) - l2 * np.sin(q12), -l2 * np.sin(q12)], axis=-1),
    ], axis=-2)


def ball_trajectory(q: np.ndarray, q_dot: np.ndarray, cfg: ThrowConfig):
    """The ball: in the hand up to the release, then in flight with the spec's Euler quirk."""
    ball = np.empty((cfg.steps, 2))
    ball_dot = np.empty((cfg.steps, 2))
    ball[0] = forward_kinematics(q[0], cfg)[1]
    ball_dot[0] = 0.0
    for k in range(cfg.steps - 1):
        if k <= cfg.release_step:
            ball[k + 1] = forward_kinematics(q[k + 1], cfg)[1]
            ball_dot[k + 1] = hand_jacobian(q[k + 1], cfg) @ q_dot[k + 1]
        else:
            ball_dot[k + 1] = ball_dot[k] - np.array([0.0, cfg.gravity * cfg.dt])
            ball[k + 1] = ball[k] + ball_dot[k] * cfg.dt  # velocity of step k, not k+1
    return ball, ball_dot


def reward_of(u: np.ndarray, ball_final: np.ndarray, cfg: ThrowConfig, targets=None):
    """R = -w_u sum u^2 - w_x ||target - b_final||^2, with NaN (from overflow) as -inf;
    targets (B, 2), where given, are the rows' own (a request's contexts), else cfg's."""
    with np.errstate(over='ignore', invalid='ignore'):
        miss = np.asarray(cfg.target if targets is None else targets, dtype=float) - ball_final
        r = (-cfg.control_weight * np.sum(u ** 2, axis=(-2, -1))
             - cfg.target_weight * np.sum(miss ** 2, axis=-1))
    return np.where(np.isnan(r), -np.inf, r)


@dataclass
class Rollout:
    """One throw, every quantity per model step (arrays of length ``steps``)."""

    theta: np.ndarray
    time: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    u: np.ndarray
    ball: np.ndarray
    ball_dot: np.ndarray
    reward: float
    elbow: np.ndarray = field(repr=False, default=None)
    hand: np.ndarray = field(repr=False, default=None)
    # On a robot's model (throw_sim.robot): the landing seen, the row's status and why
    status: int = 0
    why: str = ''
    landing: np.ndarray = field(repr=False, default=None)
    # Another arm than the homework's (throw_sim.any_arm): its joints' names, the points
    # its drawing joins at each step (steps, n, 3: each joint's anchor, then the hand),
    # and the floor's height, where the target is.
    joint_names: tuple = ()
    chain: np.ndarray = field(repr=False, default=None)
    floor: float = 0.0
    # its model's own bodies at each step, as they are drawn (throw_sim.shapes.Shapes)
    shapes: object = field(repr=False, default=None)

    @property
    def stopped_at(self) -> int | None:
        """The step of a safety stop, if there was one (the throw streams up to it)."""
        import re

        found = re.match(r'safety stop at step (\d+)', self.why)
        return int(found[1]) if found else None


def simulate(theta, cfg: ThrowConfig = ThrowConfig(), seed: int | None = None,
             target=None) -> Rollout:
    """The oracle: one rollout of the spec's model, step by step; on a robot's model
    (noise, failures or limits), with what the row's seed draws (throw_sim.robot); its
    return is of `target` (x, y) where given, else of cfg.target."""
    from throw_sim import robot

    theta = np.asarray(theta, dtype=float).reshape(NUM_JOINTS, cfg.basis)
    start = np.asarray(cfg.start, dtype=float)
    drawn = robot.draws(cfg, None if seed is None else [seed], 1) if not cfg.exact else None
    with np.errstate(over='ignore', invalid='ignore'):
        qd, qd_dot = desired_trajectory(theta, start, cfg)
        q, q_dot, u = track(qd, qd_dot, start, np.asarray(cfg.masses), cfg,
                            None if drawn is None or drawn.disturbance is None
                            else drawn.disturbance[0])
        ball, ball_dot = ball_trajectory(q, q_dot, cfg)
        elbow, hand = forward_kinematics(q, cfg)
    targets = None if target is None else np.asarray(target, dtype=float).reshape(1, 2)
    reward = float(reward_of(u, ball[-1], cfg, None if targets is None else targets[0]))
    status, why, landing = 0, '', ball[-1]
    if drawn is not None:
        control = np.sum(u ** 2)
        rewards, seen, statuses, whys = robot.outcome(cfg, drawn, np.array([control]),
                                                      ball[-1][None], q[None], u[None],
                                                      targets=targets)
        reward, landing, status, why = float(rewards[0]), seen[0], int(statuses[0]), whys[0]
    return Rollout(theta=theta.ravel(), time=np.arange(cfg.steps) * cfg.dt, q=q, q_dot=q_dot,
                   u=u, ball=ball, ball_dot=ball_dot, reward=reward, elbow=elbow, hand=hand,
                   status=status, why=why, landing=landing)


# ----------------------------------------------------------------------------
# The fast path.
# ----------------------------------------------------------------------------

class BatchEvaluator(EvaluatesAtOnce):
    """Exact rewards and final ball positions of many parameter vectors at once (an
    Evaluator of throw_protocols, in this process).

    Each row is computed by the same fixed sequence of element-wise operations
    whatever the batch size, so a vector's result does not depend on the batch
    it arrives in (no BLAS kernel selection by shape). On a robot's model (noise,
    failures, limits: throw_sim.robot) each row's draws come from its seed, and the
    torque disturbance's response is added to the weights' paths (the loop is linear),
    so the rows still do not depend on each other.
    """

    def __init__(self, cfg: ThrowConfig = ThrowConfig()):
        self.cfg = cfg.validated()
        release = cfg.release_step + 1
        self._flight_steps = cfg.steps - 1 - release
        # Per joint, a (5, 7) map from its weights to: angle offset and velocity at
        # the release, and the 5 entries of R w with U = QR, so sum_k u_k^2 = |R w|^2
        # (a sum of squares: no cancellation, unlike w^T U^T U w).
        self._maps = []
        # On a robot's model, per joint: each weight's angle, velocity and torque at
        # every step.
        self._paths = []
        unit = np.eye(cfg.basis)
        zero = np.zeros(cfg.basis)
        for j in range(NUM_JOINTS):
            qd, qd_dot = desired_trajectory(unit, zero, cfg)
            q, q_dot, u = track(qd, qd_dot, zero, cfg.masses[j], cfg)
            r = np.linalg.qr(u, mode='r')
            self._maps.append(np.column_stack([q[release], q_dot[release], r.T]))
            if not cfg.exact:
                self._paths.append((q.T, q_dot.T, u.T))
        self._start = np.asarray(cfg.start, dtype=float)

    def evaluate(self, thetas, seeds=None, targets=None) -> Evaluated:
        """Rewards (B,) and final ball positions (B, 2) of thetas with shape (B, 10), and
        each row's status; `seeds` (B,) are the rows' on a robot's model, `targets` (B, 2)
        the rows' own targets (None: cfg.target for every row)."""
        thetas = np.asarray(thetas, dtype=float).reshape(-1, NUM_JOINTS, self.cfg.basis)
        if self.cfg.exact:
            return Evaluated(*self._exact(thetas, targets))
        return self._robot(thetas, seeds, targets)

    def _landing(self, q1, q12, v1, v2) -> np.ndarray:
        """The ball at the last step, from the release's angles (q1, q1 + q2) and
        joint velocities: the flight in closed form."""
        cfg = self.cfg
        l1, l2 = cfg.link_lengths
        s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
        n = self._flight_steps
        bx = (l1 * s1 + l2 * s12) + n * cfg.dt * ((l1 * c1 + l2 * c12) * v1 + l2 * c12 * v2)
        by = ((l1 * c1 + l2 * c12) + n * cfg.dt * (-(l1 * s1 + l2 * s12) * v1 - l2 * s12 * v2)
              - cfg.gravity * cfg.dt * cfg.dt * (n * (n - 1) / 2))
        return np.column_stack([bx, by])

    def _exact(self, thetas, targets=None) -> tuple[np.ndarray, np.ndarray]:
        from throw_sim.robot import returns_of

        control, ball = self._effort_and_landing(thetas)
        return returns_of(self.cfg, control, ball, targets), ball

    def _effort_and_landing(self, thetas) -> tuple[np.ndarray, np.ndarray]:
        """Each row's sum of squared torques and its landing, with no disturbance."""
        with np.errstate(over='ignore', invalid='ignore'):
            features = []
            for j, m in enumerate(self._maps):
                acc = thetas[:, j, 0, None] * m[0]
                for i in range(1, self.cfg.basis):
                    acc = acc + thetas[:, j, i, None] * m[i]
                features.append(acc)
            q1 = self._start[0] + features[0][:, 0]
            q12 = q1 + (self._start[1] + features[1][:, 0])
            v1, v2 = features[0][:, 1], features[1][:, 1]
            control = np.sum(features[0][:, 2:] ** 2, axis=1) + np.sum(features[1][:, 2:] ** 2, axis=1)
            return control, self._landing(q1, q12, v1, v2)

    def _robot(self, thetas, seeds, targets=None) -> Evaluated:
        """The rows on a robot's model. Without a torque disturbance their effort and
        landing are the exact model's (so a row that no limit stops is answered as
        there); with one, every step's angles and torques, the disturbance's response
        added."""
        from throw_sim import robot

        cfg = self.cfg
        drawn = robot.draws(cfg, seeds, len(thetas))
        limited = bool(cfg.joint_limits) or cfg.torque_limit > 0
        if drawn.disturbance is None and not limited:
            control, ball = self._effort_and_landing(thetas)
            return Evaluated(*robot.outcome(cfg, drawn, control, ball, targets=targets))
        # the angles of every step only where a joint limit needs them: else the release's
        q, at_release, u, v = self._trajectories(thetas, drawn.disturbance, bool(cfg.joint_limits))
        if drawn.disturbance is None:
            control, ball = self._effort_and_landing(thetas)
        else:
            with np.errstate(over='ignore', invalid='ignore'):
                control = np.sum(u[:, :, 0] ** 2, axis=1) + np.sum(u[:, :, 1] ** 2, axis=1)
                ball = self._landing(at_release[:, 0], at_release[:, 0] + at_release[:, 1],
                                     v[:, 0], v[:, 1])
        return Evaluated(*robot.outcome(cfg, drawn, control, ball, q, u, targets=targets))

    def _response(self, disturbance, every_angle=True):
        """What a torque disturbance (B, steps - 1, J) alone adds to each row's path, the
        loop being linear (reference and start 0): the angles of every step (B, steps, J)
        (every_angle) or of the release (B, J), the velocities at the release (B, J),
        and the controller torques of every step (B, steps, J). Stepped as track()
        steps, every row and joint at once (each element by the same operations as a
        joint alone: the numbers do not depend on the batch)."""
        cfg = self.cfg
        release, rows = cfg.release_step + 1, len(disturbance)
        # not broadcast over the joints: numpy's inner loops of 2 are slow
        masses = np.tile(np.asarray(cfg.masses, dtype=float), (rows, 1))
        # step-major, so that each step's rows and joints are one contiguous block
        pushed = swap_rows_and_steps(disturbance)
        shape = (cfg.steps, rows, NUM_JOINTS)
        eu = np.zeros(shape)
        # the angles and velocities of two steps at a time, unless every step's is asked
        eq = np.zeros(shape if every_angle else (2,) + shape[1:])
        ev = np.zeros((2,) + shape[1:])
        q_release, v_release = np.empty(shape[1:]), np.empty(shape[1:])
        # each step's operations into buffers made once (a step's arrays are small, so
        # their allocation costs as much as their arithmetic); kp * -e is e * -kp to the
        # bit, a negation being exact
        damp, push, gain, drag = np.empty(shape[1:]), np.empty(shape[1:]), -cfg.kp, -cfg.kd
        for k in range(cfg.steps - 1):
            q_now, q_next = (eq[k], eq[k + 1]) if every_angle else (eq[k % 2], eq[1 - k % 2])
            v_now, v_next = ev[k % 2], ev[1 - k % 2]
            np.multiply(q_now, gain, out=eu[k])
            np.multiply(v_now, drag, out=damp)
            np.add(eu[k], damp, out=eu[k])
            np.add(eu[k], pushed[k], out=push)
            np.divide(push, masses, out=push)
            np.multiply(push, cfg.dt, out=push)
            np.add(v_now, push, out=v_next)
            np.multiply(v_next, cfg.dt, out=damp)
            np.add(q_now, damp, out=q_next)
            if k + 1 == release:
                q_release[:], v_release[:] = q_next, v_next
        angles = swap_rows_and_steps(eq) if every_angle else q_release
        return angles, v_release, swap_rows_and_steps(eu)

    def _trajectories(self, thetas, disturbance, every_angle=True):
        """(angles of every step (B, steps, 2), None unless every_angle), (angles at the
        release (B, 2)), (torques of every step (B, steps, 2)) and (joint velocities at
        the release (B, 2)) of each row under its disturbance (None: none); the release's
        angles by the same operations either way."""
        cfg, rows = self.cfg, len(thetas)
        release, steps = cfg.release_step + 1, cfg.steps
        q = np.empty((rows, steps, NUM_JOINTS)) if every_angle else None
        u = np.empty((rows, steps, NUM_JOINTS))
        at_release, v = np.empty((rows, NUM_JOINTS)), np.empty((rows, NUM_JOINTS))
        at = slice(None) if every_angle else release
        with np.errstate(over='ignore', invalid='ignore'):
            if disturbance is not None:
                eq, ev, eu = self._response(disturbance, every_angle)
            for j, (q_of, v_of, u_of) in enumerate(self._paths):
                weight = thetas[:, j, 0, None] if every_angle else thetas[:, j, 0]
                qj, vj, uj = weight * q_of[0, at], thetas[:, j, 0] * v_of[0, release], \
                    thetas[:, j, 0, None] * u_of[0]
                for i in range(1, self.cfg.basis):
                    weight = thetas[:, j, i, None] if every_angle else thetas[:, j, i]
                    qj = qj + weight * q_of[i, at]
                    vj = vj + thetas[:, j, i] * v_of[i, release]
                    uj = uj + thetas[:, j, i, None] * u_of[i]
                if disturbance is not None:
                    qj, uj, vj = qj + (eq[:, :, j] if every_angle else eq[:, j]), \
                        uj + eu[:, :, j], vj + ev[:, j]
                uj[:, -1] = 0.0  # no control at the last step
                qj = qj + self._start[j]
                if every_angle:
                    q[:, :, j] = qj
                at_release[:, j] = qj[:, release] if every_angle else qj
                u[:, :, j], v[:, j] = uj, vj
        return q, at_release, u, v


def swap_rows_and_steps(a: np.ndarray) -> np.ndarray:
    """A contiguous copy of a (n, m, 2) array as (m, n, 2): each pair moved as one
    complex number, since numpy copies a transposed array whose last axis is 2 long
    several times slower."""
    n, m = a.shape[:2]
    pairs = np.ascontiguousarray(a).view(np.complex128).reshape(n, m)
    return np.ascontiguousarray(pairs.T).view(np.float64).reshape(m, n, 2)
