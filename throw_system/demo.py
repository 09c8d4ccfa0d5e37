"""`make demo`: simulator, recorder and learner as three ROS 2 processes over DDS.

This is what launch/demo.launch.py does on a ROS 2 install, for the PyPI platform
that has no `launch`; keep the two in step. The learner's parameters are checked
before any process starts; the recorder is subscribed before the learner learns,
so the bag holds the whole run. Extra arguments are learner parameters, e.g.
    python -m throw_system.demo -p algorithm:=pg -p pg.alpha:=0.4

Exit codes: 0 when the run ended and its results were written, 1 when a node failed
or was killed, 2 for bad arguments.
"""
from __future__ import annotations

import argparse
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from msg_utils.discovery import (SERVER_VARIABLE, DiscoveryServer, see_the_whole_graph,
                                 server_list_problem)
from msg_utils.follow import HEARS
from msg_utils.node_main import EXIT_BAD_PARAMETERS, EXIT_FAILED, EXIT_OK
from msg_utils.params import defaults, parse_override, plain_name_problem
from throw_bag.record_node import NODE as RECORDER
from throw_learner.interface import PARAMS as LEARNER_PARAMS
from throw_learner.interface import algorithm_from, with_flat_names
from throw_learner.run_folder import RESULT_FILE, default_run_name, discard_if_empty, numbered, take_folder
from throw_contract.names import EVALUATE, FINGERPRINT
from throw_sim.interface import NAMES as SIM
from throw_sim.interface import PARAMS as SIM_PARAMS
from throw_sim.interface import config_from as sim_config_from
from throw_sim.interface import with_robot_defaults
from throw_sim.model import ENGINES, NUM_PARAMS
from throw_system.processes import MissingExecutable, NodeProcess, executable
from throw_viz.viz_node import NODE as VIZ
from throw_viz.viz_node import PORT as VIZ_PORT
from throw_viz.viz_node import VIEWERS



# --contextual: cgn over the region 1 m x 1 m around the default target, and the targets
# the served policy then throws at: none of them one of its 4 x 4 anchors.
CONTEXTUAL_RUN = {'algorithm': 'cgn', 'num_samples': 3, 'region': [1.5, 0.5, 2.5, 1.5],
                  'max_iterations': 40, 'tolerance': 0.0}
HELD_OUT = ('1.62,0.71', '2.13,0.87', '2.38,1.29', '1.87,1.42')
# --robots: the stand-ins' pace (a throw of 1 s in 20 ms), and the adapters' timing at it
ROBOT_PACE = 50.0
ROBOT_TIMING = {'start_delay': 0.02, 'return_time': 0.5}


class DemoError(RuntimeError):
    """A demo that cannot go on; the text is the whole story."""


