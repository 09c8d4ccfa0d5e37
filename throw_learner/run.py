"""One learning run, whichever front end started it (oneshot.py, action_server.py).

A Job says what to run: a new algorithm from settings, or a run folder to continue
from its checkpoint. run_job() does it over the simulators a Wiring names: it
prepares (the simulators vetted, the recorder listening, the policy sized to the
servers, the model checked against a resumed run's, the run folder held), runs the
algorithm with a checkpoint and a progress message after its iterations, and finishes
by writing the run folder, also when the run is interrupted, fails or diverges. Its
Outcome is what the front end reports (an exit code, a goal's result).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ball_throw_interfaces.msg import LearningProgress
from msg_utils.arrays import to_float64_array
from msg_utils.spinner import Interrupted
from throw_contract.client import EvaluationError
from throw_learner import checkpoint
from throw_learner.algorithms.base import load_solvers
from throw_learner.algorithms import (ContextualSearch, EpisodicSearch, LearnerError, averaged,
                                      row_seeds, run)
from throw_learner.fanout_evaluator import FanOutEvaluator
from throw_learner.figures import run_files
from throw_learner.interface import NOISE, algorithm_from, services_of, setting_name
from throw_learner.model_view import ModelView
from throw_learner.record import json_array, json_number, result_record, status_of
from throw_learner.run_folder import (RESULT_FILE, RunFolder, WriteError, default_run_name,
                                      folder_in, new_run_dir, write_files)

# The seed streams (algorithms.row_seeds) of the final policy's evaluations and of the
# streamed throws: apart from the learning's, so neither shifts what the learning draws.
FINAL, STREAMS = 1, 2

# The message of a probe goal's outcome (Learn.action): nothing was run.
PROBED = 'a probe (an empty algorithm): nothing was run'

# A checkpoint is written at most this often, and after a run's last iteration: a
# learner killed loses at most this much work (its resume does it again, bit-identically),
# and against a fast simulator (half a millisecond a batch) the file is not written at
# every iteration. An iteration is logged and published only once a checkpoint holds it.
CHECKPOINT_EVERY = 0.01


# The length of theta a run's settings are checked at before the servers say theirs
# (any length checks them; the homework's 10 checks its runs as they are run).
CHECKED_DIM = 10


def at_centre(algo: EpisodicSearch, count: int) -> dict:
    """The targets of `count` rows of a contextual policy's mean (the policy at its
    region's centre: what a run streams and reports), none for any other learner."""
    if isinstance(algo, ContextualSearch):
        return {'targets': np.repeat(algo.centre[None], count, axis=0)}
    return {}


class RunRefused(Exception):
    """A run that cannot start (the servers, the recorder, the model, the folder): its
    message says why, and it ends `failed` (exit 1; a goal's result)."""


class RecorderGone(EvaluationError):
    """The recorder this run was started with stopped subscribing to ~/progress."""


@dataclass
class Job:
    """One run to do: a new one (settings) or the continuation of a run folder."""

    algo: EpisodicSearch
    run_name: str
    settings: dict = field(default_factory=dict)
    resumed: dict | None = None  # the checkpoint's meta when continuing
    folder: RunFolder | None = None  # the folder it continues, held from when the job is made

    def release(self) -> None:
        if self.folder is not None:
            self.folder.release()


@dataclass
class Outcome:
    """How a run ended: status as in result.json, or 'failed'/'rejected' before it began."""

    status: str
    message: str = ''
    algo: EpisodicSearch | None = None
    record: dict | None = None
    run_dir: Path | None = None
    kept: tuple[str, ...] = ()  # the files of the run folder written at its end


@dataclass
class Wiring:
    """What a run needs of the node that hosts it: its settings (the learner's
    parameters), its log, its progress publisher, its clock, and whether the run's
    recorder still listens. The node makes one; the front ends pass it on."""

    settings: dict
    log: object
    publisher: object
    now: Callable[[], object]  # a builtin_interfaces Time of now
    recorder_listens: Callable[[], bool] = lambda: True
    view: ModelView | None = None  # what a layer that knows the models can tell of one

    @property
    def services(self) -> list[str]:
        return services_of(self.settings)


