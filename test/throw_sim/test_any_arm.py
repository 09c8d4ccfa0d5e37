"""Any MuJoCo arm from a robot description (throw_sim/robots, throw_sim/any_arm.py): the
packaged reacher and pusher (Gymnasium's model files), the landing on the floor, and
every bad description refused naming what the model has."""
import dataclasses
import textwrap

import numpy as np
import pytest

from throw_sim import robots
from throw_sim.any_arm import AnyArmEngine, landing
from throw_sim.model import ThrowConfig
from throw_sim.mujoco_engine import MujocoError


def engine(name: str, **robot_fields) -> AnyArmEngine:
    robot = dataclasses.replace(robots.load(name), **robot_fields)
    return AnyArmEngine(ThrowConfig(engine='mujoco', substeps=robot.substeps,
                                    target=robot.target), robot)


@pytest.fixture(scope='module', params=['reacher', 'pusher'])
def arm(request):
    return engine(request.param)


def test_the_packaged_robots_are_listed_and_load():
    assert robots.packaged() == ['arm', 'pusher', 'reacher']
    pusher = robots.load('pusher')
    assert len(pusher.joints) == 7 and pusher.hand == 'tips_arm' and pusher.gravity == 9.81
    assert pusher.model_file.endswith('gymnasium/envs/mujoco/assets/pusher_v5.xml')


def test_every_row_answers_as_the_step_by_step_loop_whatever_its_batch(arm):
    thetas = np.random.default_rng(3).normal(size=(5, arm.joints * 5)) * 200
    got = arm.evaluate(thetas)
    assert np.isfinite(got.rewards).all()
    for i in range(len(thetas)):
        reward, ball = arm.step_by_step(thetas[i])
        assert reward == got.rewards[i] and np.array_equal(ball, got.ball_final[i])
    alone = arm.evaluate(thetas[2:3])
    assert alone.rewards[0] == got.rewards[2]


def test_an_arm_that_does_not_move_drops_the_ball_below_its_hand():
    arm = engine('reacher')  # the fingertip 0.21 m out along x at the start, 1 cm up
    still = arm.evaluate(np.zeros((1, arm.joints * 5)))
    np.testing.assert_allclose(still.ball_final[0], (0.21, 0.0), atol=1e-9)
    throw = arm.rollout(np.random.default_rng(0).normal(size=arm.joints * 5) * 200)
    assert throw.q.shape == (100, 2) and throw.ball.shape == (100, 3)


def test_the_landing_is_the_first_crossing_of_the_floor_after_the_release():
    g = np.array([0.0, 0.0, -10.0])
    # from 1.25 m above the floor at 2 m/s up and 3 m/s along x: 0.5 s up... t = 0.5 + 0.5
    got = landing(np.array([[0.0, 1.0, 1.25]]), np.array([[3.0, 0.0, 5.0]]), g, 0.0)
    t = (5.0 + np.sqrt(25.0 + 2 * 10.0 * 1.25)) / 10.0
    np.testing.assert_allclose(got[0], (3.0 * t, 1.0))
    below = landing(np.array([[0.4, 0.2, -1.0]]), np.array([[3.0, 0.0, 1.0]]), g, 0.0)
    np.testing.assert_array_equal(below[0], (0.4, 0.2))  # released below the floor


def test_the_models_own_joints_not_named_are_held_at_their_start():
    arm = engine('pusher')  # its object's and goal's slides are not the arm's
    thetas = np.random.default_rng(1).normal(size=(2, 35)) * 300
    state, _sensors, diverged = arm._roll(thetas, arm._batch)
    m = arm.model
    held = [1 + m.jnt_qposadr[m.joint(j).id] for j in ('obj_slidex', 'goal_slidey')]
    moved = [1 + m.jnt_qposadr[m.joint(j).id] for j in robots.load('pusher').joints]
    assert not diverged.any()
    assert np.abs(state[:, :, held] - arm.initial[held]).max() < 1e-3
    assert np.abs(state[:, :, moved] - arm.initial[moved]).max() > 0.1


def describe(tmp_path, text: str):
    path = tmp_path / 'robot.yaml'
    path.write_text(textwrap.dedent(text))
    return path


REACHER = 'model: gymnasium:envs/mujoco/assets/reacher.xml\n'