class DemoInterrupted(Exception):
    """Ctrl-C or SIGTERM before the learner started: nothing was run."""


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='make demo ARGS=...', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('-p', dest='params', action='append', default=[], metavar='NAME:=VALUE',
                        help='a throw_learner parameter (repeatable)')
    parser.add_argument('--results', default='results', help='results folder (default results)')
    parser.add_argument('--bags', default='bags', help='bag folder (default bags)')
    parser.add_argument('--no-record', action='store_true', help='run without the recorder')
    parser.add_argument('--sims', type=int, default=1, metavar='N',
                        help='simulators to fan each batch out over: one in the root namespace, '
                             'the others in /sim_1 ... (default 1)')
    parser.add_argument('--sim', dest='sim_params', action='append', default=[],
                        metavar='NAME:=VALUE', help='a throw_sim parameter of every simulator '
                        '(repeatable), e.g. --sim landing_noise:=0.01 for a robot\'s noise')
    parser.add_argument('--engine', choices=ENGINES, default='hw4',
                        help='what the simulators compute the throw with: hw4, the homework\'s '
                             'model (default), or mujoco')
    parser.add_argument('--robot', default='', metavar='NAME',
                        help='another arm than the homework\'s, on mujoco: a packaged robot '
                             '(reacher, pusher; docs/robots.md) or a description file; the '
                             'learner is then cmaes unless -p algorithm:= says otherwise')
    parser.add_argument('--robots', type=int, default=0, metavar='N',
                        help='learn on N robot stand-ins (throw_sim -p interface:=robot), each '
                             'behind its throw_robot adapter, in /robot_0 ...: every throw a '
                             'trajectory, joint states and a landing (docs/robot.md); the '
                             'learner is then gn unless -p algorithm:= says otherwise')
    parser.add_argument('--robot-pace', type=float, default=ROBOT_PACE, metavar='R',
                        help=f'with --robots: the stand-ins\' real_time_factor (default '
                             f'{ROBOT_PACE:g}; 1 is a real arm\'s pace)')
    parser.add_argument('--network', action='store_true',
                        help='let nodes on other hosts of the subnet join (default: this host '
                             'only)')
    parser.add_argument('--discovery-server', action='store_true',
                        help='start a Fast DDS discovery server (fastdds discovery) on this host '
                             'and run every node as its client, as a fleet does')
    parser.add_argument('--live', action='store_true',
                        help='also start throw_viz, the live view for the Foxglove app')
    parser.add_argument('--live-port', type=int, default=VIZ_PORT, metavar='PORT',
                        help=f'its WebSocket port (default {VIZ_PORT})')
    parser.add_argument('--wait-for-viewer', action='store_true',
                        help='with --live: start the run once a viewer has subscribed to '
                             'something, so that it sees every iteration')
    parser.add_argument('--contextual', action='store_true',
                        help='learn one policy for every target of a 1 m x 1 m region (cgn), '
                             'then serve it (throw_policy) and throw at targets it never '
                             'trained on, printing each landing error')
    parser.add_argument('--compression', default='none', choices=('none', 'zstd', 'lz4'),
                        help='MCAP chunk compression of the bag (default none, as rosbag2)')
    return checked_args(parser, parser.parse_args(argv))


def checked_args(parser, args):
    """args, once each holds (parser.error, exit 2, for one that does not)."""
    if not 1 <= args.sims <= 64:
        parser.error(f'--sims must be 1 to 64, got {args.sims}')
    if not 0 <= args.robots <= 16 or (args.robots and args.sims > 1):
        parser.error(f'--robots must be 1 to 16 (without --sims), got {args.robots}')
    if not 0.01 <= args.robot_pace <= 1000:
        parser.error(f'--robot-pace must be 0.01 to 1000, got {args.robot_pace}')
    if not 1 <= args.live_port <= 65535:
        parser.error(f'--live-port must be 1 to 65535, got {args.live_port}')
    if args.wait_for_viewer and not args.live:
        parser.error('--wait-for-viewer goes with --live')
    for p in args.params + args.sim_params:
        if ':=' not in p:
            parser.error(f'parameter {p!r} is not of the form NAME:=VALUE')
    return args


def checked_learner_params(texts: list[str]) -> dict:
    """The learner's -p overrides as given, once they pass the learner's own table and
    algorithm factory (so a bad value fails here, before any process or bag exists)."""
    specs = {spec.name: spec for spec in LEARNER_PARAMS}
    given = dict(p.split(':=', 1) for p in texts)
    values = defaults(LEARNER_PARAMS)
    for name, text in given.items():
        if name not in specs:
            raise DemoError(f'unknown throw_learner parameter {name!r} '
                            f'(it takes: {", ".join(specs)})')
        value = parse_override(text)
        problem = specs[name].check(value)
        if name == 'serve' and value is True:
            problem = ('serve:=true makes the learner an action server that waits for goals; '
                       'the demo runs one learning run (start throw_learner --ros-args -p '
                       'serve:=true yourself to serve goals)')
        if problem:
            raise DemoError(problem)
        values[name] = specs[name].value_of(value)
    try:
        algorithm_from(with_flat_names(values, given)[0], NUM_PARAMS)
    except ValueError as exc:
        raise DemoError(str(exc)) from None
    return given