def job_from(values: dict, output_dir: str) -> Job:
    """The job a full set of settings asks for (ValueError/CheckpointError if bad; a
    folder another learner holds is FolderTaken, a ValueError). A resumed folder is
    held from here on: release() the job if it is not run."""
    if values['resume']:
        path = folder_in(output_dir, values['resume'], 'resume')
        algo, meta = checkpoint.load(path)  # first: a refused resume writes nothing
        return Job(algo, values['resume'], resumed=meta, folder=RunFolder(path))
    algo = algorithm_from(values, checked_size(values))
    return Job(algo, values['run_name'] or default_run_name(algo.name, algo.seed), values)


def checked_size(values: dict) -> int:
    """The length of theta a run's settings are checked at before the servers say theirs
    (the run is built again at theirs): CHECKED_DIM, or gn's `blocks` where they do not
    divide it, so that blocks a larger model takes are not refused here."""
    blocks = values.get('blocks', 0)
    if isinstance(blocks, int) and not isinstance(blocks, bool) and blocks > 0 \
            and CHECKED_DIM % blocks:
        return blocks
    return CHECKED_DIM


def progress_message(algo: EpisodicSearch, stamp) -> LearningProgress:
    """The LearningProgress of the algorithm's last iteration."""
    h = algo.history[-1]
    msg = LearningProgress(algorithm=algo.name, trial=0, iteration=h.iteration,
                           evaluations=h.evaluations, mean_return=h.mean_return,
                           min_return=h.min_return, max_return=h.max_return,
                           failures=h.failures, converged=algo.converged)
    msg.header.stamp = stamp
    msg.mean = to_float64_array(algo.mean)
    msg.std = to_float64_array(algo.std)
    return msg


def run_job(job: Job, wiring: Wiring, node, executor, should_stop=lambda: False,
            stopped_by=lambda: 'stopped by a signal', feedback=None) -> Outcome:
    """Run `job` over the simulators of `wiring`, their clients on `node` spun by
    `executor`; should_stop() ends it between iterations (and its waits), stopped_by()
    says why; feedback(progress) hears of every iteration the checkpoint holds."""
    v = wiring.settings
    evaluator = FanOutEvaluator.over(node, executor, wiring.services, v['call_timeout'],
                                     v['reconnect_timeout'], interrupted=should_stop,
                                     discover=v['discover_simulators'])
    try:
        return LearningRun(job, evaluator, wiring, should_stop, stopped_by, feedback).go()
    except Interrupted:  # while waiting for the simulators: nothing was run
        return Outcome('interrupted', stopped_by())
    finally:
        evaluator.close()


class CheckpointCadence:
    """When a run's checkpoint is written, and the iterations it holds said (logged,
    published): at most every CHECKPOINT_EVERY s, after the last iteration, and
    before a streamed throw. say(said) hears of each iteration once a checkpoint holds
    it, as (log line, progress message) pairs."""

    def __init__(self, run_dir: Path, say: Callable[[list], None]):
        self.run_dir, self.say = run_dir, say
        self.unsaid: list = []  # (line, progress) of the iterations no checkpoint holds
        self.pending: dict | None = None  # the newest checkpoint not yet written
        self.written = -math.inf

    def add(self, data: dict, line: str, progress, now: bool = False) -> bool:
        """An iteration's checkpoint `data`; True when it is due to be written (now:
        whatever the time), which flush() does."""
        self.unsaid.append((line, progress))
        self.pending = data
        clock = time.monotonic()
        if not now and clock - self.written < CHECKPOINT_EVERY:
            return False
        self.written = clock
        return True

    def flush(self) -> None:
        """Write the newest checkpoint not yet written, and say what it holds."""
        data, self.pending = self.pending, None
        if data is None:
            return
        said, self.unsaid = self.unsaid, []
        checkpoint.write(self.run_dir, data)
        self.say(said)


