"""Run a study on dask workers: a local cluster by default, or any running dask.distributed scheduler.

The driver plans the members, writes (or reopens) the store, submits a bounded number of tasks at a time and
writes each result as it arrives (``as_completed``), so an interrupted run loses nothing that finished and
running the same command again resumes it.  For a real cluster start a scheduler and workers (or use
dask-jobqueue's ``SLURMCluster`` / ``PBSCluster`` and pass its ``scheduler_address``) and give ``--scheduler``.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from solver.simulation import check_gauges

from . import cost, store
from .inputs import member_path, member_scene, warm_up_inputs
from .params import member_hash, members, varied
from .status import STATUS_DONE, STATUS_FAILED, STATUS_INVALID, STATUS_NAMES, STATUS_UNSTABLE
from .study import Study
from .task import failed_member, reference_footprint, run_member, solver_version

NOT_DONE = (STATUS_FAILED, STATUS_INVALID, STATUS_UNSTABLE)     # stored with a reason; --retry-failed runs again

COMPILING = "compiling solver kernels (first run only, cached afterwards) ..."
COLD_AFTER = 2.0        # s: a warm-up still running after this long is compiling (loading the cache: ~0.4 s)


@dataclass
class RunReport:
    computed: list
    counts: dict            # status name (done, failed, invalid, unstable) -> members computed in this run
    skipped: int
    wall: float
    solver_time: float
    task_time: float
    workers: int
    setup: float = 0.0      # s: cluster start-up excluded, workers loading the numba cache and the study

    @property
    def done(self) -> int:
        return self.counts.get("done", 0)

    @property
    def failed(self) -> int:
        """Members computed in this run that are not done (failed, invalid or unstable)."""
        return sum(n for k, n in self.counts.items() if k != "done")

    @property
    def overhead_fraction(self) -> float:
        """Share of the workers' wall time not spent inside the solver (scheduling, serialisation, zarr)."""
        busy = self.wall * self.workers
        return 1.0 - self.solver_time / busy if busy > 0 else float("nan")

    @property
    def idle_fraction(self) -> float:
        """Share of the workers' wall time spent outside any task: scheduling, the driver's writes, and
        workers idle at the end while the last members finish."""
        busy = self.wall * self.workers
        return 1.0 - self.task_time / busy if busy > 0 else float("nan")

    @property
    def members_per_minute(self) -> float:
        return 60.0 * len(self.computed) / self.wall if self.wall > 0 else float("nan")


def run_members(study: Study, batch: list, threads: int = 1) -> list:
    """A task of several members (for members much shorter than the ~10 ms scheduling round trip).

    Each member runs on ``threads`` numba threads (1 by default: ensemble parallelism, one simulation per
    worker, beats threading one run, and a worker per core with 2 threads each would oversubscribe the cores).
    numba's thread count is per calling thread, so it is set here, in the thread that runs the task.
    """
    import numba
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    return [run_member(study, i, v, h) for i, v, h in batch]


def warm_up(study: Study, values: dict, orders=(1,)) -> float:
    """Run the study's code paths once on a coarse copy of its scene (:func:`ensemble.inputs.warm_up_inputs`),
    in this process, so that numba compiles (or loads from its cache) the kernels the members use, once for each
    order of the scheme in ``orders``.  Returns the seconds it took.

    It runs on one numba thread, as the members do (:func:`run_members`): the compiled code does not depend on
    the thread count, and on a grid this small the threads' synchronisation would cost more than the work
    (seconds instead of a tenth of one on a busy 2-core machine)."""
    import numba

    from solver import simulate
    t0 = time.perf_counter()
    sc, material, pp, num = warm_up_inputs(study, values)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for order in orders:
            simulate(sc, material, num["t_end"], order=order, cfl=num["cfl"], pore_pressure=pp,
                     split=study.split_for(order), gauges=study.outputs.gauges)
    finally:
        numba.set_num_threads(threads)
    return time.perf_counter() - t0