def learner_overrides(args) -> dict:
    """The learner's parameters: -p's, over what --contextual, --robot (on mujoco) and
    --robots choose."""
    overrides = checked_learner_params(args.params)
    if args.contextual:
        overrides = {**CONTEXTUAL_RUN, **overrides}
    if args.robot:
        args.engine = 'mujoco'
        overrides = {'algorithm': 'cmaes', **overrides}
    if args.robots:
        overrides = {'algorithm': 'gn', **overrides}
    return overrides


def checked_sim_params(texts: list[str], engine: str, robot: str = '') -> dict:
    """The simulators' --sim overrides as values (and --robot's), once they pass the
    simulator's table and make a model (so a bad one fails here, before any process
    starts)."""
    specs = {spec.name: spec for spec in SIM_PARAMS}
    values = {**defaults(SIM_PARAMS), 'engine': engine}
    given = {'robot': robot} if robot else {}
    values.update(given)
    for name, text in (p.split(':=', 1) for p in texts):
        if name not in specs or name in ('engine', FINGERPRINT):
            raise DemoError(f'--sim: {name!r} is not a throw_sim parameter the demo sets (it '
                            f'takes: {", ".join(s for s in specs if s not in ("engine", FINGERPRINT))})')
        value = specs[name].value_of(parse_override(text))
        problem = specs[name].check(value)
        if problem:
            raise DemoError(f'--sim: {problem}')
        values[name] = given[name] = value
    try:
        sim_config_from(with_robot_defaults(values, {*given, 'engine'}))
    except ValueError as exc:
        raise DemoError(f'--sim: {exc}' if not robot else f'--robot {robot}: {exc}') from None
    return given