@pytest.mark.parametrize('text, says', [
    (REACHER + 'joints: [joint0, joint9]\nhand: fingertip\n',
     "has no joint 'joint9'; its joints: joint0 (hinge), joint1 (hinge), target_x (slide)"),
    (REACHER + 'joints: [joint0]\nhand: nowhere\n',
     "the hand 'nowhere' is neither a site nor a body of"),
    (REACHER + 'joints: [joint0, joint1]\nhand: fingertip\nstart: [0.0, 3.5]\n',
     "the start 3.5 of the joint 'joint1' is outside its range [-3, 3]"),
    (REACHER + 'joints: [joint0, joint1]\nhand: fingertip\nstart: [0.0]\n',
     'start must be 2 finite numbers, got [0.0]'),
    (REACHER + 'joints: [joint0]\nhand: fingertip\nelbow: 3\n',
     'unknown keys elbow (a description takes model, joints, hand'),
    ('model: x.xml\nhand: h\n', 'missing keys joints'),
    (REACHER + 'joints: [joint0]\nhand: fingertip\nkp: [1, 2, 3]\n',
     'kp must be one gain >= 0 or one a joint (1), got [1, 2, 3]'),
    ('model: gymnasium:envs/mujoco/assets/pusher_v5.xml\njoints: [r_wrist_roll_joint]\n'
     'hand: tips_arm\n', 'has a gravity of [0.0, 0.0, 0.0]: a ball lands on the floor only'),
    ('model: broken.xml\njoints: [a]\nhand: b\n', 'cannot load the MuJoCo model'),
    ('model: [a\n', 'is not YAML'),
])
def test_a_bad_description_is_refused_naming_what_the_model_has(tmp_path, text, says):
    (tmp_path / 'broken.xml').write_text('<mujoco><worldbody><body></mujoco>')
    path = describe(tmp_path, text)
    with pytest.raises((robots.RobotError, MujocoError)) as raised:
        robot = robots.load(str(path))
        AnyArmEngine(ThrowConfig(engine='mujoco', substeps=2), robot)
    assert says in str(raised.value)


def test_a_robot_that_is_neither_packaged_nor_a_file_is_named_so(tmp_path):
    with pytest.raises(robots.RobotError, match="robot 'pusher7' is neither a packaged robot "
                                                r'\(arm, pusher, reacher\)'):
        robots.load('pusher7')
    with pytest.raises(robots.RobotError, match='not a regular file'):
        robots.load(str(tmp_path) + '/')


def test_a_models_meshes_and_includes_are_held_to_the_model_files_rules(tmp_path):
    """A mesh or an included file that is a FIFO is refused before MuJoCo opens it (a
    blocking read would hang the node); so is one over 4 MiB."""
    import os

    (tmp_path / 'arm.xml').write_text(
        '<mujoco><asset><mesh name="m" file="part.stl"/></asset><worldbody><body name="b">'
        '<joint name="j" type="hinge"/><geom type="mesh" mesh="m"/></body></worldbody></mujoco>')
    os.mkfifo(tmp_path / 'part.stl')
    (tmp_path / 'robot.yaml').write_text('model: arm.xml\njoints: [j]\nhand: b\n')
    with pytest.raises(MujocoError, match="the file 'part.stl' named by .* not a regular file"):
        AnyArmEngine(ThrowConfig(engine='mujoco', substeps=2),
                     robots.load(str(tmp_path / 'robot.yaml')))
    os.remove(tmp_path / 'part.stl')
    (tmp_path / 'part.stl').write_bytes(b'\0' * ((4 << 20) + 1))
    with pytest.raises(MujocoError, match='over the 4 MiB a model file may hold'):
        AnyArmEngine(ThrowConfig(engine='mujoco', substeps=2),
                     robots.load(str(tmp_path / 'robot.yaml')))


