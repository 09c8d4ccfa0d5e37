"""`throw_replay`: look into, play back, render and recover ball_throw bags.

    throw_replay info    BAG                  topics, counts, duration, learner iterations
    throw_replay play    BAG [--rate R] [--loop] [--topics T ...] [--foxglove [--port P]]
    throw_replay render  BAG [--iteration N | --all] [--out DIR]
    throw_replay resimulate BAG               re-simulate every recorded answer, compare
    throw_replay recover BAG                  save what a killed recorder wrote

BAG is a bag directory (metadata.yaml + .mcap) or a bare .mcap file.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from msg_utils import qos
from throw_bag.reader import Bag, BagError, find_mcap, readable_prefix
from throw_bag.topics import MARKERS, MODEL, PROGRESS, SERVICE_EVENTS, THROW_TOPICS

# ---------------------------------------------------------------- info

def progress_rows(bag: Bag):
    """(log_time, LearningProgress) of every iteration in the bag ([] if none)."""
    return list(bag.decoded(PROGRESS))


def cmd_info(bag: Bag, args) -> int:
    print(f'bag:        {bag.path}')
    if bag.custom.get('ball_throw.run_name'):
        print(f'run:        {bag.custom["ball_throw.run_name"]}'
              + (f' (results: {bag.custom["ball_throw.results"]})'
                 if bag.custom.get('ball_throw.results') else ''))
    print(f'profile:    {bag.header.profile}, library {bag.header.library}')
    print(f'duration:   {bag.duration_ns / 1e9:.3f} s, from {bag.start_ns / 1e9:.3f} (epoch s)')
    print(f'messages:   {bag.statistics.message_count}')
    print('topics:')
    width = max((len(t) for t in bag.topics()), default=0)
    for topic, type_name in sorted(bag.topics().items()):
        print(f'  {topic:<{width}}  {bag.count(topic):>7}  {type_name}')
    if bag.count(PROGRESS) == 0:
        print(f'no {PROGRESS} messages: no learner iterations in this bag')
        return 0
    print('iterations:')
    print(f'  {"iteration":>9}  {"average":>14}  {"best":>14}  {"evaluations":>11}  algorithm')
    for _t, m in progress_rows(bag):
        print(f'  {m.iteration:>9}  {m.mean_return:>14.6g}  {m.max_return:>14.6g}  '
              f'{m.evaluations:>11}  {m.algorithm}{"  converged" if m.converged else ""}')
    return 0


# ---------------------------------------------------------------- throws

@dataclass
class Throw:
    """One recorded throw: the arm's points (in 3-D) and the ball (on the x-y plane, where
    it is drawn) at each step, and the target."""

    iteration: int
    log_time: int
    chain: list = field(default_factory=list)
    ball: list = field(default_factory=list)
    stamps: list = field(default_factory=list)
    target: tuple = (np.nan, np.nan)

    def arrays(self):
        """(arm points (steps, n, 3), ball (steps, 2))."""
        return np.array(self.chain), np.array(self.ball)

    @property
    def dt(self) -> float:
        """The model's time step, read off the stamps (0.01 s if there is one step)."""
        steps = np.diff(self.stamps)
        return float(np.median(steps)) / 1e9 if steps.size and np.median(steps) > 0 else 0.01


def throws_of(bag: Bag, progress) -> list[Throw]:
    """The recorded throws, each tagged with the learner iteration it followed.

    A throw starts at the MarkerArray that begins with DELETEALL (see
    throw_sim.messages); the learner streams the mean policy right after each
    iteration, so a throw belongs to the latest progress message before it
    (iteration 0 if none). `progress` is progress_rows(bag).
    """
    from throw_sim.messages import stamp_ns, starts_a_throw, throw_parts

    bag.require(MARKERS)
    iterations = [(t, m.iteration) for t, m in progress]
    throws, current, it_index = [], None, 0
    for log_time, arr in bag.decoded(MARKERS):
        parts = throw_parts(arr)
        if parts is None:
            continue
        while it_index < len(iterations) and iterations[it_index][0] <= log_time:
            it_index += 1
        if starts_a_throw(arr) or current is None:
            iteration = iterations[it_index - 1][1] if it_index else 0
            current = Throw(iteration=iteration, log_time=log_time)
            throws.append(current)
        points, ball, target = parts
        current.target = tuple(target[:2])
        current.chain.append(points)  # in 3-D: a 2-joint robot is not the homework's plane
        current.ball.append(ball[:2])
        current.stamps.append(stamp_ns(arr.markers[-1].header.stamp))
    return throws


