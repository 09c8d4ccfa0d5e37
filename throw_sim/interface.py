"""What other nodes and tools may know of the simulator: its names, its parameter
table, and how its model parameters make a ThrowConfig. One home for each."""
from __future__ import annotations

from msg_utils import qos
from msg_utils.names import NodeNames, Topic
from msg_utils.params import ParameterError, ParamSpec
from throw_contract.evaluate import region_problem
from throw_contract.names import (CONTEXT_REGION, CONTEXT_SIZE, EVALUATE, FINGERPRINT,
                                  MODEL_PARAMETERS, SERVICE_EVENTS, SIMULATOR, THROW_TOPICS)
from throw_sim.model import ENGINES, MAX_BASIS, MAX_JOINTS, ThrowConfig, config_of

NODE = SIMULATOR
# The model being served, as JSON ({"model": its ThrowConfig, "fingerprint": ...}),
# latched and published anew when it changes: what a bag needs to re-simulate any
# rollout it recorded (throw_replay resimulate).
MODEL = Topic('~/model', 'std_msgs/msg/String', qos.FACT)
# The contract's names (throw_contract.names) as this node serves and publishes them.
NAMES = NodeNames(NODE, (*THROW_TOPICS, SERVICE_EVENTS, MODEL), (EVALUATE,))

INTROSPECTION = ('none', 'metadata', 'contents')
INTERFACES = ('service', 'robot')
# A request's context is the target (x, y) of its row.
CONTEXT_LENGTH = 2
# The targets a request may name by default: a box of 3 m x 3 m around the default target.
DEFAULT_CONTEXT_REGION = (0.5, -0.5, 3.5, 2.5)

_DEFAULT = ThrowConfig()

# The parameters that define the model (a learner compares them across simulators).
MODEL_PARAMS = ('engine', 'basis', 'target', 'release_step', 'kp', 'kd', 'dt', 'steps', 'substeps',
                'model_file', 'landing_noise', 'action_noise', 'failure_rate', 'joint_limits',
                'torque_limit', 'robot', 'joints', 'hand', 'start', 'gains')
# Those that only the MuJoCo engine takes: set for another engine, they are refused.
MUJOCO_ONLY = ('substeps', 'model_file', 'robot', 'joints', 'hand', 'start', 'gains')
# What a robot's description gives the node's parameters that are not given at start
# (its model file, joints, hand and start are the model's where those are left empty).
FROM_ROBOT = ('engine', 'kp', 'kd', 'substeps', 'target', CONTEXT_REGION)
# The homework's arm, as its robot is named: today's engine and rule.
HOMEWORK_ROBOTS = ('', 'arm')