def warm_up_here(study: Study, values: dict, orders=(1,), say=None) -> float:
    """:func:`warm_up` in the driver, before any worker starts, so that workers load the cache instead of each
    compiling.  When numba's cache is cold (the warm-up is still running after :data:`COLD_AFTER` seconds) it
    says so once, on one line of stderr: the message, then the seconds it took.  A warm-up that fails is not
    fatal: the members then compile what they need, or fail as data with their reasons."""
    say = say or (lambda text, end="\n": print(text, end=end, file=sys.stderr, flush=True))
    lock = threading.Lock()
    state = dict(done=False, told=False)

    def tell():
        with lock:
            if not state["done"]:
                state["told"] = True
                say(COMPILING, end="")

    t0 = time.perf_counter()
    timer = threading.Timer(COLD_AFTER, tell)
    timer.daemon = True
    timer.start()
    error = None
    try:
        warm_up(study, values, orders)
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}"
    with lock:
        state["done"] = True
    timer.cancel()
    took = time.perf_counter() - t0
    if error is not None:
        say(f"{' ' if state['told'] else ''}(the warm-up run failed: {error})")
    elif state["told"]:
        say(f" {took:.0f} s")
    return took


def _warm_up_worker(study: Study, values: dict, orders) -> None:
    try:
        warm_up(study, values, orders)
    except Exception:           # the members report what is wrong, as data
        pass


def check_out(out: Path, fresh: bool) -> None:
    """Refuse an ``--out`` that exists and is not a runout store: it is neither resumed nor, with ``fresh``,
    deleted (``--out .`` must never remove a working directory); and a new ``--out`` whose folder is not a
    writable folder (a path under a file), before the study's members are drawn."""
    if not out.exists() and not out.is_symlink():
        parent = out.resolve().parent
        if not parent.is_dir():
            what = "does not exist" if not parent.exists() else "is not a folder"
            raise ValueError(f"--out {out}: the folder it would be made in, {parent}, {what}")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise ValueError(f"--out {out}: the folder {parent} is not writable")
        return
    if out.is_symlink() and fresh:
        raise ValueError(f"--out {out} is a symbolic link; give the store's own path to replace it")
    if not store.is_store(out):
        what = "a folder" if out.is_dir() else "a file" if out.exists() else "a broken link"
        raise ValueError(f"--out {out} is {what} that is not a runout results store; refusing to "
                         f"{'delete' if fresh else 'write into'} it: give a new path, or a store to resume")


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def local_cluster(n_workers: int, processes: bool = True):
    """The local cluster a run starts without ``--scheduler``: one single-threaded worker process per core and
    the dask dashboard (bokeh) on a free port, the link the run prints."""
    from distributed import LocalCluster
    # the cluster's own log lines are silenced: member failures are recorded per member, a dead worker
    # surfaces here as an error, and what is left is noise such as heartbeats racing the shutdown
    return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes, dashboard_address=":0",
                        silence_logs=logging.CRITICAL)


# the progress bar: members done of the total, then the rate in members per minute and the expected time left
BAR_FORMAT = ("{l_bar}{bar}| {n_fmt}/{total_fmt} members [{elapsed} elapsed, {per_minute} members/min, "
              "{remaining} left{postfix}]")


def _per_minute(n: int, elapsed: float, rate: float | None) -> str:
    """Members per minute: tqdm's smoothed rate (members per second) where it has one, else n / elapsed."""
    r = 60.0 * rate if rate else (60.0 * n / elapsed if elapsed > 0 else float("nan"))
    return "?" if not np.isfinite(r) else f"{r:.3g}"


def progress_bar(total: int, **kw):
    """A tqdm bar over ``total`` members that shows members per minute and the expected time left
    (:data:`BAR_FORMAT`; off where stderr is not a terminal, unless ``disable=False``)."""
    from tqdm import tqdm

    class MemberBar(tqdm):
        @property
        def format_dict(self):
            d = super().format_dict
            d["per_minute"] = _per_minute(d["n"], d["elapsed"], d.get("rate"))
            return d

    kw.setdefault("disable", None)
    return MemberBar(total=total, unit="member", smoothing=0.1, bar_format=BAR_FORMAT, **kw)


def plan(study: Study, limit: int | None, table: dict | None = None):
    """(parameter table, member values, member hashes, how many to run); ``table`` is :func:`members` of the
    study where the caller already drew it."""
    table = members(study) if table is None else table
    n = table["_n"]
    names = varied(study)
    base = study.nominal_values()
    version = solver_version()
    rows = []
    for i in range(n):
        v = dict(base)
        v.update({k: float(table[k][i]) for k in names})
        rows.append(v)
    hashes = np.array([member_hash(study, v, version) for v in rows], dtype=np.int64)
    todo_limit = n if limit is None else min(n, limit)
    return table, rows, hashes, todo_limit