# ---------------------------------------------------------------- render

def cmd_render(bag: Bag, args) -> int:
    from throw_learner.figures import learning_curve_figure
    from throw_sim.render import five_panel_figure

    if args.stride is not None and args.stride < 1:
        raise BagError(f'--stride must be a whole number >= 1, got {args.stride}')
    progress = progress_rows(bag)
    throws = throws_of(bag, progress)
    if not throws:
        raise BagError(f'{bag.path}: {MARKERS} holds no throws to render')
    out = Path(args.out) if args.out else bag.path.parent / f'{bag.path.stem}_render'
    out.mkdir(parents=True, exist_ok=True)
    if args.all:
        chosen, name = throws, 'all'
    else:
        wanted = throws[-1].iteration if args.iteration is None else args.iteration
        chosen = [t for t in throws if t.iteration == wanted][-1:]
        if not chosen:
            have = sorted({t.iteration for t in throws})
            raise BagError(f'{bag.path}: no throw recorded for iteration {wanted} '
                           f'(there are {have[0]}..{have[-1]})')
        name = f'iteration{wanted:03d}'
    gif = out / f'throw_{name}.gif'
    animate(chosen, gif, stride=args.stride or (10 if args.all else 2))
    print(f'wrote {gif}')
    last = chosen[-1]
    png = out / f'throw_{name}_panels.png'
    five_panel_figure(*last.arrays(), last.target, png, f'iteration {last.iteration}')
    print(f'wrote {png}')
    at_targets = last_at_each_target(throws)
    if len(at_targets) > 1:  # a contextual run's: its policy thrown at several targets
        from throw_sim.render import targets_figure

        png = out / 'throws_at_targets.png'
        targets_figure([(t.arrays()[1], t.target) for t in at_targets], png,
                       f'the last throw at each of {len(at_targets)} targets')
        print(f'wrote {png}')
    if progress:
        curve = out / 'learning_curve.png'
        learning_curve_figure([m.mean_return for _t, m in progress], curve,
                              f'{progress[-1][1].algorithm}: {bag.path.name}',
                              recorded_optimum(bag))
        print(f'wrote {curve}')
    return 0


def last_at_each_target(throws) -> list[Throw]:
    """The last recorded throw at each target (in the order the targets were first
    thrown at), targets not recorded left out."""
    last = {}
    for throw in throws:
        if np.all(np.isfinite(throw.target)):
            last[tuple(float(v) for v in throw.target)] = throw
    return list(last.values())


def recorded_optimum(bag: Bag) -> float | None:
    """The best reachable return of the model the bag's answers came from, where it is
    known: the default model's, when their fingerprint is its fingerprint."""
    from throw_sim.model import OPTIMUM, ThrowConfig, model_fingerprint

    if SERVICE_EVENTS not in bag.topics():
        return None
    for _t, event in bag.decoded(SERVICE_EVENTS):
        for response in event.response:
            if response.success:
                return OPTIMUM if response.message == model_fingerprint(ThrowConfig()) else None
    return None