PARAMS = (
    ParamSpec('engine', _DEFAULT.engine, 'What computes the throw: hw4, the homework\'s model, '
              'exact; or mujoco, the same DMP and PD controller driving a rigid-body arm in '
              'MuJoCo (read only: set at start).', choices=ENGINES, read_only=True),
    ParamSpec('basis', _DEFAULT.basis, 'Gaussian basis functions of each joint\'s DMP '
              '(docs/task.md): theta holds basis weights a joint, joint-major, so num_params '
              'is 2 x basis (read only: set at start; the homework\'s 5 the default).', 2,
              MAX_BASIS, read_only=True),
    ParamSpec('target', list(_DEFAULT.target), 'Target (x, y) in metres that the ball should hit '
              'at the last step.'),
    ParamSpec('release_step', _DEFAULT.release_step, 'The ball stays in the hand for steps '
              '0 ... release_step (counted from 0) and leaves with the hand\'s state of step '
              'release_step + 1 (51 by default).', 0, 100_000),
    ParamSpec('kp', _DEFAULT.kp, 'Proportional gain of each joint\'s PD controller.', 0.0, 1e9),
    ParamSpec('kd', _DEFAULT.kd, 'Derivative gain of each joint\'s PD controller '
              '(the spec\'s default is 2*sqrt(1400)).', 0.0, 1e9),
    ParamSpec('dt', _DEFAULT.dt, 'Model time step in seconds.', 1e-6, 1.0),
    ParamSpec('steps', _DEFAULT.steps, 'Number of model steps T of a throw.', 3, 100_000),
    ParamSpec('max_batch', 10_000, 'Most parameter vectors one evaluate request may carry.',
              1, 10_000_000),
    ParamSpec('introspection', 'contents', 'Service introspection of ~/evaluate on '
              '~/evaluate/_service_event: none, metadata, or contents (every theta and reward, '
              'so a bag holds the whole run). Applies from the next request when changed.',
              choices=INTROSPECTION),
    ParamSpec('real_time_factor', 0.0, 'Gazebo\'s convention: 0 answers as fast as the machine '
              'allows; r > 0 makes each rollout take steps * dt / r seconds of wall time, one '
              'after the other (publish=true streams each step at that pace), to stand in for an '
              'expensive simulator or a robot.', 0.0, 1e6),
    ParamSpec('num_params', _DEFAULT.num_params, 'Length of one parameter vector (read only, '
              'kept by the node: joints x basis, 2 x basis on the homework\'s arm): what a '
              'learner reads to size its search distribution.', 2, MAX_JOINTS * MAX_BASIS,
              read_only=True),
    ParamSpec('max_publish_batch', 100, 'Most vectors one request with publish=true may carry '
              '(each streams one message per model step on every topic).', 1, 100_000),
    ParamSpec('max_queued_streams', 20, 'Most requests with publish=true waiting to stream or '
              'streaming at once; one beyond is refused with the reason.', 1, 10_000),
    ParamSpec(FINGERPRINT, '', 'The fingerprint of the model being served (read only, '
              'kept by the node): what each answer\'s message carries, over every constant and, '
              'on mujoco, the compiled model (every file it was built from).', read_only=True),
    ParamSpec(MODEL_PARAMETERS, list(MODEL_PARAMS), 'The parameters that define the model '
              'served (read only, kept by the node): what a learner compares across '
              'simulators and records with its run.', read_only=True),
    ParamSpec(CONTEXT_SIZE, CONTEXT_LENGTH, 'Length of one context of a request (read only): '
              'a request\'s contexts are each row\'s own target (x, y), its return and ball_final '
              'those of a simulator whose target it is.', CONTEXT_LENGTH, CONTEXT_LENGTH,
              read_only=True),
    ParamSpec(CONTEXT_REGION, list(DEFAULT_CONTEXT_REGION), 'The targets a request\'s contexts '
              'may name, [x low, y low, x high, y high] in metres; a request naming one outside '
              'is refused with the reason.'),
    ParamSpec('substeps', _DEFAULT.substeps, 'mujoco: physics steps per model step (the physics '
              'timestep is dt / substeps).', 1, 1000),
    ParamSpec('model_file', _DEFAULT.model_file, 'mujoco: the MJCF file of the arm (empty: the '
              'packaged throw_sim/arm.xml).'),
    ParamSpec('robot', '', 'mujoco: the arm, a robot description (docs/robots.md): a '
              'packaged one (arm, reacher, pusher) or a path to a YAML file of one\'s own; '
              'empty or arm: the homework\'s arm (throw_sim/arm.xml). Its values are the '
              'defaults of model_file, joints, hand, start, kp, kd, substeps, target and '
              'context_region (read only: set at start).', read_only=True),
    ParamSpec('joints', [], 'mujoco, a robot: the names of the model\'s hinge or slide joints '
              'that theta drives, in theta\'s order (basis weights a joint; empty: the '
              'robot\'s). Other joints are held at their start (read only).', read_only=True,
              names_list=True),
    ParamSpec('hand', '', 'mujoco, a robot: the site or body the ball is held at and leaves '
              'from (empty: the robot\'s; read only).', read_only=True),
    ParamSpec('start', [], 'mujoco, a robot: the start of each joint (rad or m; empty: the '
              'robot\'s, else the model\'s keyframe home, else its qpos0). Each joint\'s DMP '
              'has its start as its goal (read only).', read_only=True, any_list=True),
    ParamSpec('gains', [], 'mujoco, a robot: the gains of each joint, [kp of each joint, then kd '
              'of each] (empty: kp and kd for every joint; the robot\'s where its description '
              'gives one a joint and kp and kd are not given; read only).', read_only=True,
              any_list=True),
    ParamSpec('interface', 'service', 'How the simulator is reached: service, ~/evaluate '
              '(the contract); or robot, a stand-in for a real arm behind its controller '
              '(docs/robot.md): it follows trajectories on joint_trajectory at '
              'real_time_factor pace and publishes joint_states, ball_landing and ready, for '
              'throw_robot to serve the contract over (read only).', choices=INTERFACES,
              read_only=True),
    ParamSpec('gripper_joint', 'gripper', 'interface robot: the trajectory\'s joint that holds '
              'the ball; the ball leaves at its first step at 0.5 or more (read only).',
              read_only=True, nonempty=True),
    ParamSpec('landing_frame', 'world', 'interface robot: the frame of the landings it '
              'publishes (read only).', read_only=True, nonempty=True),
    ParamSpec('drop_landings', 0, 'interface robot: the next this many throws\' landings are '
              'not published, as a ball tracker misses one.', 0, 1_000_000),
    ParamSpec('stall_throws', 0, 'interface robot: the next this many throws stop halfway: no '
              'joint states after it, no landing, not ready until moved back.', 0, 1_000_000),
    ParamSpec('refuse_ready', 0, 'interface robot: the next this many moves back to the start '
              'end not ready.', 0, 1_000_000),
    ParamSpec('landing_noise', _DEFAULT.landing_noise, 'A robot\'s imperfection: the standard '
              'deviation (m) of a Gaussian scatter of the landing seen, as a camera or a gust '
              'gives; the answer\'s ball_final and return are of the landing seen. Drawn from '
              'each row\'s seed.', 0.0, 10.0),
    ParamSpec('action_noise', _DEFAULT.action_noise, 'A robot\'s imperfection: the standard '
              'deviation (N m) of a Gaussian torque disturbance on each joint at each control '
              'step, through the dynamics. Drawn from each row\'s seed.', 0.0, 1e4),
    ParamSpec('failure_rate', _DEFAULT.failure_rate, 'A robot\'s imperfection: the probability '
              'that a rollout fails for a reason theta does not control (answered failed, '
              'status 1). Drawn from each row\'s seed.', 0.0, 1.0),
    ParamSpec('joint_limits', list(_DEFAULT.joint_limits), 'Safety limits of the joint angles, '
              '[q1 low, q1 high, q2 low, q2 high] in rad (empty: none): a rollout that reaches '
              'one is stopped there and answered failed (status 2) with the joint and the '
              'step.', any_list=True),
    ParamSpec('torque_limit', _DEFAULT.torque_limit, 'Safety limit of each joint\'s torque (N m; '
              '0: none): a rollout whose controller asks more is stopped there and answered '
              'failed (status 3) with the joint and the step.', 0.0, 1e9),
)
assert set(MODEL_PARAMS) <= {spec.name for spec in PARAMS}