def test_a_throws_markers_draw_the_models_own_bodies_in_3d():
    """The pusher's geoms (capsules, spheres, cylinders, its table) as markers at their
    poses: every one at a throw's first step, the moving ones at each step after it."""
    from visualization_msgs.msg import Marker

    from throw_sim.messages import rollout_messages, throw_parts
    from throw_sim.shapes import SHAPES_NS

    arm = engine('pusher')
    throw = arm.rollout(np.random.default_rng(4).normal(size=35) * 200)
    _stamps, joints, poses, markers = rollout_messages(throw, 0, arm.cfg.dt, arm.cfg.target)
    assert joints[0].name == list(robots.load('pusher').joints)
    assert poses[-1].pose.position.z == throw.ball[-1, 2] != 0.0
    first = [m for m in markers[0].markers if m.ns == SHAPES_NS]
    later = [m for m in markers[50].markers if m.ns == SHAPES_NS]
    kinds = {m.type for m in first}
    assert {Marker.CYLINDER, Marker.SPHERE, Marker.CUBE} <= kinds  # capsules, the table
    shapes = throw.shapes
    assert len(first) == len(shapes.kinds) and len(later) == int(shapes.moving.sum()) > 10
    table = next(m for m in first if m.type == Marker.CUBE)
    assert table.pose.position.z == -0.325 and table.id not in {m.id for m in later}
    # a moving geom is where MuJoCo has it at that step
    m = arm.model
    d = arm.mujoco.MjData(m)
    d.qpos[:] = np.vstack([arm.initial[None], arm._roll(throw.theta[None], arm._single)[0][
        0, arm.cfg.substeps - 1::arm.cfg.substeps]])[50, 1:1 + m.nq]
    arm.mujoco.mj_kinematics(m, d)
    g = [x for x in range(m.ngeom) if m.geom_group[x] < 3 and m.geom_rgba[x][3] > 0
         and m.geom_bodyid[x] != m.body('ball_throw_ball').id][later[0].id]
    got = later[0].pose.position
    np.testing.assert_allclose((got.x, got.y, got.z), d.geom_xpos[g], atol=1e-12)
    assert throw_parts(markers[50]) is not None  # the throw's own markers are still read


def test_only_the_homeworks_arm_keeps_the_plane_rule(tmp_path):
    from msg_utils.params import ParameterError
    from throw_sim.interface import robot_config

    path = describe(tmp_path, REACHER + 'joints: [joint0, joint1]\nhand: fingertip\nrule: plane\n')
    with pytest.raises(ParameterError, match="rule plane is the homework's arm's own"):
        robot_config(str(path))
    assert robot_config('reacher').robot == 'reacher' and robot_config('arm').robot == ''


def test_a_descriptions_gains_a_joint_drive_each_joint_unless_kp_and_kd_are_given(tmp_path):
    from throw_sim.engines import engine_for
    from throw_sim.interface import robot_config

    path = describe(tmp_path, REACHER + 'joints: [joint0, joint1]\nhand: fingertip\n'
                              'kp: [300.0, 100.0]\nkd: 20.0\n')
    cfg = robot_config(str(path))
    assert cfg.gains == (300.0, 100.0, 20.0, 20.0)
    m = engine_for(cfg).model
    assert [m.actuator(f'{j}_{k}').gainprm[0] for j in ('joint0', 'joint1') for k in 'pv'] == \
        [300.0, 20.0, 100.0, 20.0]
    given = robot_config(str(path), kp=50.0)
    assert given.gains == () and engine_for(given).model.actuator('joint1_p').gainprm[0] == 50.0
    assert robot_config('pusher').gains == ()  # one kp and one kd: the parameters'
    from msg_utils.params import ParameterError

    with pytest.raises(ParameterError, match='gains must be 4 numbers >= 0'):
        robot_config(str(path), gains=[1.0, 2.0])


def test_a_two_joint_robots_throw_is_drawn_in_its_own_view_from_a_bag_too():
    """The reacher's arm has three points, as the homework's; drawn from its markers (what
    throw_replay render has), it is shown at its own scale, not in the homework's view."""
    from throw_sim.messages import rollout_messages, throw_parts
    from throw_sim.model import simulate
    from throw_sim.render import HOMEWORK_VIEW, arm_chain, view_of

    arm = engine('reacher')
    throw = arm.rollout(np.random.default_rng(6).normal(size=10) * 200)
    markers = rollout_messages(throw, 0, arm.cfg.dt, arm.cfg.target)[3]
    seen = np.array([throw_parts(m)[0] for m in markers])
    assert seen.shape == (100, 3, 3)
    for chain in (seen, arm_chain(throw)):
        view = view_of(chain, throw.ball, arm.cfg.target)
        assert view != HOMEWORK_VIEW and view[0][1] - view[0][0] < 1.0
    homework = simulate(np.zeros(10))
    markers = rollout_messages(homework, 0, 0.01, (2.0, 1.0))[3]
    seen = np.array([throw_parts(m)[0] for m in markers])
    assert view_of(seen, homework.ball, (2.0, 1.0)) == HOMEWORK_VIEW
    assert view_of(arm_chain(homework), homework.ball, (2.0, 1.0)) == HOMEWORK_VIEW