def animate(throws, path: Path, stride: int) -> None:
    """A GIF of the throws at their model time: one frame every `stride` steps.

    The axes are drawn once; each frame restores that background and draws only
    the moving artists (a full redraw per frame, twice over in matplotlib's
    animation writer, took nine tenths of the render time).
    """
    from PIL import Image

    from msg_utils.plots import pyplot
    from throw_sim.render import draw_arm, view_of

    plt = pyplot()
    frame_s = throws[0].dt * stride
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    first = throws[0]
    chain, ball = first.arrays()
    view = view_of(np.concatenate([t.arrays()[0] for t in throws]),
                   np.concatenate([t.arrays()[1] for t in throws]), first.target)
    moving = list(draw_arm(ax, chain[0], ball[0], first.target, view=view))
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.legend(loc='lower right', fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.94))  # room for the frame's title, drawn later
    moving.append(ax.plot([], [], ':', color='tab:red', lw=1)[0])
    moving.append(ax.text(0.5, 1.02, '', transform=ax.transAxes, ha='center', va='bottom'))
    for artist in moving:
        artist.set_animated(True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    arm, dot, target, trail, title = moving
    images = []
    for throw in throws:
        chain, ball = throw.arrays()
        # every stride-th step, and the last: the landing
        for k in sorted({*range(0, len(ball), stride), len(ball) - 1}):
            fig.canvas.restore_region(background)
            arm.set_data(chain[k][:, 0], chain[k][:, 1])
            dot.set_data([ball[k][0]], [ball[k][1]])
            target.set_data([throw.target[0]], [throw.target[1]])
            trail.set_data(ball[:k + 1, 0], ball[:k + 1, 1])
            title.set_text(f'iteration {throw.iteration}, step {k + 1}/{len(ball)}')
            for artist in moving:
                ax.draw_artist(artist)
            rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())).convert('RGB')
            images.append(rgb.convert('P', palette=Image.Palette.ADAPTIVE))
    plt.close(fig)
    images[0].save(path, save_all=True, append_images=images[1:],
                   duration=max(20, round(1000 * frame_s)), loop=0)


# ---------------------------------------------------------------- play

def play_schedule(bag: Bag, topics=None):
    """(play_time_ns, channel, data) for every selected message, in order.

    Throw messages play at their header stamps (model time), so a throw lasts its
    1 s at rate 1 however fast it was recorded. Every other message keeps its
    place in the recording: it plays just before the next throw message that
    followed it, or, after the last throw, at its recorded spacing.
    """
    from rclpy.serialization import deserialize_message

    from msg_utils.schemas import message_class
    from throw_sim.messages import stamp_ns

    entries = []  # [log_time, channel, data, stamp or None]
    classes = {}
    for channel, log_time, _pub, data in bag.messages(topics):
        stamp = None
        if channel.topic in THROW_TOPICS:
            cls = classes.setdefault(channel.type, message_class(channel.type))
            msg = deserialize_message(data, cls)
            header = msg.markers[0].header if channel.topic == MARKERS and msg.markers else \
                getattr(msg, 'header', None)
            stamp = stamp_ns(header.stamp) if header is not None else None
        entries.append([log_time, channel, data, stamp])
    keys = [None] * len(entries)
    next_key = None
    for i in range(len(entries) - 1, -1, -1):  # backwards: the next throw message's stamp
        log_time, _c, _d, stamp = entries[i]
        if stamp is not None:
            next_key = keys[i] = stamp
        elif next_key is not None:
            keys[i] = next_key
    prev_key = prev_log = None
    for i, (log_time, _c, _d, _stamp) in enumerate(entries):
        if keys[i] is None:  # after the last throw (or no throws at all)
            keys[i] = log_time if prev_key is None else prev_key + (log_time - prev_log)
        if prev_key is not None and keys[i] < prev_key:
            keys[i] = prev_key
        prev_key, prev_log = keys[i], log_time
    return [(k, c, d) for k, (_l, c, d, _s) in zip(keys, entries)]


