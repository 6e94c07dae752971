"""Where the cases of a study run: one ``concurrent.futures.Executor`` shape, four back ends
(the cases of a sweep, the evaluations of an optimisation).

``make_executor(spec)`` understands:

=====================  ===========================================================
``serial``             in this process, one case after the other (no pickling)
``process[:N]``        a local process pool of N workers (default: every core this
                       process may use), started with ``forkserver`` where the
                       platform has it, else ``spawn`` -- never ``fork``: the
                       parent may already hold MuJoCo state, rendering contexts
                       or threads (tqdm, Dask) that a forked child would inherit
                       half-copied
``dask://host:port``   the workers of a running Dask scheduler
                       (``dask scheduler`` + ``dask worker tcp://host:port
                       --nthreads 1 --nworkers N`` on each machine, all with
                       afc-mujoco installed and the scenario files at the same
                       paths)
``dask-local[:N]``     a Dask ``LocalCluster`` of N single-threaded worker
                       processes on the loopback interface (no dashboard), its
                       housekeeping slowed for a few long CPU-bound tasks
                       (:data:`DASK_LOCAL_CONFIG`)
=====================  ===========================================================

A local pool has at most :data:`MAX_WORKERS_PER_CORE` workers per core: more
only compete for the cores and cost memory (each worker holds MuJoCo, numba's
kernels and the rig, ~150 MB).

Pools end with their parent.  :func:`study_executor` is how a study holds its
executor: on success it waits for the workers to finish; on an error, Ctrl-C or
SIGTERM it cancels what has not started and ends the workers at once (a process
pool's workers get SIGTERM; a Dask local cluster is closed).  Each process-pool
worker also watches the process that made the pool (a pidfd where Linux has one,
else a poll every 0.2 s) and exits within a moment of its end, however it ended
(SIGKILL included), so no worker -- and so no forkserver, which lives as long as
its workers -- is left running or holding the caller's pipes.

MuJoCo callbacks are process-global, so a process runs one simulation at a
time: parallelism is by processes only.  (A Dask worker started with several
threads still runs one case at a time -- :func:`afc_mujoco.studies.sweep.run_case`
holds a per-process lock -- so extra threads only idle; a warning says so.)

Every executor here has extra attributes the sweep driver reads:
``max_pending`` (how many tasks to keep submitted at once: enough to keep the
workers busy, few enough that Ctrl-C and the progress bar stay responsive),
``workers``, ``max_chunk`` (how many cases one task may carry: 1, except on
Dask, whose scheduler spends ~2-6 ms of CPU per task) and ``describe`` (a
line for manifest.json).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import os
import re
import select
import signal
import sys
import threading
import time

__all__ = ["make_executor", "study_executor", "stop_executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor",
           "ExecutorError", "default_workers", "worker_init", "EXECUTOR_HELP", "DASK_LOCAL_CONFIG",
           "MAX_WORKERS_PER_CORE", "DEFAULT_EXECUTOR", "add_executor_argument", "executor_spec", "announce"]

EXECUTOR_HELP = ("where the cases run [serial]: serial | process[:N] (N: all cores when left out) | "
                 "dask://host:port | dask-local[:N]")

#: What a study runs on when neither its flag nor its caller says: one case after the other.  A
#: pool of every core is slower on a machine others share (a 9-case sweep: 121 s on a busy
#: 2-core machine against 9 s serial), so parallelism is asked for, never assumed.
DEFAULT_EXECUTOR = "serial"

#: A local pool (``process:N``, ``dask-local:N``) has at most this many workers per core.
MAX_WORKERS_PER_CORE = 4


#: Dask settings of the clusters made here.  Cases are few and long (0.1-10 s
#: each), so Dask's housekeeping -- the 20 ms event-loop tick, the 10 ms
#: statistical profiler, the 500 ms system monitor, the nanny's 100 ms memory
#: check -- costs more than it gives: measured on 2 cores, it took 3.5 % of a
#: core in the parent (scheduler, nannies) and 2.7 % in each idle worker;
#: with these, 0.7 % and 0.3 %.
DASK_LOCAL_CONFIG = {
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.worker.profile.enabled": False,
}


class ExecutorError(ValueError):
    """A bad executor spec, a missing optional dependency or an unreachable scheduler."""


def default_workers() -> int:
    """The number of cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def _exit_with(parent: int) -> None:
    """Block until process ``parent`` has ended, then end this process at once."""
    try:
        fd = os.pidfd_open(parent)
    except (AttributeError, OSError):   # no pidfd (not Linux >= 5.3): poll
        fd = None
    if fd is not None:
        select.select([fd], [], [])
    else:
        while True:
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                break
            except PermissionError:
                pass
            time.sleep(0.2)
    os._exit(1)