def context_region_of(values: dict) -> tuple[float, ...]:
    """The context region of a set of parameter values, or ParameterError."""
    try:
        region = tuple(float(v) for v in values[CONTEXT_REGION])
    except (TypeError, ValueError) as exc:
        raise ParameterError(f'{CONTEXT_REGION} is not a list of numbers: {exc}') from None
    problem = region_problem(region, CONTEXT_LENGTH)
    if problem:
        raise ParameterError(f'{CONTEXT_REGION}: {problem}')
    return region


def config_of_facts(facts) -> ThrowConfig:
    """A model as a record, a checkpoint or a bag keeps it (its ThrowConfig's asdict(),
    through JSON), held to what the simulator takes of its parameters (their types and
    ranges): ValueError naming each problem, so that a file edited by hand cannot make a
    node compute for ever (steps of 10^7) or on a model no simulator serves."""
    if not isinstance(facts, dict):
        raise ValueError(f'a model is a mapping of its constants, got {type(facts).__name__}')
    problems = [spec.check(facts[spec.name]) for spec in PARAMS
                if spec.name in MODEL_PARAMS and spec.name in facts]
    problems = [p for p in problems if p]
    target = facts.get('target', ())
    if not problems and (not isinstance(target, list) or len(target) != 2):
        problems.append(f'target must be [x, y], got {target!r}')
    if not problems:
        try:
            problems = config_of(facts).problems()
        except (TypeError, ValueError) as exc:
            problems = [f'not a model: {exc}']
    if problems:
        raise ValueError('; '.join(problems))
    return config_of(facts)