class Checkpointing:
    """The observer of a run's loop (algorithms.run): what the checkpoint and the
    progress say is fixed at each tell, and goes out once the next batch is out. For a
    learner whose ask() only draws (ASK_DRAWS_ONLY), its state is copied then too, with
    the generator's state of the tell: the same checkpoint, off the time the simulators
    wait for the next batch. With publish_mean, the iteration is written at once and its
    mean's throw streamed (a request of its own, not beside a batch)."""

    def __init__(self, learning: LearningRun, p: Prepared, cadence: CheckpointCadence):
        self.learning, self.p, self.cadence = learning, p, cadence
        self.drawn = None  # an iteration of an ASK_DRAWS_ONLY learner, to copy at sent()
        self.due = False  # the cadence's newest checkpoint is to be written at sent()

    def told(self, algo: EpisodicSearch) -> None:
        p = self.p
        facts = {'model': p.model_facts, 'model_fingerprint': p.fingerprint,
                 'resumed_at': p.resumed_at, 'bags': p.bags, 'wall_time_s': p.wall_time()}
        h = algo.history[-1]
        line = (f'iteration {h.iteration:3d}: average return {h.mean_return:.6g}, '
                f'best {h.max_return:.6g}, evaluations {h.evaluations}'
                + (f', failures {h.failures}' if h.failures else ''))
        streams = self.learning.settings['publish_mean'] and np.all(np.isfinite(algo.mean))
        progress = progress_message(algo, self.learning.wiring.now())
        if algo.ASK_DRAWS_ONLY and not streams:
            self.drawn = (algo, facts, algo.rng.bit_generator.state, line, progress)
            return
        self.due = self.cadence.add(checkpoint.snapshot(algo, facts), line, progress,
                                    now=streams)
        if streams:
            self.due = False
            self.cadence.flush()
            self.learning.evaluator.evaluate(
                algo.mean, publish=True, seeds=row_seeds(algo.seed, len(algo.history), 1, STREAMS),
                **at_centre(algo, 1))

    def sent(self) -> None:
        if self.drawn is not None:
            algo, facts, rng, line, progress = self.drawn
            self.drawn = None
            self.due = self.cadence.add(checkpoint.snapshot(algo, facts, rng), line, progress)
        if self.due:
            self.due = False
            self.cadence.flush()


@dataclass
class Prepared:
    """A run ready to start: its algorithm sized to the servers, its model, its folder,
    and what a resumed run's checkpoint carries over."""

    algo: EpisodicSearch
    model_facts: dict | None  # the model as the servers declared it
    fingerprint: str | None
    run_dir: Path
    renamed: str
    earlier: dict
    resumed_at: list
    bags: list
    start: float = 0.0

    def wall_time(self) -> float:
        return self.earlier.get('wall_time_s', 0.0) + time.perf_counter() - self.start