def run_study(study: Study, out, workers: int | None = None, scheduler: str | None = None,
              limit: int | None = None, retry_failed: bool = False, batch: int = 1, progress: bool = True,
              fresh: bool = False, accept_cost: bool = False) -> RunReport:
    """Run (or resume) the study's members into the store ``out``.  Refuses, before anything is written, an
    ``out`` that is not a store of this study, a store another run is writing, and a study whose estimated cost
    (:mod:`ensemble.cost`) exceeds a limit unless ``accept_cost``."""
    if not str(out).strip():
        raise ValueError(f"--out must name a results store (a new path, or a store to resume), got {str(out)!r}")
    out = Path(out)
    check_out(out, fresh)
    drawn = members(study)
    n = int(drawn["_n"])
    if n > cost.MAX_MEMBERS and not accept_cost:     # before plan, whose hashes take minutes for 1e7 members
        raise ValueError(f"design: {n:,} members exceed the limit of {cost.MAX_MEMBERS:,} for one store; split "
                         f"the study, or pass --accept-cost to go on")
    table, rows, hashes, todo_limit = plan(study, limit, drawn)
    over = cost.check(cost.estimate(study, n, rows), out)
    if over and not accept_cost:
        raise ValueError("the study is too costly to run as it is: " + "; ".join(over) +
                         ". Pass --accept-cost to run it anyway")
    template_scene = member_scene(study, rows[0])
    try:
        check_gauges(study.outputs.gauges, template_scene.terrain)
    except ValueError as exc:
        raise ValueError(f"outputs.{exc}") from None
    member_path(study, template_scene)                  # the thalweg and the reference read, before any write
    reference_footprint(study, template_scene.terrain)
    remote = connect(scheduler) if scheduler else None      # before anything is written
    try:
        if fresh and out.exists():
            store.StoreLock(out).check()         # never delete a store another run is writing
            shutil.rmtree(out)
        if not out.exists():
            store.create(out, study, table, hashes, template_scene)
        with store.StoreLock(out):
            return _run_locked(study, out, workers, remote, retry_failed, batch, progress, table, rows, hashes,
                               todo_limit)
    finally:
        if remote is not None:
            remote.close()