def cmd_play(bag: Bag, args) -> int:
    if not (args.rate > 0 and math.isfinite(args.rate)):
        raise BagError(f'--rate must be a positive finite number, got {args.rate}')
    if not (0 <= args.wait_for_subscribers <= 3600):
        raise BagError(f'--wait-for-subscribers must be 0 to 3600 seconds, got '
                       f'{args.wait_for_subscribers}')
    if not 0 <= args.port <= 65535:
        raise BagError(f'--port must be 0 to 65535, got {args.port}')
    topics = args.topics or None
    if topics:
        missing = [t for t in topics if t not in bag.topics()]
        if missing:
            raise BagError(f'{bag.path}: no topic {", ".join(missing)} (it has: '
                           f'{", ".join(sorted(bag.topics()))})')
    schedule = play_schedule(bag, topics)
    if not schedule:
        raise BagError(f'{bag.path}: nothing to play')
    try:
        return (play_to_foxglove if args.foxglove else play_over_dds)(bag, schedule, args)
    except KeyboardInterrupt:
        return 0


def paced(bag: Bag, schedule, args, send) -> None:
    """send(channel, data, time_ns) each scheduled message at its time, divided by the
    rate; with --loop again and again, the times going on increasing."""
    import json

    span = schedule[-1][0] - schedule[0][0]
    print(json.dumps({'playing': str(bag.path), 'messages': len(schedule),
                      'seconds': round(span / 1e9 / args.rate, 3), 'rate': args.rate,
                      'loop': args.loop}), flush=True)
    offset = 0
    while True:
        start, first = time.monotonic(), schedule[0][0]
        for key, channel, data in schedule:
            delay = start + (key - first) / 1e9 / args.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            send(channel, data, key + offset)
        if not args.loop:
            break
        offset += span + 1_000_000_000


def play_over_dds(bag: Bag, schedule, args) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from msg_utils.schemas import message_class

    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('throw_replay')
    publishers = {}
    try:
        for channel in {c.topic: c for _k, c, _d in schedule}.values():
            publishers[channel.topic] = node.create_publisher(
                message_class(channel.type), channel.topic,
                qos.playback(qos.from_yaml(channel.metadata.get('offered_qos_profiles')),
                             channel.topic, warn=lambda text: print(f'throw_replay: warning: {text}',
                                                                    file=sys.stderr)))
        time.sleep(0.5)  # let subscribers discover the publishers before the first message
        deadline = time.monotonic() + args.wait_for_subscribers
        while time.monotonic() < deadline and \
                not all(p.get_subscription_count() for p in publishers.values()):
            time.sleep(0.05)
        paced(bag, schedule, args,
              lambda channel, data, _t: publishers[channel.topic].publish(data))
        time.sleep(0.2)  # let reliable subscribers take the tail
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def play_to_foxglove(bag: Bag, schedule, args) -> int:
    """The same schedule through a Foxglove WebSocket server instead of DDS: each
    channel with the schema the bag carries, each message as its recorded bytes."""
    import json

    from msg_utils.foxglove_relay import FoxgloveRelay, RelayError

    try:
        relay = FoxgloveRelay(args.host, args.port, name=f'throw_replay {bag.path.name}')
    except RelayError as exc:
        raise BagError(str(exc)) from None
    try:
        channels = {c.topic: relay.advertise(c.topic, c.type, c.schema or None,
                                             c.schema_encoding or 'ros2msg')
                    for c in {c.topic: c for _k, c, _d in schedule}.values()}
        print(json.dumps({'serving': relay.url}), flush=True)
        # The app subscribes to what its panels show, not to every channel: one
        # subscription means a viewer is there.
        deadline = time.monotonic() + args.wait_for_subscribers
        while time.monotonic() < deadline and not relay.watched():
            time.sleep(0.05)
        paced(bag, schedule, args, lambda c, data, t: relay.send(channels[c.topic], data, t))
        time.sleep(0.5)  # let the viewers' outboxes drain
        for viewer, times in relay.dropped_reports().items():
            print(f'throw_replay: viewer {viewer} did not keep up: its oldest messages were '
                  f'dropped ({times} time(s))', file=sys.stderr)
    finally:
        relay.stop()
    return 0