def worker_init(batch_threads: int | None = None, parent: int | None = None) -> None:
    """Process initialiser: headless MuJoCo, then import the simulation once so the
    first case does not pay for it.  batch_threads: the threads a batch steps on in
    this worker (``AFC_MUJOCO_BATCH_THREADS``; one when the pool's workers fill the cores);
    parent: the pid of the process that made the pool -- this worker ends when it does."""
    # The pool ends its workers (SIGTERM: end quietly); Ctrl-C at a terminal reaches the whole
    # process group, and the parent alone decides what it means.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent is not None:
        threading.Thread(target=_exit_with, args=(parent,), name="afc-mujoco-parent-watch", daemon=True).start()
    os.environ.setdefault("MUJOCO_GL", "disable")
    if batch_threads is not None:
        os.environ.setdefault("AFC_MUJOCO_BATCH_THREADS", str(min(2, max(1, batch_threads))))
    import afc_mujoco.simulation  # noqa: F401


class SerialExecutor(cf.Executor):
    """Runs each submitted call at once in this process; returns a finished future."""

    max_pending = 1
    workers = 1
    max_chunk = 1
    describe = "serial"

    def submit(self, fn, /, *args, **kwargs):
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:  # KeyboardInterrupt & co. propagate
            future.set_exception(exc)
        return future