def claim_domain() -> tuple[int, object]:
    """The ROS domain this demo runs in, held with a lock for its lifetime.

    Two demos in one domain would answer each other's requests and record each
    other's messages. A demo takes ROS_DOMAIN_ID (0 if unset); if another demo holds
    it, an unset ROS_DOMAIN_ID moves this one to the next free domain, a set one is
    an error.
    """
    wanted = os.environ.get('ROS_DOMAIN_ID', '')
    if wanted and not (wanted.isdigit() and 0 <= int(wanted) <= 232):
        raise DemoError(f'ROS_DOMAIN_ID must be an integer in [0, 232], got {wanted!r}')
    candidates = [int(wanted)] if wanted else list(range(0, 101))
    for domain in candidates:
        lock = open(Path(tempfile.gettempdir()) / f'ball_throw-demo-domain{domain}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return domain, lock
        except OSError:
            lock.close()
    raise DemoError(f'another ball_throw demo is running in ROS_DOMAIN_ID={wanted}; '
                    'wait for it, or run this one with another ROS_DOMAIN_ID'
                    if wanted else 'every ROS domain 0..100 has a ball_throw demo running')


def reserve_run(args, name: str) -> str:
    """The run's name: `name`, or its first numbered variant whose results folder and bag
    are both free. The (empty) results folder is made here, so the learner writes that
    folder, and the recorder's bag and its cross-link name it."""
    try:
        Path(args.results).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DemoError(f'cannot make --results {args.results}: {exc.strerror}') from None
    for n in range(1, 10_000):
        candidate = numbered(name, n)
        if not args.no_record and (Path(args.bags) / candidate).exists():
            continue
        folder = take_folder(Path(args.results) / candidate)
        if folder is not None:
            folder.release()
            if n > 1:
                print(f'demo: {name} is taken in {args.results} or {args.bags}: this run is '
                      f'{candidate}', flush=True)
            return candidate
    raise DemoError(f'{args.results}/{name}: every numbered variant is taken')


def exited(children) -> NodeProcess | None:
    """The first of the demo's nodes that has exited, if any."""
    return next((c for c in children if c.proc.poll() is not None), None)


def wait_on(proc: NodeProcess, node_name: str, topic: str, msg_type, qos_profile, until,
            interrupted: list, waiting_for: str, timeout: float | None = None, hint: str = '',
            children=()):
    """Return the first message on latched `topic` for which until(msg) holds; raise if
    node_name's process or any other of `children` exits (named, with its exit, and for
    node_name with `hint` on what to do), or after timeout (None: no limit, for a
    person opening an app); DemoInterrupted if the demo is interrupted."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('demo_watch')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    seen = []
    node.create_subscription(msg_type, topic, seen.append, qos_profile)
    deadline = None if timeout is None else time.monotonic() + timeout
    try:
        while not (seen and until(seen[-1])):
            if interrupted:
                raise DemoInterrupted(f'interrupted while waiting for {waiting_for}')
            if proc.proc.poll() is not None:
                raise DemoError(f'{node_name} exited ({describe(proc.proc.returncode)}) while '
                                f'the demo waited for {waiting_for}{hint}')
            gone = exited(children)
            if gone is not None:
                raise DemoError(f'{gone.name} exited at its start ({describe(gone.proc.returncode)}'
                                f'; its own message is above) while the demo waited for '
                                f'{waiting_for}')
            if deadline is not None and time.monotonic() > deadline:
                raise DemoError(f'no {waiting_for} within {timeout:.0f} s')
            executor.spin_once(timeout_sec=0.1)
        return seen[-1]
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def wait_for_viewer(proc: NodeProcess, interrupted: list, children=()) -> None:
    """Return once the live view says a viewer subscribes to something."""
    from std_msgs.msg import UInt32

    wait_on(proc, VIZ, VIEWERS.resolved(VIZ), UInt32, VIEWERS.qos, lambda m: m.data > 0,
            interrupted, 'a viewer', children=children)


def wait_until_heard(proc: NodeProcess, node_name: str, topics, interrupted: list,
                     timeout: float = 20.0, hint: str = '', children=()) -> None:
    """Return once node_name (the recorder, the live view) hears every one of `topics`:
    its subscriptions match their publishers, so nothing they publish from now on is
    lost to discovery still under way (msg_utils.follow.HEARS). It says what it hears
    only once it has subscribed to every topic it follows from the start (the
    learner's too), so this also means that it subscribes. Raise at once if it exits
    (a bag that exists, a port in use), or after timeout."""
    from std_msgs.msg import String

    wanted = set(topics)
    wait_on(proc, node_name, HEARS.resolved(node_name), String, HEARS.qos,
            lambda m: wanted <= set(m.data.split('\n')), interrupted,
            f'{node_name} to hear {", ".join(sorted(wanted))}', timeout, hint, children)


def describe(code: int) -> str:
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit {code}'


def start_discovery_server() -> DiscoveryServer:
    """Fast DDS's discovery server on a free port of this host, with every node the demo
    starts (and the demo's own watchers, which read the graph) as its clients."""
    try:
        server = DiscoveryServer()
    except RuntimeError as exc:
        raise DemoError(str(exc)) from None
    if not server.wait_started():
        server.end()
        raise DemoError(f'the discovery server on {server.address} exited at once')
    os.environ[SERVER_VARIABLE] = server.address
    see_the_whole_graph()
    print(f'demo: discovery server on {server.address} (ROS_DISCOVERY_SERVER)', flush=True)
    return server


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    children: list[NodeProcess] = []
    interrupted = []

    def forward(signum, _frame):
        # The nodes run in sessions of their own, so a signal reaches each exactly
        # once, from here; the learner then writes its partial results.
        interrupted.append(signum)
        for child in children:
            if child.proc.poll() is None:
                child.proc.send_signal(signum)

    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    server = None
    try:
        servers = os.environ.get(SERVER_VARIABLE)
        if servers and server_list_problem(servers):
            raise DemoError(f'{SERVER_VARIABLE}={servers}: {server_list_problem(servers)}')
        overrides = learner_overrides(args)
        sim_overrides = checked_sim_params(args.sim_params, args.engine, args.robot)
        name = overrides.get('run_name') or default_run_name(
            overrides.get('algorithm', 'em'), overrides.get('seed', 0))
        problem = plain_name_problem(name)
        if problem:
            raise DemoError(f'run_name {problem}')
        domain, _lock = claim_domain()
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        # Other hosts only when asked: the demo's nodes take requests and parameter
        # changes from anyone who can reach the domain.
        if not args.network:
            os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        name = reserve_run(args, name)
        try:
            if args.discovery_server:
                server = start_discovery_server()
            return run(args, overrides, sim_overrides, name, children, interrupted)
        finally:
            for child in children:
                child.end(signal.SIGINT)
            if server is not None:
                server.end()
            discard_if_empty(Path(args.results) / name)  # the learner never wrote it
            if not any(c.name == 'throw_learner' for c in children):
                discard_bag(Path(args.bags) / name)
    except DemoInterrupted as exc:
        print(f'demo: {exc}: nothing was run (status interrupted)', file=sys.stderr)
        return EXIT_OK
    except DemoError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return EXIT_BAD_PARAMETERS if not children else EXIT_FAILED
    except MissingExecutable as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return EXIT_FAILED


def throw_held_out(args, name: str, children: list) -> dict:
    """Serve the run's policy and throw it at the HELD_OUT targets (recorded by the bag
    as any throw); the exit codes of the policy node and of the client."""
    policy = NodeProcess('throw_policy', {'output_dir': args.results, 'run': name})
    children.append(policy)
    print('demo: the learnt policy, thrown at targets it never trained on:', flush=True)
    try:
        client = subprocess.run([executable('throw_at'),
                                 *HELD_OUT], timeout=180).returncode
    except subprocess.TimeoutExpired:
        client = EXIT_FAILED
    return {'throw_policy': policy.end(signal.SIGINT), 'throw_at': client}


def discard_bag(path: Path) -> None:
    """Remove the bag of a run whose learner never started: it records nothing of a run.
    The name was free when the run was reserved, so whatever is there is the recorder's."""
    import shutil

    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)


def run(args, overrides: dict, sim_overrides: dict, name: str, children: list,
        interrupted: list) -> int:
    shared = {'output_dir': args.results, 'run_name': name, 'publish_mean': True}
    if not args.no_record:
        shared.update(bag=f'{args.bags}/{name}', recorder=f'/{RECORDER}')
    sims, services, published = (robots if args.robots else simulators)(args, sim_overrides)
    if services:
        shared['evaluate_services'] = services
    if args.robots:
        shared['publish_mean'] = False  # each throw is on the robot's topics already
    children.extend(sims)
    codes = {}
    recorder = None
    namespaces = list(published)
    viz = live_view(args, next(iter(published.values())), interrupted, children) \
        if args.live else None
    if not args.no_record:
        recorder = NodeProcess('throw_record', {'bag_dir': args.bags, 'run_name': name,
                                                'results': f'{args.results}/{name}',
                                                'compression': args.compression,
                                                # every namespace: the demo's domain is its own
                                                'all_topics': len(namespaces) > 1
                                                or bool(args.robots)})
        children.append(recorder)
        wait_until_heard(recorder, RECORDER, [t for ns in namespaces for t in published[ns]],
                         interrupted, children=children)
    learner = NodeProcess('throw_learner', {**shared, **overrides})
    children.append(learner)
    watch_learner(learner, recorder, interrupted, codes)
    if args.contextual and codes['throw_learner'] == 0 and not interrupted:
        codes.update(throw_held_out(args, name, children))
    if recorder is not None:
        codes.setdefault('throw_record', recorder.end(signal.SIGINT, timeout=30))
    if viz is not None:
        codes['throw_viz'] = viz.end(signal.SIGINT)
    for sim in sims:
        codes[sim.label] = sim.end(signal.SIGINT)
    return report(args, name, codes, recorded=recorder is not None)


def simulators(args, sim_overrides: dict):
    """(processes, the learner's evaluate services (empty: the root simulator's), {namespace:
    the topics heard there}) of the demo's simulators: one at the root, the others in
    /sim_1 ..."""
    namespaces = ['/'] + [f'/sim_{i}' for i in range(1, args.sims)]
    sims = [NodeProcess('throw_sim', {'engine': args.engine, **sim_overrides},
                        extra_args=['-r', f'__ns:={ns}'] if ns != '/' else None)
            for ns in namespaces]
    for i, sim in enumerate(sims):
        sim.label = 'throw_sim' + (f' {namespaces[i]}' if i else '')
    services = [SIM.resolved_service(EVALUATE, ns) for ns in namespaces] if args.sims > 1 else []
    return sims, services, {ns: list(SIM.resolved_topics(ns)) for ns in namespaces}


def robots(args, sim_overrides: dict):
    """simulators()'s three of --robots: in each /robot_i a stand-in and its adapter, told
    the arm's joints, start and target (the stand-in's model's)."""
    from throw_robot.interface import NAMES as ROBOT
    from throw_sim.engines import engine_for

    values = with_robot_defaults({**defaults(SIM_PARAMS), 'engine': args.engine, **sim_overrides},
                                 {*sim_overrides, 'engine'})
    engine = engine_for(sim_config_from(values))
    arm = {'joints': list(engine.joint_names), 'start': [float(v) for v in engine.start],
           'target': [float(v) for v in engine.cfg.target], 'basis': engine.cfg.basis}
    procs, services, published = [], [], {}
    for i in range(args.robots):
        ns = f'/robot_{i}'
        stand_in = NodeProcess('throw_sim', {'engine': args.engine, **sim_overrides,
                                             'interface': 'robot',
                                             'real_time_factor': args.robot_pace},
                               extra_args=['-r', f'__ns:={ns}'])
        adapter = NodeProcess('throw_robot', {**arm, **ROBOT_TIMING, 'pace': args.robot_pace},
                              extra_args=['-r', f'__ns:={ns}'])
        stand_in.label, adapter.label = f'throw_sim {ns}', f'throw_robot {ns}'
        procs += [stand_in, adapter]
        services.append(ROBOT.resolved_service(EVALUATE, ns))
        published[ns] = list(ROBOT.resolved_topics(ns))
    return procs, services, published


def live_view(args, topics: list, interrupted: list, children: list) -> NodeProcess:
    """The live view, serving (first: a port in use fails the demo before there is a
    bag), and a viewer subscribed if the demo is to wait for one."""
    viz = NodeProcess('throw_viz', {'port': args.live_port})
    children.append(viz)
    # it serves before it subscribes: hearing means a viewer can connect
    wait_until_heard(viz, VIZ, topics, interrupted, hint=' (--live-port picks another port)',
                     children=children)
    print(f'demo: live view on ws://localhost:{args.live_port}: in the Foxglove app, Open '
          'connection, Foxglove WebSocket, that address; then Import layout '
          'config/foxglove_layout.json', flush=True)
    if args.wait_for_viewer:
        print('demo: waiting for a viewer to subscribe (Ctrl-C to stop)', flush=True)
        wait_for_viewer(viz, interrupted, children)
    return viz


def watch_learner(learner: NodeProcess, recorder, interrupted: list, codes: dict) -> None:
    """Wait for the learner to end; stop it if the recorder stops first (a run is not
    left half recorded). Its exit code, and the recorder's if so, go into `codes`."""
    while learner.proc.poll() is None:
        if interrupted:  # it has the forwarded signal (held until its handler exists)
            try:
                learner.wait(timeout=60)
            except subprocess.TimeoutExpired:
                learner.end(signal.SIGKILL)
            continue
        if recorder is not None and recorder.proc.poll() is not None and not interrupted:
            learner.end(signal.SIGINT)
            codes['throw_record'] = recorder.proc.returncode
            print(f'demo: the recorder stopped ({describe(recorder.proc.returncode)}); '
                  'stopped the learner', file=sys.stderr)
        time.sleep(0.05)
    codes['throw_learner'] = learner.proc.returncode


def report(args, name: str, codes: dict, recorded: bool) -> int:
    """Say how every node ended and where the results and the bag are: the exit code."""
    print('demo: ' + ', '.join(f'{k} {describe(v)}' for k, v in codes.items()))
    result = Path(args.results) / name / RESULT_FILE
    if result.exists():
        print(f'demo: results in {result.parent}' + (
            f', bag in {args.bags}/{name} (try: throw_replay info {args.bags}/{name})'
            if recorded and codes['throw_record'] == 0 else ''))
    failed = {k: v for k, v in codes.items() if v != 0}
    if failed or not result.exists():
        print('demo: failed: ' + (', '.join(f'{k} {describe(v)}' for k, v in failed.items())
                                  or f'no {result}'), file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