# ---------------------------------------------------------------- resimulate

def recorded_answers(bag: Bag):
    """(request, response) of every evaluate call the bag's service events hold (those a
    server recorded: the request it received, the answer it sent), in order."""
    from service_msgs.msg import ServiceEventInfo

    asked = {}
    for _t, event in bag.decoded(SERVICE_EVENTS):
        key = (bytes(event.info.client_gid), event.info.sequence_number)
        if event.info.event_type == ServiceEventInfo.REQUEST_RECEIVED and event.request:
            asked[key] = event.request[0]
        elif event.info.event_type == ServiceEventInfo.RESPONSE_SENT and event.response \
                and key in asked:
            yield asked.pop(key), event.response[0]


def cmd_resimulate(bag: Bag, args) -> int:
    """Re-simulate every answer the bag recorded from its request (the vectors and their
    seeds) and the model its fingerprint names (the simulator's ~/model messages), and
    say how many came out the same."""
    from throw_contract.evaluate import contexts_of, rows_of, seeds_of, unpack
    from throw_sim.engines import engine_for

    if MODEL not in bag.topics():
        raise BagError(f'{bag.path} holds no {MODEL}: the simulator that answered did not say '
                       'its model, so its answers cannot be re-simulated')
    models = {}
    for _t, msg in bag.decoded(MODEL):
        fingerprint, cfg = recorded_model(msg.data, bag.path)
        models[fingerprint] = cfg
    engines, counts, worst = {}, {'exact': 0, 'rounding': 0, 'other': 0, 'unknown': 0}, 0.0
    for request, response in recorded_answers(bag):
        if not response.success:
            continue
        cfg = models.get(response.message)
        if cfg is None:
            counts['unknown'] += 1
            continue
        if response.message not in engines:
            try:
                engines[response.message] = engine_for(cfg, threads=1)
            except ValueError as exc:
                raise BagError(f'{bag.path}: the model of {response.message} cannot be built '
                               f'here: {exc}') from None
        engine = engines[response.message]
        try:
            thetas = rows_of(request, cfg.num_params, 10 ** 9)
            contexts = contexts_of(request, len(thetas), 2, [-np.inf, -np.inf, np.inf, np.inf])
        except ValueError as exc:
            raise BagError(f'{bag.path}: a recorded request that was answered cannot be read '
                           f'again: {exc}') from None
        got = engine.evaluate(thetas, seeds_of(request, len(thetas)), targets=contexts)
        recorded = unpack(response)
        same = all(np.array_equal(a, b, equal_nan=True) for a, b in zip(got, recorded)) \
            and np.array_equal(got.status, recorded.status)
        if same:
            counts['exact'] += 1
            continue
        with np.errstate(invalid='ignore'):
            ok = np.isfinite(recorded[0])
            gap = float(np.max(np.abs(got[0][ok] - recorded[0][ok]) / np.abs(recorded[0][ok]),
                               initial=0.0))
        close = np.array_equal(got.status, recorded.status) and gap <= 1e-9
        counts['rounding' if close else 'other'] += 1
        worst = max(worst, gap)
    total = sum(counts.values())
    print(f'{total} answers in {bag.path}: {counts["exact"]} re-simulated bit for bit, '
          f'{counts["rounding"]} to rounding (largest relative gap {worst:.3g}: another CPU\'s '
          f'floating point), {counts["other"]} not the same, {counts["unknown"]} of a model '
          'the bag does not describe')
    return 0 if total and not counts['other'] and not counts['unknown'] else 1