def connect(scheduler: str):
    """A dask client of the scheduler at ``scheduler``; ValueError (exit 2 from the CLI) if it cannot be reached,
    so that a run with a wrong address writes nothing."""
    from distributed import Client
    try:
        return Client(scheduler, timeout="20s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ValueError(f"--scheduler {scheduler}: cannot reach a dask scheduler there ({type(exc).__name__}: "
                         f"{exc}); start one (dask scheduler), or leave out --scheduler to run on a local "
                         f"cluster") from None


# A member whose task died with its worker (killed by the OS for memory, a crash in compiled code, or a
# neighbour's doing) becomes a suspect: suspects are submitted again one at a time, never two together, up to
# this many times, before the member is stored as failed with the reason.  An innocent member that shared a
# worker with a killer is then computed, and the killer fails after WORKER_DEATH_RETRIES + 1 tries.
WORKER_DEATH_RETRIES = 2


def _run_locked(study, out, workers, remote, retry_failed, batch, progress, table, rows, hashes,
                todo_limit) -> RunReport:
    attrs, status, stored_hash = store.open_status(out)
    if attrs.get("study_digest") != store.study_digest(study) or status.size != len(rows):
        raise ValueError(f"--out {out}: this store was written by a different study or design "
                         f"({attrs.get('study_name')!r}, {status.size} members); give another --out, or --fresh "
                         f"to replace it")
    if attrs.get("solver_version") != solver_version():
        was = attrs.get("solver_version") or attrs.get("source", "an unknown solver")
        raise ValueError(f"--out {out}: this store holds members of solver {was}, and this is solver "
                         f"{solver_version()}; members of two solvers must not mix in one store: give another "
                         f"--out, or --fresh to replace it")
    todo, skipped = [], 0
    for i in range(todo_limit):
        same = stored_hash[i] == hashes[i]
        if status[i] == STATUS_DONE and same:
            skipped += 1
        elif status[i] in NOT_DONE and same and not retry_failed:
            skipped += 1
        else:
            todo.append(i)

    from distributed import Client, as_completed
    nominal = study.nominal_values()
    orders = sorted({study.member_numerics(rows[i])["order"] for i in todo})
    if todo:
        warm_up_here(study, nominal, orders, say=None if progress else (lambda text, end="\n": None))
    cluster = None
    scheduler = remote.scheduler.address if remote is not None else None
    if remote is not None:
        client = remote
    else:
        n_workers = workers or os.cpu_count() or 1
        cluster = local_cluster(n_workers)
        client = Client(cluster)
    writer = store.Writer(out)
    t_setup = time.perf_counter()
    run_id = f"{time.time():.6f}-{os.getpid()}"
    computed, solver_time, task_time = [], 0.0, 0.0
    counts = dict.fromkeys(STATUS_NAMES[1:], 0)
    t0, nw = None, 0
    try:
        nw = max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})))
        if progress:
            print(f"dask dashboard: {client.dashboard_link}  ({nw} workers)", flush=True)
        if todo:
            client.run(_warm_up_worker, study, nominal, orders)     # each worker loads the kernels numba cached
        client.run(_ignore_sigint)
        batches = [[(i, rows[i], int(hashes[i])) for i in todo[k:k + batch]] for k in range(0, len(todo), batch)]
        t0 = time.perf_counter()        # steady state: from the first submission to the last write
        it = iter(batches)
        ac = as_completed()
        batch_of = {}
        deaths, suspects, suspect_key = {}, deque(), [None]

        def submit(b):
            # the study travels with each task (a few kB), not scattered once: data scattered to one worker dies
            # with it, and every task queued after would fail with "lost dependencies"
            fut = client.submit(run_members, study, b, pure=False)
            batch_of[fut.key] = b
            ac.add(fut)
            return fut.key

        for b in [next(it) for _ in range(min(2 * nw, len(batches)))]:
            submit(b)
        bar = None
        if progress:
            bar = progress_bar(len(todo))
        for fut in ac:
            b = batch_of.pop(fut.key, None)
            if fut.key == suspect_key[0]:
                suspect_key[0] = None
            try:
                results = fut.result()
            except Exception as exc:     # the task itself died (a worker killed by the OS, KilledWorker, ...)
                results = []
                for m in b:
                    deaths[m[0]] = deaths.get(m[0], 0) + 1
                    if deaths[m[0]] <= WORKER_DEATH_RETRIES:
                        suspects.append(m)
                    else:
                        results.append(failed_member(m[0], m[2], f"{type(exc).__name__}: {exc} (its task died "
                                                     f"{deaths[m[0]]} times, the last {WORKER_DEATH_RETRIES} "
                                                     f"with no other suspect running)"))
            fut.release()
            nxt = next(it, None)
            if nxt is not None:
                submit(nxt)
            if suspects and suspect_key[0] is None:
                suspect_key[0] = submit([suspects.popleft()])
            for ds1 in results:
                i = int(ds1.member.values[0])
                writer.write(ds1)
                store.log_run(out, dict(run=run_id, member=i, status=int(ds1["status"].values[0])))
                computed.append(i)
                task_time += float(ds1.attrs.get("task_wall_time", 0.0))
                code = int(ds1["status"].values[0])
                counts[STATUS_NAMES[code]] += 1
                if code == STATUS_DONE:
                    solver_time += float(ds1["wall_time"].values[0])
                else:
                    store.record_failure(out, i, ds1.attrs.get("reason", ""))
                if bar is not None:
                    bar.set_postfix(done=counts["done"], failed=len(computed) - counts["done"],
                                    running=ac.count(), refresh=False)
                    bar.update(1)
        if bar is not None:
            bar.close()
    finally:
        t_end = time.perf_counter()
        t0 = t_end if t0 is None else t0
        wall = t_end - t0
        setup = t0 - t_setup
        store.log_run(out, dict(run=run_id, finished=True, n=len(computed), wall=wall, setup=setup, workers=workers,
                                scheduler=scheduler, version=solver_version()))
        client.close()
        if cluster is not None:
            cluster.close()
    return RunReport(computed, counts, skipped, wall, solver_time, task_time, nw, setup)
