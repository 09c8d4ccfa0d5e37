"""One learning run, whichever front end started it (oneshot.py, action_server.py).

A Job says what to run: a new algorithm from settings, or a run folder to continue
from its checkpoint. LearningRun does it: it waits for the simulators, runs the
algorithm against them with a checkpoint and a progress message after every
iteration, and writes the run folder at the end, also when it is interrupted, fails
or diverges. Its Outcome is what the front end reports (an exit code, a goal's
result).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ball_throw_interfaces.msg import LearningProgress
from msg_utils.batch import to_float64_array
from throw_learner import checkpoint
from throw_learner.algorithms import EpisodicSearch, run
from throw_learner.clients import EvaluationError, Interrupted
from throw_learner.interface import algorithm_from
from throw_learner.results import (RESULT_FILE, RunFolder, WriteError, default_run_name,
                                   new_run_dir, result_record, status_of, write_run)
from throw_sim.model import NUM_PARAMS

# The message of a probe goal's outcome (Learn.action): nothing was run.
PROBED = 'a probe (an empty algorithm): nothing was run'


# A checkpoint is written at most this often, and after a run's last iteration: a
# learner killed loses at most this much work (its resume does it again, bit-identically),
# and against a fast simulator (half a millisecond a batch) the file is not written at
# every iteration. An iteration is logged and published only once a checkpoint holds it.
CHECKPOINT_EVERY = 0.01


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


def job_from(values: dict, output_dir: str) -> Job:
    """The job a full set of settings asks for (ValueError/CheckpointError if bad; a
    folder another learner holds is FolderTaken, a ValueError). A resumed folder is
    held from here on: release() the job if it is not run."""
    if values['resume']:
        path = resume_folder(output_dir, values['resume'])
        algo, meta = checkpoint.load(path)  # first: a refused resume writes nothing
        return Job(algo, values['resume'], resumed=meta, folder=RunFolder(path))
    algo = algorithm_from(values, NUM_PARAMS)
    return Job(algo, values['run_name'] or default_run_name(algo.name, algo.seed), values)


def resume_folder(output_dir: str, name: str) -> Path:
    """output_dir/name, which must be a folder inside output_dir (name is a plain name,
    checked by its ParamSpec; a symbolic link out of output_dir is refused too)."""
    parent = Path(output_dir).resolve()
    path = parent / name
    if not path.is_dir():
        raise ValueError(f'resume: there is no run folder {name!r} in {output_dir}')
    if path.resolve().parent != parent:
        raise ValueError(f'resume: {path} leads out of {output_dir}')
    return path


def progress_message(algo: EpisodicSearch, stamp) -> LearningProgress:
    """The LearningProgress of the algorithm's last iteration."""
    h = algo.history[-1]
    msg = LearningProgress(algorithm=algo.name, trial=0, iteration=h.iteration,
                           evaluations=h.evaluations, mean_return=h.mean_return,
                           min_return=h.min_return, max_return=h.max_return,
                           converged=algo.converged)
    msg.header.stamp = stamp
    msg.mean = to_float64_array(algo.mean)
    msg.std = to_float64_array(algo.std)
    return msg