def robot_fields(values: dict) -> dict:
    """The ThrowConfig fields of a robot other than the homework's arm (none for it): its
    description's name, joints, hand and start, the parameters' where given."""
    name = str(values.get('robot') or '')
    if name in HOMEWORK_ROBOTS:
        for key in ('joints', 'hand', 'start', 'gains'):
            if values.get(key):
                raise ParameterError(f'{key} applies to a robot (-p robot:=pusher, or a '
                                     'description of one\'s own), not to the homework\'s arm')
        return {}
    from throw_sim.robots import RobotError, load

    try:
        robot = load(name)
    except RobotError as exc:
        raise ParameterError(str(exc)) from None
    from throw_sim.robots import PLANE

    if robot.rule == PLANE:
        raise ParameterError(f'{robot.description}: rule {PLANE} is the homework\'s arm\'s own '
                             '(-p robot:=arm); another arm\'s ball lands on its floor (rule floor)')
    imperfect = [k for k in ('landing_noise', 'action_noise', 'failure_rate', 'joint_limits',
                             'torque_limit') if values.get(k)]
    if imperfect:
        raise ParameterError(f'{", ".join(imperfect)}: a robot\'s imperfections apply to the '
                             'homework\'s arm only, not yet to the robot ' + repr(name))
    joints = tuple(values.get('joints') or robot.joints)
    if len(joints) > MAX_JOINTS:
        raise ParameterError(f'joints names {len(joints)} joints; at most {MAX_JOINTS}')
    return {'engine': 'mujoco', 'robot': name, 'joints': joints,
            'hand': str(values.get('hand') or robot.hand),
            'start': tuple(float(v) for v in values.get('start') or robot.start),
            'gains': tuple(float(v) for v in values.get('gains') or ())}


def with_robot_defaults(values: dict, given) -> dict:
    """values with the robot's description in place of each FROM_ROBOT parameter not
    `given` (the homework's arm: values as they are), or ParameterError."""
    name = str(values.get('robot') or '')
    if name in HOMEWORK_ROBOTS:
        return dict(values)
    from throw_sim.robots import RobotError, load

    try:
        robot = load(name)
    except RobotError as exc:
        raise ParameterError(str(exc)) from None
    described = {'engine': 'mujoco', 'target': list(robot.target), CONTEXT_REGION: list(robot.context_region),
                 'kp': robot.kp[0] if len(robot.kp) == 1 else None,
                 'kd': robot.kd[0] if len(robot.kd) == 1 else None,
                 'substeps': robot.substeps}
    out = dict(values)
    joints = len(values.get('joints') or robot.joints)
    if (len(robot.kp) > 1 or len(robot.kd) > 1) and not {'kp', 'kd', 'gains'} & set(given) \
            and len(robot.joints) == joints:
        kp = robot.kp * joints if len(robot.kp) == 1 else robot.kp
        kd = robot.kd * joints if len(robot.kd) == 1 else robot.kd
        out['gains'] = [*kp, *kd]
    for key in FROM_ROBOT:
        value = described[key]
        if key not in given and value not in (None, []):
            out[key] = value
    return out


def config_from(values: dict) -> ThrowConfig:
    """The model of a set of parameter values, or ParameterError naming what is wrong."""
    robot = robot_fields(values)
    try:
        target = tuple(float(v) for v in values['target'])
        if len(target) != 2:
            raise ParameterError(f'target must have 2 entries (x, y), got {len(target)}')
        engine = robot.pop('engine', values.get('engine') or 'hw4')
        cfg = ThrowConfig(target=target, release_step=int(values['release_step']),
                          basis=int(values.get('basis') or _DEFAULT.basis),
                          kp=float(values['kp']), kd=float(values['kd']),
                          dt=float(values['dt']), steps=int(values['steps']), engine=engine,
                          substeps=int(values.get('substeps') or _DEFAULT.substeps),
                          model_file=str(values.get('model_file') or ''),
                          landing_noise=float(values.get('landing_noise') or 0.0),
                          action_noise=float(values.get('action_noise') or 0.0),
                          failure_rate=float(values.get('failure_rate') or 0.0),
                          joint_limits=tuple(float(v) for v in values.get('joint_limits') or ()),
                          torque_limit=float(values.get('torque_limit') or 0.0),
                          **robot)
    except (KeyError, TypeError, ValueError) as exc:
        raise ParameterError(f'not a model: {exc}') from None
    problems = cfg.problems()
    if problems:
        raise ParameterError('; '.join(problems))
    return cfg



def robot_config(robot: str, **values) -> ThrowConfig:
    """The model of a simulator started with -p robot:=<robot> and `values` (its other
    parameters at their defaults), or ParameterError."""
    from msg_utils.params import defaults

    return config_from(with_robot_defaults({**defaults(PARAMS), 'robot': robot, **values},
                                           {'robot', *values}))