class LearningRun:
    """A job against the servers of `evaluator`, in three steps: prepare, loop, finish."""

    def __init__(self, job: Job, evaluator: FanOutEvaluator, wiring: Wiring, should_stop,
                 stopped_by, feedback=None):
        self.job, self.evaluator, self.pool, self.wiring = job, evaluator, evaluator.pool, wiring
        self.settings, self.log = wiring.settings, wiring.log
        self.should_stop, self.stopped_by, self.feedback = should_stop, stopped_by, feedback

    def go(self) -> Outcome:
        """Run the job and write its run folder; the folder is let go at the end."""
        try:
            finished = self.already_finished()
            if finished is not None:
                return finished
            try:
                prepared = self.prepare()
            except RunRefused as exc:
                return Outcome('failed', str(exc))
            return self.finish(prepared, *self.loop(prepared))
        finally:
            self.job.release()

    def services(self) -> str:
        return ', '.join(self.pool.listed) or 'any EvaluatePolicy service'

    # ---- prepare ----

    def already_finished(self) -> Outcome | None:
        """The outcome of a resumed run that had finished, read from its folder, which is
        left byte for byte as it was; None for any other job (a finished run whose
        result.json is missing, is a link or is of another iteration is written anew)."""
        job, algo = self.job, self.job.algo
        if not job.resumed or not algo.stop() or job.folder is None:
            return None
        path = job.folder.path / RESULT_FILE
        try:
            if path.is_symlink() or not path.is_file():
                return None
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        status = status_of(algo.stop())
        if not isinstance(record, dict) or record.get('iterations') != len(algo.history) \
                or record.get('status') != status:
            return None
        self.log.info(f'{job.folder.path} holds a finished run ({status} after '
                      f'{len(algo.history)} iterations): left as it was')
        kept = tuple(f.name for f in sorted(job.folder.path.iterdir()) if f.is_file()
                     and not f.name.startswith('.'))
        return Outcome(status, algo.diverged_reason, algo, record, job.folder.path, kept)

    def prepare(self) -> Prepared:
        """The run ready to start (RunRefused naming why it cannot)."""
        failure = self.wait_for_simulators() or self.wait_for_recorder()
        if failure:
            raise RunRefused(failure)
        algo = self.sized_algorithm()
        facts = self.pool.model_facts()
        if facts is None:
            self.log.info(f'the server of {self.services()} declares no model_parameters: its '
                          'model is known by its fingerprint alone')
        earlier = (self.job.resumed or {}).get('run', {})
        failure = self.resume_problem(earlier, facts, self.pool.fingerprint())
        if failure:
            raise RunRefused(failure)
        run_dir, renamed = self.folder()
        resumed_at = earlier.get('resumed_at', []) + ([len(algo.history)] if self.job.resumed
                                                      else [])
        bag = self.settings['bag']
        load_solvers(algo)
        return Prepared(algo, facts, self.pool.fingerprint(), run_dir, renamed, earlier,
                        resumed_at, earlier.get('bags', []) + ([bag] if bag else []))

    def wait_for_simulators(self) -> str:
        """Vet the simulators within service_timeout: '' once the run has one, else why not."""
        timeout, pool = self.settings['service_timeout'], self.pool
        self.log.info(f'waiting up to {timeout} s for {self.services()}')
        without = pool.start(timeout)
        if not pool.usable():
            if not pool.is_up():
                return (f'{self.services()} did not appear within {timeout} s: is throw_sim '
                        'running, in the same ROS_DOMAIN_ID?')
            return 'no simulator to use: ' + '; '.join(
                f'{name}: {why}' for name, why in without.items() if why) \
                if any(without.values()) else f'no EvaluatePolicy server answered within {timeout} s'
        for name, why in without.items():
            # a server of another model was warned about when it was judged
            if why and not pool.excluded(name):
                self.log.warning(f'starting without {name}: {why} (it joins the run if it '
                                 'comes)')
        return ''

    def wait_for_recorder(self) -> str:
        v = self.settings
        if v['recorder'] and not self.pool.wait_until(self.wiring.recorder_listens,
                                                      v['service_timeout']):
            return (f'the recorder {v["recorder"]} did not subscribe to '
                    f'{self.wiring.publisher.topic_name} within {v["service_timeout"]} s')
        return ''

    def sized_algorithm(self) -> EpisodicSearch:
        """The job's algorithm, of the length the servers declare, told whether their
        returns are noisy (noise: auto)."""
        dim, algo, job = self.pool.num_params(), self.job.algo, self.job
        if dim is None:
            raise RunRefused(f'the server of {self.pool.usable()[0]} declares no integer '
                             'parameter num_params, so the length of a parameter vector is unknown')
        if dim != algo.dim and job.resumed:
            raise RunRefused(f'the checkpoint of {job.run_name} is of a {algo.dim}-'
                             f'parameter policy; {self.services()} takes {dim}')
        if not job.resumed:
            noisy = NOISE.get(job.settings['noise'], self.pool.vetting.noisy())
            settings = job.settings
            if isinstance(algo, ContextualSearch) and algo.region is None:
                region = self.pool.vetting.declared_region()
                if region is None:
                    raise RunRefused(f'{algo.name} needs a region of targets: '
                                     f'{self.services()} declares no context_region, so give '
                                     'the run its region')
                settings = {**settings, setting_name(algo.name, 'region'): region}
            if dim != algo.dim or noisy != algo.noisy or settings is not job.settings:
                try:
                    algo = algorithm_from(settings, dim, noisy)
                except ValueError as exc:
                    raise RunRefused(f'{algo.name} cannot run on the model '
                                     f'{self.services()} serve ({dim} parameters): {exc}') from None
        if isinstance(algo, ContextualSearch):
            self.pool.vetting.require_region(algo.region)
            if not self.pool.usable():
                raise RunRefused('no simulator takes the run\'s targets: ' + '; '.join(
                    f'{n}: {why}' for n, why in self.pool.vetting.verdicts.items() if why))
        return algo

    def resume_problem(self, earlier: dict, facts: dict | None, fingerprint: str | None) -> str:
        """Why a resumed run cannot go on against the model served now ('' if it can)."""
        if not self.job.resumed:
            return ''
        was, now = earlier.get('model'), facts
        # a run recorded before its servers declared model_parameters kept more facts (a
        # model's every constant): the facts both name are compared, the fingerprint too
        differ = [] if was is None or now is None else \
            sorted(k for k in set(was) & set(now) if was[k] != now[k])
        if differ or (was is None) != (now is None):
            return (f'{self.job.run_name} was run against another model than '
                    f'{self.services()} serves now (it differs in '
                    f'{", ".join(differ) or "declaring one"})')
        if earlier.get('model_fingerprint') not in (None, fingerprint):
            return (f'{self.job.run_name} was run against {earlier["model_fingerprint"]}, and '
                    f'{self.services()} serves {fingerprint} now: the same parameters, another '
                    'model (was its model file edited?)')
        return ''

    def folder(self) -> tuple[Path, str]:
        """(the run folder, '' or why it has another name): the resumed one, or a new one."""
        job = self.job
        if job.folder is not None:
            return job.folder.path, ''
        try:
            job.folder, renamed = new_run_dir(self.settings['output_dir'], job.run_name)
        except (OSError, ValueError) as exc:
            raise RunRefused(f'cannot make the run folder: {exc}') from None
        if renamed:
            self.log.warning(renamed)
        return job.folder.path, renamed

    # ---- the loop ----

    def loop(self, p: Prepared) -> tuple[str, str]:
        """Run the algorithm to its end: ('' or why it failed, '' or why it was stopped)."""
        if self.job.resumed:
            self.log.info(f'resuming {p.run_dir} after iteration {len(p.algo.history)}')
        self.log.info(f'{p.algo.name} {p.algo.params()} seed {p.algo.seed}')
        p.start = time.perf_counter()
        cadence = CheckpointCadence(p.run_dir, self.say)
        try:
            try:
                run(p.algo, self.evaluator, Checkpointing(self, p, cadence),
                    should_stop=self.should_stop)
            except OSError:
                raise  # the checkpoint cannot be written: not tried again
            except BaseException:
                cadence.flush()  # what was done before it stopped is kept
                raise
            cadence.flush()
        except (EvaluationError, LearnerError) as exc:
            return str(exc), ''
        except OSError as exc:
            return f'cannot write the checkpoint: {exc}', ''
        except Interrupted:
            return '', self.stopped_by()
        history = p.algo.history
        if history and all(h.failures >= p.algo.num_samples for h in history):
            return (f'none of the run\'s {p.algo.evaluations} rollouts ended well (every one '
                    f'failed or was stopped, as {history[-1].iteration} iterations in a row '
                    'said): nothing was learnt'), ''
        return '', self.stopped_by() if self.should_stop() and not p.algo.stop() else ''

    def say(self, said: list) -> None:
        """Log and publish the iterations a checkpoint now holds; RecorderGone once the
        run's recorder has stopped listening, so that the run is not left half recorded."""
        for line, msg in said:
            self.log.info(line)
            self.wiring.publisher.publish(msg)
            if self.feedback is not None:
                self.feedback(msg)
        v = self.settings
        if v['recorder'] and not self.wiring.recorder_listens():
            raise RecorderGone(f'the recorder {v["recorder"]} no longer subscribes to '
                               f'{self.wiring.publisher.topic_name}; stopping, so that the '
                               'run is not left half recorded')

    # ---- finish ----

    def finish(self, p: Prepared, failure: str, interrupted: str) -> Outcome:
        """Write the run folder of a run that ended, and say how it ended."""
        algo = p.algo
        try:
            final = self.final_policy(algo, interrupted or failure)
        except EvaluationError as exc:  # as a failure of any batch of the run
            failure = f'the final policy\'s evaluation failed: {exc}'
            final = self.final_policy(algo, failure)
        except Interrupted:
            interrupted = self.stopped_by()
            final = self.final_policy(algo, interrupted)
        policy_return = final.pop('final_policy_return')
        extra = {**final, 'model_fingerprint': p.fingerprint, 'evaluate_services': self.pool.listed,
                 'servers': self.pool.report(), 'bag': p.bags[0] if p.bags else None,
                 'bags': p.bags, 'resumed_at': p.resumed_at, 'run_dir': str(p.run_dir)}
        if p.renamed:
            extra['renamed'] = p.renamed
        if isinstance(algo, ContextualSearch) and algo.region is not None:
            extra['policy'] = algo.result()
        record = result_record(algo, backend='ros', model=p.model_facts, wall_time=p.wall_time(),
                               final_policy_return=policy_return, interrupted=interrupted,
                               failure=failure, extra=extra)
        try:
            kept = write_files(p.run_dir, run_files(record, algo.final_policy, self.wiring.view))
        except WriteError as exc:
            kept = exc.kept
            failure = failure or str(exc)
        kept = tuple(f for f in (checkpoint.FILE, *kept) if (p.run_dir / f).is_file())
        if failure:
            return Outcome('failed', failure, algo, record, p.run_dir, kept)
        return Outcome(record['status'], interrupted or algo.diverged_reason, algo, record,
                       p.run_dir, kept)

    def final_policy(self, algo: EpisodicSearch, broken: str) -> dict:
        """What the servers answer of the final policy: the mean return of
        final_evaluations rollouts of it (each of its own seed), with a 95% confidence
        interval where there are several, and its mean landing (NaN when the run broke
        off or the policy is not finite). EvaluationError or Interrupted as a batch's."""
        count = self.settings['final_evaluations'] or (20 if algo.noisy else 1)
        out = {'final_policy_return': math.nan, 'final_policy_evaluations': count,
               'final_policy_failures': 0, 'final_policy_ci95': None,
               'final_policy_landing': None}
        policy = algo.final_policy
        if broken or not np.all(np.isfinite(policy)):
            return out
        got = self.evaluator.evaluate(np.repeat(policy[None], count, axis=0),
                                      seeds=row_seeds(algo.seed, 0, count, FINAL),
                                      **at_centre(algo, count))
        rewards, landing, failed = averaged(got, count)
        good = got.rewards[~got.failed]
        out.update(final_policy_return=float(rewards[0]) if not failed[0] else math.nan,
                   final_policy_failures=int(count - good.size),
                   final_policy_landing=None if failed[0] else json_array(landing[0]))
        if good.size > 1:
            from scipy.stats import t

            half = t.ppf(0.975, good.size - 1) * np.std(good, ddof=1) / math.sqrt(good.size)
            out['final_policy_ci95'] = json_number(half)
        return out