class ProcessExecutor(cf.ProcessPoolExecutor):
    """A ``ProcessPoolExecutor`` with a non-fork start method and :func:`worker_init`."""

    def __init__(self, workers: int | None = None, start_method: str | None = None):
        workers = workers or default_workers()
        if start_method is None:
            start_method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
        super().__init__(max_workers=workers, mp_context=multiprocessing.get_context(start_method),
                         initializer=worker_init, initargs=(max(1, default_workers() // workers), os.getpid()))
        self.workers = workers
        self.max_chunk = 1          # a process pool's per-task cost is ~0.1 ms
        self.max_pending = 2 * workers
        self.describe = f"process:{workers} ({start_method})"

    def terminate_workers(self) -> None:
        """SIGTERM every worker process now (the cases they run are lost)."""
        # Python 3.14 has this method; before it, the pool's processes are its ``_processes``.
        for p in list((getattr(self, "_processes", None) or {}).values()):
            with contextlib.suppress(OSError, ValueError, AttributeError):
                p.terminate()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        """As the pool's; with ``cancel_futures`` the running cases are ended too (their workers
        get SIGTERM), so nothing of the pool outlives an interrupt."""
        if cancel_futures:
            self.terminate_workers()
            # The workers are gone, so waiting is short; it lets the pool release its queues'
            # semaphores (else the resource tracker warns of leaked ones at exit).
            wait = True
        super().shutdown(wait=wait, cancel_futures=cancel_futures)


class DaskExecutor(cf.Executor):
    """A thin adapter over ``dask.distributed.Client.get_executor()`` that also closes
    the client (and the local cluster it owns) on shutdown."""

    def __init__(self, client, cluster=None, label: str = "dask", restore_log_level: int | None = None):
        self._client = client
        self._cluster = cluster
        self._log_level = restore_log_level
        # pure=False: two cases are never merged, even if their arguments were equal.
        self._inner = client.get_executor(pure=False)
        workers = client.scheduler_info(n_workers=-1)["workers"]
        threads = [w.get("nthreads", 1) for w in workers.values()]
        if any(t > 1 for t in threads):
            print(f"warning: {label}: workers with more than one thread run one case at a time per "
                  "process (MuJoCo callbacks are process-global); start them with --nthreads 1 "
                  "--nworkers N", file=sys.stderr)
        self.workers = max(1, len(threads))
        self.max_chunk = 8
        self.max_pending = max(8, 4 * len(threads))
        self.describe = f"{label} ({len(threads)} workers, {sum(threads)} threads)"

    def submit(self, fn, /, *args, **kwargs):
        return self._inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        try:
            self._inner.shutdown(wait=wait and not cancel_futures)
        finally:
            self._client.close()
            if self._cluster is not None:
                self._cluster.close()
            if self._log_level is not None:
                logging.getLogger("distributed").setLevel(self._log_level)
                self._log_level = None


def _dask():
    try:
        import distributed
    except ImportError:
        raise ExecutorError("the Dask executors need dask[distributed]: "
                            "pip install 'afc-mujoco[dask]'") from None
    return distributed


def _dask_local(workers: int) -> DaskExecutor:
    distributed = _dask()
    import dask
    # The cluster's scheduler and nannies live in this process: keep their INFO
    # lines off stderr (a root handler, e.g. absl's, would print them) while it runs.
    log = logging.getLogger("distributed")
    level = log.level
    log.setLevel(logging.WARNING)
    cluster = None
    try:
        # Read when the scheduler, nannies (which hand it to their workers) and
        # client are made.  Loopback only, no dashboard, and no fixed port (its
        # health server would default to 8787): two sweeps or test runs never collide.
        with dask.config.set(DASK_LOCAL_CONFIG):
            cluster = distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                # The workers' own log lines off stderr but the critical: a case's failure comes back
                # to the client (and into the results), and a cluster closed under running cases (an
                # interrupt) would otherwise print its workers' heartbeat errors after the one line.
                dashboard_address=None, worker_dashboard_address=None, silence_logs=logging.CRITICAL,
                scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
            client = distributed.Client(cluster)
        return DaskExecutor(client, cluster, label=f"dask-local:{workers}", restore_log_level=level)
    except BaseException:
        if cluster is not None:
            cluster.close()
        log.setLevel(level)
        raise


def _dask_remote(address: str, spec: str) -> DaskExecutor:
    distributed = _dask()
    try:
        client = distributed.Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise ExecutorError(f"--executor {spec}: cannot reach the Dask scheduler at {address}: {exc}") from None
    return DaskExecutor(client, label=spec)


def make_executor(spec: str | None = None) -> cf.Executor:
    """An executor for ``spec`` (see the module docstring); None means :data:`DEFAULT_EXECUTOR`.

    Raises :class:`ExecutorError` for a malformed spec, a missing Dask or an
    unreachable scheduler.  The caller shuts the executor down.
    """
    spec = (spec or DEFAULT_EXECUTOR).strip()
    if spec == "serial":
        return SerialExecutor()
    m = re.fullmatch(r"(process|dask-local)(?::(\d+))?", spec)
    if m:
        n = int(m.group(2)) if m.group(2) else default_workers()
        limit = MAX_WORKERS_PER_CORE * default_workers()
        if n < 1:
            raise ExecutorError(f"--executor {spec}: the number of workers must be >= 1")
        if n > limit:
            raise ExecutorError(f"--executor {spec}: at most {limit} workers here ({MAX_WORKERS_PER_CORE} per "
                                f"core, {default_workers()} cores); more only compete for the cores")
        return ProcessExecutor(n) if m.group(1) == "process" else _dask_local(n)
    m = re.fullmatch(r"dask://([^/:\s]+|\[[0-9a-fA-F:]+\]):(\d+)", spec)
    if m:
        return _dask_remote(f"tcp://{m.group(1)}:{m.group(2)}", spec)
    raise ExecutorError(f"--executor {spec!r}: unknown; expected {EXECUTOR_HELP.split(': ', 1)[1]}")


def add_executor_argument(p, what: str = "cases", workers_alias: bool = False) -> None:
    """The ``--executor SPEC`` option every parallel study takes (default :data:`DEFAULT_EXECUTOR`);
    with ``workers_alias`` also the deprecated ``--workers N`` (= ``process:N``; :func:`executor_spec`)."""
    p.add_argument("--executor", default=None, metavar="SPEC",
                   help=EXECUTOR_HELP.replace("the cases", f"the {what}") + "; results are identical whatever it is")
    if workers_alias:
        p.add_argument("--workers", type=int, default=None, metavar="N",
                       help="deprecated: --executor process:N (N = 1: serial)")


def executor_spec(args) -> str:
    """The executor spec of a study's command line: ``--executor``, else the deprecated
    ``--workers N`` (``process:N``, ``serial`` for 1; a one-line note on stderr), else
    :data:`DEFAULT_EXECUTOR`.  Both given, or ``--workers`` < 1: a ScenarioError (exit 2)."""
    from ..errors import ScenarioError
    spec, workers = getattr(args, "executor", None), getattr(args, "workers", None)
    if workers is not None:
        if spec is not None:
            raise ScenarioError([f"--workers {workers}: give --executor {spec} alone (--workers is its "
                                 "deprecated alias)"])
        if workers < 1:
            raise ScenarioError([f"--workers: must be >= 1, got {workers}"])
        spec = "serial" if workers == 1 else f"process:{workers}"
        print(f"note: --workers is deprecated; use --executor {spec}", file=sys.stderr)
    return spec if spec is not None else DEFAULT_EXECUTOR


def announce(ex, log=None) -> None:
    """The one stderr line saying which executor a study runs on (``log``: where, default stderr):
    ``note: executor serial`` (a study's ``--quiet`` silences it with its progress lines; the
    executor is in its manifest too)."""
    line = f"note: executor {getattr(ex, 'describe', ex)}"
    if log is None:
        print(line, file=sys.stderr, flush=True)
    else:
        log(line)


def stop_executor(ex: cf.Executor) -> None:
    """End ``ex`` now: nothing more starts and running cases end (a process pool's workers get
    SIGTERM; a Dask client and its local cluster are closed)."""
    with contextlib.suppress(Exception):
        ex.shutdown(wait=False, cancel_futures=True)


@contextlib.contextmanager
def study_executor(executor: "cf.Executor | str | None"):
    """``with study_executor(spec) as ex:`` -- the executor of a study (a spec for
    :func:`make_executor`, or a given executor, which is left to its owner).  A spec's executor
    is shut down at the end of the block: waiting for its workers when the block succeeds, at
    once (:func:`stop_executor`) when it raises or is interrupted.  A bad spec is a
    :class:`~afc_mujoco.errors.ScenarioError` (one line, exit 2)."""
    if isinstance(executor, cf.Executor):
        yield executor
        return
    from ..errors import ScenarioError
    try:
        ex = make_executor(executor)
    except ExecutorError as exc:
        raise ScenarioError([str(exc)]) from None
    try:
        yield ex
    except BaseException:
        stop_executor(ex)
        raise
    ex.shutdown(wait=True)