def recorded_model(text: str, where) -> tuple[str, object]:
    """(fingerprint, ThrowConfig) of one ~/model message, or BagError naming what is
    wrong with it (held to the simulator's own limits: a tampered message must not make
    the replay compute for ever)."""
    import json

    from throw_sim.interface import config_of_facts

    try:
        facts = json.loads(text)
    except ValueError as exc:
        raise BagError(f'{where}: a {MODEL} message is not JSON: {exc}') from None
    if not isinstance(facts, dict) or not isinstance(facts.get('fingerprint'), str):
        raise BagError(f'{where}: a {MODEL} message has no fingerprint (a mapping with '
                       '"fingerprint" and "model" is what throw_sim publishes)')
    try:
        return facts['fingerprint'], config_of_facts(facts.get('model'))
    except ValueError as exc:
        raise BagError(f'{where}: the model of {facts["fingerprint"]} is not one a simulator '
                       f'serves: {exc}') from None


# ---------------------------------------------------------------- recover

def cmd_recover(args) -> int:
    from throw_bag.writer import BagWriter

    src = Path(args.bag)
    mcap_path = find_mcap(src)
    schemas, channels, messages, error = readable_prefix(mcap_path)
    if not channels:
        raise BagError(f'{mcap_path}: nothing readable (no channel record before the cut)')
    out = Path(args.out) if args.out else src.with_name(f'{src.stem}-recovered')
    writer = BagWriter(out, custom_data={'ball_throw.recovered_from': str(src)})
    records = {}
    for cid, ch in channels.items():
        records[cid] = writer.add_topic(ch.topic, schemas[ch.schema_id].name,
                                        qos.from_yaml(ch.metadata.get('offered_qos_profiles')),
                                        ch.metadata.get('topic_type_hash', ''))
    for m in messages:
        writer.write(records[m.channel_id], m.data, m.log_time, m.publish_time)
    writer.close()
    print(f'recovered {len(messages)} messages on {len(channels)} topics into {out}'
          + (f' (the file ends in a partial record: {error})' if error else ''))
    return 0


# ---------------------------------------------------------------- main

def parser():
    p = argparse.ArgumentParser(prog='throw_replay', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest='command', required=True)
    info = sub.add_parser('info', help='topics, counts, duration and learner iterations')
    info.add_argument('bag')
    play = sub.add_parser('play', help='republish with the recorded timing and QoS')
    play.add_argument('bag')
    play.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    play.add_argument('--loop', action='store_true', help='play again and again until Ctrl-C')
    play.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    play.add_argument('--foxglove', action='store_true',
                      help='serve the bag to the Foxglove app over WebSocket instead of DDS')
    play.add_argument('--host', default='127.0.0.1',
                      help='with --foxglove: address to serve on (default 127.0.0.1)')
    play.add_argument('--port', type=int, default=8765,
                      help='with --foxglove: port (default 8765; 0 picks a free one)')
    play.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='SECONDS',
                      help='before playing, wait up to this long until every topic has a '
                           'subscriber (default 0: play at once)')
    render = sub.add_parser('render', help='GIF and PNGs of throws, from the bag alone')
    render.add_argument('bag')
    which = render.add_mutually_exclusive_group()
    which.add_argument('--iteration', type=int, help='the throw after this iteration '
                       '(default: the last)')
    which.add_argument('--all', action='store_true', help='every iteration in sequence')
    render.add_argument('--out', help='output folder (default: <bag>_render beside the bag)')
    render.add_argument('--stride', type=int, help='draw every n-th step (default 2, 10 for --all)')
    resimulate = sub.add_parser('resimulate', help='re-simulate every recorded answer from its '
                                'request and the model, and say whether each is the same')
    resimulate.add_argument('bag')
    recover = sub.add_parser('recover', help='save what an interrupted recording wrote')
    recover.add_argument('bag')
    recover.add_argument('--out', help='new bag directory (default: <bag>-recovered)')
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.command == 'recover':
            return cmd_recover(args)
        bag = Bag(args.bag)
        return {'info': cmd_info, 'play': cmd_play, 'render': cmd_render,
                'resimulate': cmd_resimulate}[args.command](bag, args)
    except BagError as exc:
        print(f'throw_replay: {exc}', file=sys.stderr)
        return 1
    except BrokenPipeError:
        return 0
    except OSError as exc:
        print(f'throw_replay: {exc}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