class LearningRun:
    """A job against the simulators of `evaluator`, as the node's settings say.

    progress_of(algo) is the LearningProgress of the algorithm's last iteration, which is
    published on `publisher` (the action's feedback carries it too); recorder_subscribed()
    says whether the run's recorder, if it has one, still listens. should_stop() ends the run between
    iterations (and its waits); stopped_by() then says why, for the record.
    """

    def __init__(self, job: Job, evaluator, settings: dict, log, progress_of, publisher,
                 recorder_subscribed=lambda: True, should_stop=lambda: False,
                 stopped_by=lambda: 'stopped by a signal', feedback=None):
        self.job, self.evaluator, self.settings, self.log = job, evaluator, settings, log
        self.progress_of, self.publisher = progress_of, publisher
        self.progress_topic = publisher.topic_name
        self.recorder_subscribed = recorder_subscribed
        self.should_stop, self.stopped_by, self.feedback = should_stop, stopped_by, feedback

    def services(self) -> str:
        return ', '.join(self.evaluator.listed) or 'any EvaluatePolicy service'

    def wait_for_simulators(self) -> str:
        """Vet the simulators within service_timeout: '' once the run has one, else why not."""
        v, evaluator = self.settings, self.evaluator
        timeout = v['service_timeout']
        self.log.info(f'waiting up to {timeout} s for {self.services()}')
        without = evaluator.start(timeout)
        usable = evaluator.usable()
        if not usable:
            if not evaluator.is_up():
                return (f'{self.services()} did not appear within {timeout} s: is throw_sim '
                        'running, in the same ROS_DOMAIN_ID?')
            return 'no simulator to use: ' + '; '.join(
                f'{name}: {why}' for name, why in without.items() if why) \
                if any(without.values()) else f'no EvaluatePolicy server answered within {timeout} s'
        for name, why in without.items():
            # a server of another model was warned about when it was judged
            if why and not evaluator.vetting.excluded(name):
                self.log.warning(f'starting without {name}: {why} (it joins the run if it '
                                 'comes)')
        return ''

    def go(self) -> Outcome:
        """Run the job and write its run folder; the folder is let go at the end."""
        try:
            return self.already_finished() or self._go()
        finally:
            self.job.release()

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

    def _go(self) -> Outcome:
        v, log, evaluator, job = self.settings, self.log, self.evaluator, self.job
        failure = self.wait_for_simulators()
        if failure:
            return Outcome('failed', failure)
        if v['recorder'] and not evaluator.spinner.wait_until(self.recorder_subscribed,
                                                              v['service_timeout']):
            return Outcome('failed', f'the recorder {v["recorder"]} did not subscribe to '
                           f'{self.progress_topic} within {v["service_timeout"]} s')
        dim = evaluator.num_params()
        if dim is None:
            return Outcome('failed', f'the server of {evaluator.usable()[0]} declares no integer '
                           'parameter num_params, so the length of a parameter vector is unknown')
        algo = job.algo
        if dim != algo.dim and job.resumed:
            return Outcome('failed', f'the checkpoint of {job.run_name} is of a {algo.dim}-'
                           f'parameter policy; {self.services()} takes {dim}')
        if dim != algo.dim:
            algo = algorithm_from(job.settings, dim)
        model = evaluator.model_config()
        # as the checkpoint reads it back (JSON: tuples become lists)
        model_facts = json.loads(json.dumps(asdict(model))) if model is not None else None
        if model is None:
            log.info(f'the server of {self.services()} has no throw model: no throw figure')
        earlier = (job.resumed or {}).get('run', {})
        if job.resumed and earlier.get('model') != model_facts:
            was, now = earlier.get('model') or {}, model_facts or {}
            differ = sorted(k for k in set(was) | set(now) if was.get(k) != now.get(k))
            return Outcome('failed', f'{job.run_name} was run against another model than '
                           f'{self.services()} serves now (it differs in '
                           f'{", ".join(differ) or "having one"})')
        fingerprint = evaluator.fingerprint()
        if job.resumed and earlier.get('model_fingerprint') not in (None, fingerprint):
            return Outcome('failed', f'{job.run_name} was run against {earlier["model_fingerprint"]}, '
                           f'and {self.services()} serves {fingerprint} now: the same parameters, '
                           'another model (was its model file edited?)')
        renamed = ''
        if job.folder is None:
            try:
                job.folder, renamed = new_run_dir(v['output_dir'], job.run_name)
            except (OSError, ValueError) as exc:
                return Outcome('failed', f'cannot make the run folder: {exc}')
            if renamed:
                log.warning(renamed)
        run_dir = job.folder.path
        resumed_at = earlier.get('resumed_at', []) + ([len(algo.history)] if job.resumed else [])
        bags = earlier.get('bags', []) + ([v['bag']] if v['bag'] else [])
        if job.resumed:
            log.info(f'resuming {run_dir} after iteration {len(algo.history)}')
        log.info(f'{algo.name} {algo.params()} seed {algo.seed}')
        start = time.perf_counter()
        before = earlier.get('wall_time_s', 0.0)

        unsent = []  # (log line, progress) of the iterations no checkpoint holds yet
        last = {'data': None, 'written': -math.inf}  # the checkpoint not yet written

        def saved(data):
            """The call that writes checkpoint `data`, then logs and publishes the
            iterations it holds: what the learner said it did is always on disk."""
            said = unsent[:]
            del unsent[:]

            def send():
                checkpoint.write(run_dir, data)
                for line, msg in said:
                    log.info(line)
                    self.publisher.publish(msg)
                    if self.feedback is not None:
                        self.feedback(msg)
                if v['recorder'] and not self.recorder_subscribed():
                    raise RecorderGone(f'the recorder {v["recorder"]} no longer subscribes to '
                                       f'{self.progress_topic}; stopping, so that the run is not '
                                       'left half recorded')
            return send

        def on_iteration(algo):
            # What the checkpoint and the progress say is fixed here, at the tell; they
            # go out while the next batch is out (algorithms.run), at most every
            # CHECKPOINT_EVERY s and after the last iteration.
            data = checkpoint.snapshot(algo, {'model': model_facts,
                                            'model_fingerprint': fingerprint,
                                            'resumed_at': resumed_at,
                                            'bags': bags,
                                            'wall_time_s': before + time.perf_counter() - start})
            h = algo.history[-1]
            unsent.append((f'iteration {h.iteration:3d}: average return {h.mean_return:.6g}, '
                           f'best {h.max_return:.6g}, evaluations {h.evaluations}',
                           self.progress_of(algo)))
            streams = v['publish_mean'] and np.all(np.isfinite(algo.mean))
            now = time.monotonic()
            if not streams and now - last['written'] < CHECKPOINT_EVERY:
                last['data'] = data
                return None
            last['data'], last['written'] = None, now
            if not streams:
                return saved(data)
            saved(data)()  # a streamed throw is a request of its own: not beside a batch
            evaluator.evaluate(algo.mean, publish=True)
            return None

        def flush():
            data, last['data'] = last['data'], None
            if data is not None:
                saved(data)()

        failure, interrupted = '', ''
        try:
            try:
                run(algo, evaluator, on_iteration, should_stop=self.should_stop)
            except OSError:
                raise  # the checkpoint cannot be written: not tried again
            except BaseException:
                flush()  # what was done before it stopped is kept
                raise
            flush()
            if self.should_stop() and not algo.stop():
                interrupted = self.stopped_by()
        except EvaluationError as exc:
            failure = str(exc)
        except OSError as exc:
            failure = f'cannot write the checkpoint: {exc}'
        except Interrupted:
            interrupted = self.stopped_by()
        wall = before + time.perf_counter() - start
        final_return = self.final_policy_return(algo, interrupted or failure)
        extra = {'model_fingerprint': fingerprint,
                 'evaluate_services': evaluator.listed, 'servers': evaluator.report(),
                 'bag': bags[0] if bags else None,
                 'bags': bags, 'resumed_at': resumed_at, 'run_dir': str(run_dir)}
        if renamed:
            extra['renamed'] = renamed
        record = result_record(algo, backend='ros', model=model, wall_time=wall,
                               final_policy_return=final_return,
                               interrupted=interrupted or failure, extra=extra)
        try:
            kept = write_run(run_dir, record, algo.final_policy, model)
        except WriteError as exc:
            kept = exc.kept
            failure = failure or str(exc)
        kept = tuple(f for f in (checkpoint.FILE, *kept) if (run_dir / f).is_file())
        if failure:
            return Outcome('failed', failure, algo, record, run_dir, kept)
        return Outcome(record['status'], interrupted or algo.diverged_reason, algo, record,
                       run_dir, kept)

    def final_policy_return(self, algo, broken: str) -> float:
        policy = algo.final_policy
        if broken or not np.all(np.isfinite(policy)):
            return math.nan
        try:
            return float(self.evaluator.evaluate(policy)[0][0])
        except (EvaluationError, Interrupted):
            return math.nan
