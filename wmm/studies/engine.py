"""Running a study on Dask distributed: submit the runs, store the rows as they finish.

With no client and no scheduler address, a :class:`distributed.LocalCluster` of worker
processes (one thread each) runs the study and is closed at the end. With an address (or a
client), the runs go to that cluster: the same code runs on dask-jobqueue or Kubernetes.

The Dask scheduler reschedules the run of a worker that dies; after ``retries`` deaths
(its ``distributed.scheduler.allowed-failures``) the run is recorded as failed with the
cause. Finished rows are written in batches (:class:`~wmm.studies.store.Store`); on Ctrl-C,
or any error of the client, the rows in hand are written before it stops.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import queue
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin

from wmm.exceptions import InvalidArgumentError
from wmm.studies import spec as spec_mod
from wmm.studies.execute import blank_row, execute
from wmm.studies.spec import Run, Spec
from wmm.studies.store import Store


def run(spec: Spec | str | Path | dict, out: str | Path, client=None, *,
        workers: int | None = None, scheduler: str | None = None, retries: int = 2,
        batch_size: int = 16, flush_seconds: float = 5.0, progress: bool = True,
        echo: Callable[[str], None] | None = None, max_runs: int | None = None) -> Path:
    """Run a study into ``out``; return the path of its Parquet dataset.

    Runs already stored in ``out`` are skipped (their ids are deterministic), so an
    interrupted study goes on where it stopped when run again.

    Args:
        spec: A :class:`~wmm.studies.spec.Spec`, a TOML file's path or text, or a dict.
        out: The study's directory.
        client: A ``distributed.Client`` to submit to (its cluster is left running).
        workers: Worker processes of the local cluster [-] (default: the cores).
        scheduler: Address of a running Dask scheduler, e.g. ``tcp://host:8786``.
        retries: Times a run is rescheduled when its worker dies, before it is failed.
        batch_size: Rows per Parquet file, at most.
        flush_seconds: Longest time a finished row waits to be written [s].
        progress: Show a progress bar (runs done, failed, remaining; rate; ETA).
        echo: Where the messages go (``print`` when None).
        max_runs: The most runs the study may have (``[study] max_runs``, or
            :data:`~wmm.studies.spec.DEFAULT_MAX_RUNS`, when None).

    Raises:
        SpecError: A spec that cannot run, or has more than ``max_runs`` runs, before any
            run starts.
        StudyMismatchError: ``out`` holds another study's rows.
        KeyboardInterrupt: On Ctrl-C, after the finished rows are stored.
    """
    echo = echo or print
    if not isinstance(spec, Spec):
        spec = spec_mod.load(spec, max_runs=max_runs)
    elif max_runs is not None:
        spec = dataclasses.replace(spec, max_runs=spec_mod.check_max_runs(max_runs))
    _check_engine(client, workers, scheduler, retries, batch_size, flush_seconds)
    runs = spec.runs()
    store = Store(out, spec)
    try:
        if store.removed:
            echo(f"wmm sweep: removed {len(store.removed)} temporary file"
                 f"{'s' * (len(store.removed) > 1)} a killed writer left: "
                 f"{', '.join(str(p.relative_to(store.path)) for p in store.removed[:3])}"
                 f"{', ...' if len(store.removed) > 3 else ''}")
        for moved, reason in store.quarantined:
            echo(f"wmm sweep: moved the unreadable {moved.name} ({reason}) to {moved.parent}; "
                 "its runs run again")
        todo = [r for r in runs if r.run_id not in store.stored]
        echo(f"wmm sweep: {len(runs)} runs, {len(runs) - len(todo)} stored, {len(todo)} to run "
             f"-> {store.runs_dir}")
        if todo:
            with _client(client, workers, scheduler, retries) as dask_client:
                echo(f"wmm sweep: Dask dashboard at {dask_client.dashboard_link}")
                _execute(dask_client, todo, store, batch_size, flush_seconds, progress, echo)
    finally:
        store.close()
    return store.runs_dir


def _check_engine(client, workers, scheduler, retries, batch_size, flush_seconds) -> None:
    if client is not None and scheduler is not None:
        raise InvalidArgumentError("scheduler: give a client or a scheduler address, not both")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise InvalidArgumentError(f"workers: expected an integer >= 1, got {workers!r}")
    if workers is not None and (client is not None or scheduler is not None):
        raise InvalidArgumentError("workers: sets the local cluster's size; an existing "
                                   "cluster has its own")
    if scheduler is not None and not (isinstance(scheduler, str) and "://" in scheduler):
        raise InvalidArgumentError(f"scheduler: expected an address like tcp://host:8786, "
                                   f"got {scheduler!r}")
    for name, value, low in (("retries", retries, 0), ("batch_size", batch_size, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InvalidArgumentError(f"{name}: expected an integer >= {low}, got {value!r}")
    if not (isinstance(flush_seconds, (int, float)) and flush_seconds > 0):
        raise InvalidArgumentError(f"flush_seconds: expected a positive time [s], got "
                                   f"{flush_seconds!r}")


@contextlib.contextmanager
def _client(client, workers: int | None, scheduler: str | None, retries: int) -> Iterator:
    """The client to submit to: the one given, one to ``scheduler``, or a local cluster's."""
    import dask
    from distributed import Client, LocalCluster

    if client is not None:
        yield client
        return
    if scheduler is not None:
        with Client(scheduler, timeout="20s") as remote:
            yield remote
        return
    cluster = local = None
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": retries}), \
                _interrupts_held():
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                   threads_per_worker=1, processes=True, dashboard_address=":0")
            local = Client(cluster)
            local.register_plugin(IgnoreInterrupts(), name="wmm-ignore-interrupts")
        yield local
    finally:
        # a second Ctrl-C does not stop the closing halfway, and what Dask logs while its
        # workers and scheduler close under one another (a heartbeat cut short) is not shown
        with _interrupts_held(), _dask_quiet():
            if local is not None:
                local.close()
            if cluster is not None:
                cluster.close()


#: The loggers of what a local cluster runs: the scheduler, the nannies, the workers.
_DASK_LOGGERS = ("distributed", "tornado", "asyncio")


def _dask_loggers() -> list[logging.Logger]:
    names = [name for name in logging.root.manager.loggerDict
             if any(name == top or name.startswith(f"{top}.") for top in _DASK_LOGGERS)]
    return [logging.getLogger(name) for name in dict.fromkeys([*_DASK_LOGGERS, *names])]


def silence_dask() -> dict[str, int]:
    """Silence this process's Dask loggers (and tornado's, asyncio's); return their levels.

    A cluster that closes logs what its parts see of one another going away: a worker's
    heartbeat cut short by its own closing comes as an ERROR with a traceback, though
    nothing failed. Every run's row is stored by then.
    """
    levels = {}
    for logger in _dask_loggers():
        levels[logger.name] = logger.level
        logger.setLevel(logging.CRITICAL + 1)
    return levels


@contextlib.contextmanager
def _dask_quiet() -> Iterator[None]:
    """Silence this process's Dask loggers while a local cluster closes (then as before)."""
    levels = silence_dask()
    try:
        yield
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


#: The signals held back while a local cluster starts or stops.
_HELD = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def _interrupts_held() -> Iterator[None]:
    """Hold Ctrl-C, SIGTERM and SIGHUP back while a local cluster starts or closes.

    An interrupt in the middle of :class:`distributed.LocalCluster`'s start-up leaves it half
    built, and its workers, started while Ctrl-C is on its way to the whole process group,
    print their own tracebacks. Here SIGINT is blocked in this thread (the worker processes
    started meanwhile inherit the block, until :class:`IgnoreInterrupts` ignores it), and the
    three signals are only noted; at the end the first one noted is acted on as its own
    handler would have: Ctrl-C raises KeyboardInterrupt there, once the cluster is whole.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from multiprocessing import resource_tracker

    noted: list[int] = []

    def note(signum: int, frame: object) -> None:
        noted.append(signum)

    handlers: dict[int, Any] = {}  # what signal.signal returned: a handler, SIG_DFL, SIG_IGN
    sig: int
    for sig in _HELD:
        handler = signal.getsignal(sig)
        if handler not in (signal.SIG_IGN, None):  # ignored (nohup), or not Python's
            handlers[sig] = signal.signal(sig, note)
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    try:
        # started before the block: starting it unblocks SIGINT in the thread that does
        resource_tracker.ensure_running()
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending Ctrl-C is noted here
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    if noted:
        sig, handler = noted[0], handlers[noted[0]]
        if callable(handler):
            handler(sig, None)
        else:  # SIG_DFL: what the signal does by default (ends the process)
            signal.raise_signal(sig)


class IgnoreInterrupts(WorkerPlugin):
    """The local cluster's workers ignore SIGINT; the client handles it; they close quietly.

    Ctrl-C reaches the terminal's whole process group, and the client stores the rows and
    closes the cluster. Registered as a plugin, it holds for workers the nanny restarts too.
    """

    def setup(self, worker) -> None:
        """Ignore SIGINT in this worker process (and drop one held back at its start)."""
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    def teardown(self, worker) -> None:
        """Silence the worker's Dask loggers as it closes.

        A worker tears its plugins down before it stops its heartbeat and closes its comms,
        so a heartbeat still on its way then fails and logs a traceback at ERROR ("Failed to
        communicate with scheduler during heartbeat"), on the terminal of the ``wmm sweep``
        that a Ctrl-C stopped: not an error of the study.
        """
        silence_dask()


def _execute(client, todo: list[Run], store: Store, batch_size: int, flush_seconds: float,
             progress: bool, echo: Callable[[str], None]) -> None:
    """Submit ``todo`` and store the rows as they come, at least every ``flush_seconds``.

    The futures finish in a feeder thread (``as_completed``) that fetches their rows and
    hands them over a queue, so the main thread can write a batch on time even while every
    run is still going, and Ctrl-C lands in the main thread, never inside a Dask call.
    """
    from distributed import as_completed
    from tqdm.auto import tqdm

    series = str(store.series_dir.absolute()) if store.spec.save_series else None
    token = uuid.uuid4().hex[:8]  # a key of this submission only, never an older result
    futures = {client.submit(execute, r, series, key=f"wmm-run-{r.run_id}-{token}",
                             pure=False): r for r in todo}
    finished: queue.Queue = queue.Queue()
    feeder = threading.Thread(target=_feed, args=(as_completed(futures), futures, finished),
                              daemon=True)
    feeder.start()
    buffer: list[dict] = []
    failed = done = 0
    last_flush = time.monotonic()
    bar = tqdm(total=len(todo), unit="run", disable=not progress, dynamic_ncols=True)

    def flush() -> None:
        nonlocal buffer, last_flush
        store.append([r for r in buffer if r["run_id"] not in store.stored])
        buffer, last_flush = [], time.monotonic()

    try:
        while True:
            wait = max(0.05, flush_seconds - (time.monotonic() - last_flush))
            try:
                row = finished.get(timeout=wait)
            except queue.Empty:
                if buffer:
                    flush()
                continue
            if row is None:
                break
            done += 1
            failed += row["status"] != "completed"
            buffer.append(row)
            bar.set_postfix(done=done - failed, failed=failed, remaining=len(todo) - done,
                            refresh=False)
            bar.update(1)
            if len(buffer) >= batch_size or time.monotonic() - last_flush >= flush_seconds:
                flush()
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        flush()
        bar.close()
        if done < len(todo):
            echo(f"wmm sweep: stopped with {done} of {len(todo)} runs done and stored; run "
                 "the same command again to go on")
    echo(f"wmm sweep: {done - failed} completed, {failed} failed or stopped early")


def _feed(completed, runs: dict, finished: queue.Queue) -> None:
    """Hand over each finished run's row, fetched in this thread.

    Ctrl-C reaches the main thread only, so it never lands inside Dask's ``sync`` (a
    result's fetch), where distributed logs a ``NameError`` traceback of its own when
    interrupted at the wrong moment.
    """
    try:
        for future in completed:
            if future.cancelled():  # the scheduler went away: not a result, not stored
                continue
            finished.put(_row(runs[future], future))
    finally:
        finished.put(None)


def _row(run_: Run, future) -> dict:
    """The row of a finished future: its result, or the failed run and its cause."""
    from distributed import KilledWorker

    try:
        return future.result()
    except KilledWorker as exc:
        return blank_row(run_, "worker-lost", f"the worker running it died too often "
                                              f"(KilledWorker: {exc})")
    except Exception as exc:
        return blank_row(run_, "error", f"{type(exc).__name__}: {exc}")
