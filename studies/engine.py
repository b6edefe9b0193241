"""The study engine: plan a sweep, run it serially or on Dask, store every row.

>>> from sensorplan.studies import engine
>>> study = engine.load_study("demo")
>>> plan = engine.make_plan(study, quick=True)
>>> outcome = engine.run_plan(plan, "results/demo")      # doctest: +SKIP

Execution is serial in-process by default. ``workers=N`` starts a
``dask.distributed.LocalCluster`` of N single-threaded worker processes;
``scheduler=ADDRESS`` submits to an existing Dask cluster. Either way the
parent process receives each finished row and commits it to the store at once,
so the store has exactly one writer, and results are bit-for-bit those of the
serial run: every row's seed is a function of (study, point, replicate) only.
"""
from __future__ import annotations

import asyncio
import hashlib
import os
import sqlite3
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from sensorplan.models import validation
from sensorplan.models.errors import INTERRUPT_STATUSES, InputError, Interrupted, SolverInterrupted
from sensorplan.studies import grid
from sensorplan.studies import registry
from sensorplan.studies.store import FILENAME, RESERVED, Store, encode_arrays, export, inspect, table
from sensorplan.studies.progress import Progress
from sensorplan.studies.study import Study

if TYPE_CHECKING:
    import pandas as pd


# ------------------------------------------------------------ finding studies


CATALOG = "sensorplan.studies.catalog"


def study_names() -> list[str]:
    """The names of the registered studies, sorted (no study module is imported)."""
    return list(registry.entries(CATALOG))


def discover(names=None) -> tuple[dict[str, Study], dict[str, str]]:
    """The registered studies (``STUDY`` of each module of :mod:`sensorplan.studies.catalog`), by name,
    and the modules that fail to load (module name -> error), which never hide the others.

    Only the modules of ``names`` are imported when it is given.
    """
    studies, broken = {}, {}
    for name, entry in registry.entries(CATALOG).items():
        if names is not None and name not in names:
            continue
        try:
            studies[name] = _catalog_study(entry)
        except Exception as exc:  # noqa: BLE001 - one broken study module must not disable the CLI
            broken[entry.file_stem] = (str(exc) if isinstance(exc, InputError) and exc.field == "study"
                                       else f"fails to import: {describe_error(exc)}")
    return studies, broken


def _catalog_study(entry: registry.Entry) -> Study:
    study = getattr(entry.load(), "STUDY", None)
    if not isinstance(study, Study):
        raise InputError("study", f"{entry.module} defines no STUDY = Study(...)")
    if study.name != entry.name:
        raise InputError("study", f"{entry.module} defines study {study.name!r}; its file must be named "
                                  f"{study.name.replace('-', '_')}.py")
    return study


def catalog() -> dict[str, Study]:
    """The registered studies that import, by name (see :func:`discover`)."""
    return discover()[0]


def load_study_file(path) -> Study:
    """The ``STUDY`` of a user's own Python file.

    The module is registered with cloudpickle to be pickled *by value*, so
    Dask workers (local or remote) run its code without importing the file.
    """
    module = registry.load_file(path, "study", prefix="sensorplan_user_study")
    study = getattr(module, "STUDY", None)
    if not isinstance(study, Study):
        raise InputError("study", f"{path} defines no STUDY = Study(...)")
    import cloudpickle

    cloudpickle.register_pickle_by_value(module)
    return study


def load_study(name_or_path: str) -> Study:
    """A catalog study by name (only its module is imported), or a study file by path (``.py``)."""
    if name_or_path.endswith(".py") or "/" in name_or_path:
        return load_study_file(name_or_path)
    known = registry.entries(CATALOG)
    if name_or_path not in known:
        raise InputError("study", f"unknown study {name_or_path!r}; registered: {', '.join(known) or 'none'}")
    return _catalog_study(known[name_or_path])


# ------------------------------------------------------------ planning


@dataclass(frozen=True)
class Plan:
    """A validated sweep: the study, its (overridden) grid, replicates, seed and tasks."""

    study: Study
    grid: dict
    replicates: int
    base_seed: int
    quick: bool
    tasks: list = field(repr=False)

    @property
    def n_points(self) -> int:
        """Points swept: the grid's product less the study's excluded points."""
        return len({task.point_key for task in self.tasks}) if self.tasks else 0

    def describe(self) -> dict:
        described = {"study": self.study.name, "version": self.study.version, "quick": self.quick,
                     "grid": self.grid, "replicates": self.replicates, "base_seed": self.base_seed,
                     "points": self.n_points, "rows": len(self.tasks)}
        if self.study.exclude:
            described["exclude"] = [dict(rule) for rule in self.study.exclude]
        return described


def study_grid(study: Study, quick: bool) -> dict:
    """The study's own grid, checked.

    The quick grid takes ``quick_grid``'s values; axes of ``grid`` left out of
    ``quick_grid`` take their first value, and axes only in ``quick_grid``
    (e.g. a smaller particle count where ``run`` has a default) are added.
    """
    full = {name: grid.check_axis(name, values, f"study {study.name}: grid")
            for name, values in study.grid.items()}
    if not quick:
        return full
    quick_axes = {name: grid.check_axis(name, values, f"study {study.name}: quick_grid")
                  for name, values in study.quick_grid.items()}
    return {**{name: quick_axes.get(name, values[:1]) for name, values in full.items()}, **quick_axes}


def make_plan(study: Study, quick: bool = False, set_items: Sequence[str] = (), config: str | None = None,
              seed: int | None = None, replicates: int | None = None) -> Plan:
    """Validate everything about a sweep before anything is written.

    Parameters
    ----------
    study : Study
    quick : bool
        Use ``quick_grid`` and ``quick_replicates``.
    set_items : list of str
        ``--set axis=v1,v2`` items (values coerced by the type of the axis' own values).
    config : str, optional
        Path of a TOML / YAML / JSON file ``grid = {axis = [...]}``, ``replicates``, ``seed``
        (``--set`` wins over the file).
    seed : int, optional
        Offset added to the study's base seed (``--seed``; wins over the file's ``seed``).
    replicates : int, optional
        Replicates per point (wins over ``--set replicates=`` and the file).
    """
    if not isinstance(study.name, str) or not study.name.strip():
        raise InputError("study", "a study needs a non-empty name")
    base = study_grid(study, quick)
    axes = [*study.grid, *(k for k in study.quick_grid if k not in study.grid)]
    kinds = {name: grid.axis_kind([*study.grid.get(name, ()), *study.quick_grid.get(name, ())]) for name in axes}
    overrides = grid.parse_config(grid.read_config(config), kinds, config) if config else {}
    overrides.update(grid.parse_set(set_items, kinds))
    if replicates is not None:
        overrides["replicates"] = grid.check_replicates(replicates, "--replicates")
    if seed is not None:
        overrides["seed"] = grid.check_seed(seed, "--seed")
    count = overrides.pop("replicates", study.quick_replicates if quick else study.replicates)
    count = grid.check_replicates(count, f"study {study.name}: replicates")
    offset = overrides.pop("seed", 0)
    chosen = {**base, **overrides}
    grid.check_size(chosen, count, "--set" if set_items else f"--config {config}" if config else "replicates")
    base_seed = int(getattr(study, "seed", 0)) + offset
    return Plan(study, chosen, count, base_seed, quick, grid.tasks(study, chosen, count, base_seed))


# ------------------------------------------------------------ one task


def _flatten(point: Mapping, output) -> tuple[dict, dict]:
    if not isinstance(output, Mapping):
        raise TypeError(f"run() must return a dict of metrics, got {type(output).__name__}")
    metrics, arrays = {}, {}
    for key, value in output.items():
        if key == "arrays":
            if not isinstance(value, Mapping):
                raise TypeError("run()['arrays'] must be a dict of name -> ndarray")
            arrays = {str(k): np.asarray(v) for k, v in value.items()}
            continue
        if not isinstance(key, str) or key in RESERVED or key in point:
            raise TypeError(f"metric name {key!r} is reserved or collides with an axis")
        if isinstance(value, np.generic):
            value = value.item()
        if value is not None and not isinstance(value, (bool, int, float, str)):
            raise TypeError(f"metric {key!r} is a {type(value).__name__}; metrics are flat scalars "
                            "(put arrays under the key 'arrays')")
        metrics[key] = value
    return metrics, arrays


def describe_error(exc: BaseException) -> str:
    """``Type: message`` on one line (the same on every process, for the store's ``error`` column)."""
    message = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {message}" if message else type(exc).__name__


def describe_traceback(exc: BaseException, frames: int = 6) -> str:
    """The last ``frames`` frames of the traceback (stored beside the error, not exported)."""
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__, limit=-frames))


_LOADED: dict = {}


def _unpickle_run(payload: bytes):
    """The study's ``run`` from its cloudpickle payload, loaded once per process."""
    key = hashlib.sha256(payload).hexdigest()
    if key not in _LOADED:
        import cloudpickle

        _LOADED[key] = cloudpickle.loads(payload)
    return _LOADED[key]


def execute_remote(study_name: str, payload: bytes, point: Mapping, seed: int) -> dict:
    """:func:`execute` on a Dask worker: ``run`` arrives cloudpickled (by value for user files).

    An interrupt on the worker comes back as status ``interrupted``: the parent stops, stores nothing.
    """
    try:
        run = _unpickle_run(payload)
    except Exception as exc:  # noqa: BLE001 - e.g. a module the worker cannot import
        return {"study": study_name, "status": "failed", "metrics": {}, "arrays": None,
                "error": f"cannot load the study on the worker: {describe_error(exc)}", "elapsed_s": None}
    try:
        return execute(study_name, run, point, seed)
    except KeyboardInterrupt as exc:
        return {"study": study_name, "status": "interrupted", "error": describe_error(exc)}


def execute_chunk_remote(study_name: str, payload: bytes, items: Sequence[tuple]) -> list[dict]:
    """:func:`execute_remote` of several ``(point, seed)`` rows in one Dask task (tiny rows, chunked)."""
    return [execute_remote(study_name, payload, point, seed) for point, seed in items]


def execute(study_name: str, run, point: Mapping, seed: int) -> dict:
    """Run one (point, seed), on whichever process; never raises for the study's own errors.

    Ctrl-C is not the study's error: a ``KeyboardInterrupt``, or a metric
    ``*status`` holding a solver's interrupt status (a native solver that caught
    Ctrl-C itself), raises :class:`~sensorplan.models.errors.Interrupted`, so
    an interrupted solve is never stored as a result.
    """
    start = time.perf_counter()
    try:
        metrics, arrays = _flatten(point, run(dict(point), seed))
        _raise_if_interrupted(metrics)
        record = {"status": "ok", "metrics": metrics, "arrays": encode_arrays(arrays), "error": None}
    except SystemExit as exc:  # a study calling sys.exit() must not end the sweep as a success
        record = {"status": "failed", "metrics": {}, "arrays": None,
                  "error": f"run() called sys.exit({exc.code!r})", "traceback": describe_traceback(exc)}
    except Exception as exc:  # noqa: BLE001 - a failing point is data, not a crash
        record = {"status": "failed", "metrics": {}, "arrays": None, "error": describe_error(exc),
                  "traceback": describe_traceback(exc)}
    record["study"] = study_name
    record["elapsed_s"] = time.perf_counter() - start
    return record


def _raise_if_interrupted(metrics: Mapping) -> None:
    for key, value in metrics.items():
        if key.endswith("status") and isinstance(value, str) and value in INTERRUPT_STATUSES:
            raise SolverInterrupted(key, value)


# ------------------------------------------------------------ execution


def connect(workers: int | None = None, scheduler: str | None = None):
    """A Dask client (a new LocalCluster of ``workers`` processes, or ``scheduler``), or None for serial."""
    if workers is None and scheduler is None:
        return None
    if workers is not None and scheduler is not None:
        raise InputError("--workers", "give either --workers or --scheduler, not both")
    from dask.distributed import Client, LocalCluster

    from sensorplan.studies import cluster

    if scheduler is not None:
        return cluster.connect(scheduler)
    local = LocalCluster(n_workers=cluster.check_workers(workers), processes=True, threads_per_worker=1,
                         dashboard_address=None, silence_logs=40)
    return Client(local)


def close(client) -> None:
    """Close a client, and the LocalCluster it started (never a user's own cluster)."""
    if client is None:
        return
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()


@dataclass
class Outcome:
    """What a sweep did: counts, wall time and the tidy table of the plan's rows."""

    plan: Plan
    out: Path
    computed: int
    skipped: int
    failed: int
    wall_time_s: float
    frame: object = field(repr=False, default=None)


def pending_tasks(plan: Plan, statuses: Mapping[str, str], resume: bool, retry_failed: bool) -> list:
    if not resume:
        return list(plan.tasks)
    keep = {"ok"} if retry_failed else {"ok", "failed"}
    return [t for t in plan.tasks if statuses.get(t.param_hash) not in keep]


def check_out(out, study_name: str) -> Path:
    """Check the output folder without creating anything (InputError on a problem)."""
    path = Path(validation.path_name("--out", out))
    if path.exists() and not path.is_dir():
        raise InputError("--out", f"{out} exists and is not a folder")
    if path.is_dir():
        others = [s for s in inspect(path / FILENAME) if s != study_name]
        if others:
            raise InputError("--out", f"{out} holds results of study {others[0]!r}; choose another folder")
    parent = next((p for p in [path, *path.parents] if p.exists()), Path("."))
    if not os.access(parent, os.W_OK):
        raise InputError("--out", f"cannot create {out}: {parent} is not writable")
    return path


def prepare_out(out, study_name: str) -> Path:
    """Check, then create the output folder."""
    path = check_out(out, study_name)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", f"cannot create {out}: {exc.strerror or exc}") from None
    return path


def run_plan(plan: Plan, out, client=None, resume: bool = True, retry_failed: bool = False,
             quiet: bool = False, overall=None) -> Outcome:
    """Run the plan's pending rows into ``out/results.sqlite`` and export the tables.

    Parameters
    ----------
    plan : Plan
    out : path
        Output folder (created if needed).
    client : dask.distributed.Client, optional
        Run on this cluster; serial in-process when None.
    resume : bool
        Skip rows already stored for this plan (``--no-resume`` clears the study's rows first).
    retry_failed : bool
        Recompute the rows stored as failed.
    quiet : bool
        No progress output.
    overall : progress.Reproduction, optional
        The reproduction this sweep is part of (its progress lines count all studies).
    """
    (outcome,) = run_plans([(plan, out)], client, resume, retry_failed, quiet, overall)
    return outcome


def run_plans(jobs: Sequence[tuple[Plan, object]], client=None, resume: bool = True, retry_failed: bool = False,
              quiet: bool = False, overall=None):
    """Run several ``(plan, out)`` sweeps in order; yield each :class:`Outcome` as its last row is stored.

    Serially the sweeps run one after the other. On Dask they share one bounded window of
    tasks: the next study's rows are submitted as soon as the current one has none left to
    submit, so the workers never wait for a study's last, longest rows. Rows and seeds are
    those of separate runs (:func:`run_plan`), so tables are identical.
    """
    sweeps = [_Sweep(plan, out, resume, retry_failed, quiet, overall) for plan, out in jobs]
    done = 0  # outcomes are yielded in plan order
    try:
        for sweep, task, record in _results(sweeps, client):
            sweep.put(task, record)
            while done < len(sweeps) and sweeps[done].complete:
                yield sweeps[done].finish()
                done += 1
        for sweep in sweeps[done:]:  # the trailing sweeps with nothing to compute
            sweep.open()
            yield sweep.finish()
    except SchedulerLost as exc:
        sweep = next(s for s in sweeps if s.store is not None)  # rows are submitted only from open sweeps
        kept = len(sweep.store.statuses(sweep.plan.study.name))
        raise InputError("--scheduler", f"lost the Dask scheduler ({exc}): {kept} rows stored in {sweep.folder}; "
                                        "rerun to resume") from None
    finally:
        for sweep in sweeps:
            sweep.close()


class _Sweep:
    """One study's part of :func:`run_plans`: its store, pending rows and progress, opened on first use."""

    def __init__(self, plan: Plan, out, resume: bool, retry_failed: bool, quiet: bool, overall):
        self.plan, self.out = plan, out
        self.resume, self.retry_failed, self.quiet, self.overall = resume, retry_failed, quiet, overall
        self.store = self.progress = None
        self.todo: list = []
        self.stored = 0
        self.finished = False

    def open(self) -> list:
        """Create the folder and store, start the run; returns the rows to compute."""
        if self.store is not None:
            return self.todo
        self.start = time.perf_counter()
        self.folder = prepare_out(self.out, self.plan.study.name)
        self.store = Store(self.folder, writer=True)
        name = self.plan.study.name
        if not self.resume:
            self.store.clear(name)
        self.run_id = self.store.start_run(name, self.plan.describe())
        self.todo = pending_tasks(self.plan, self.store.statuses(name), self.resume, self.retry_failed)
        self.end = self.start if not self.todo else None
        self.progress = Progress(name, len(self.todo), skipped=len(self.plan.tasks) - len(self.todo),
                                 quiet=self.quiet, overall=self.overall)
        return self.todo

    @property
    def complete(self) -> bool:
        """Every pending row is stored (the sweep is opened and not yet finished)."""
        return self.store is not None and not self.finished and self.stored == len(self.todo)

    def put(self, task, record) -> None:
        _put(self.store, task, record)
        self.stored += 1
        self.progress.update(record["status"] == "ok")
        if self.stored == len(self.todo):
            self.end = time.perf_counter()

    def finish(self) -> Outcome:
        wall = self.end - self.start
        self.store.finish_run(self.run_id, wall)
        try:
            frame = export_table(self.store, self.plan.study.name, self.plan.tasks, self.folder)
        except OSError as exc:
            raise InputError("--out", f"cannot write the tables in {self.folder}: {exc.strerror or exc}; the rows "
                                      "in results.sqlite are intact: free space and rerun to export") from None
        self.finished = True
        self.close()
        failed = int((frame["status"] == "failed").sum()) if len(frame) else 0
        return Outcome(self.plan, self.folder, len(self.todo), len(self.plan.tasks) - len(self.todo), failed,
                       wall, frame)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.close()
        if self.store is not None:
            self.store.close()
            self.store = None


def stored_rows(plan: Plan, out):
    """The tidy table of ``plan``'s rows stored in ``out`` and the wall time of their last run
    (no rows and None when ``out`` holds no store)."""
    if not (Path(out) / FILENAME).is_file():
        return table(plan.study.name, plan.tasks, []), None
    with Store(out) as store:
        last = store.last_plan(plan.study.name)
        rows = store.rows(plan.study.name, {t.param_hash for t in plan.tasks})
    return table(plan.study.name, plan.tasks, rows), (last[1] if last else None)


def export_table(store: Store, study_name: str, tasks: Sequence, folder) -> "pd.DataFrame":
    """The tidy table of the stored rows of ``tasks``, written to ``folder`` (results.csv, results.parquet)."""
    frame = table(study_name, tasks, store.rows(study_name, {t.param_hash for t in tasks}))
    export(frame, folder)
    return frame


def reload_last_run(study: Study, out) -> tuple[dict, float | None, "pd.DataFrame"]:
    """The plan, wall time and table of the last run of ``study`` stored in ``out`` (tables re-exported).

    Raises InputError (``--out``) if ``out`` holds no run of the study.
    """
    folder = Path(out)
    if not (folder / FILENAME).is_file():
        raise InputError("--out", f"no {FILENAME} in {folder}; run `sensorplan study run {study.name}` first")
    with Store(folder) as store:
        stored = store.last_plan(study.name)
        if stored is None:
            raise InputError("--out", f"{folder} holds no run of study {study.name!r}")
        plan, wall = stored
        tasks = grid.tasks(study, plan["grid"], plan["replicates"], plan["base_seed"])
        return plan, wall, export_table(store, study.name, tasks, folder)


def _put(store, task, record) -> None:
    """Commit one row; a full disk (or file-size limit) stops the sweep with the stored count."""
    try:
        store.put(task, record)
    except (sqlite3.Error, OSError) as exc:
        try:
            kept = len(store.statuses(record["study"]))
        except sqlite3.Error:
            kept = "the committed"
        raise InputError("--out", f"cannot write {store.path}: {exc}; {kept} rows stored are intact: "
                                  "free space and rerun to resume") from None


class SchedulerLost(Exception):
    """The Dask scheduler went away (killed, network lost) during a sweep."""


def _dask_records(study_name: str, future, count: int) -> list[dict]:
    """The records of a finished future (a chunk of ``count`` rows); a stop (interrupt, lost scheduler) raises."""
    if future.status == "cancelled":
        raise SchedulerLost("the scheduler cancelled the work")
    if future.status == "error":
        exc = future.exception()
        if isinstance(exc, KeyboardInterrupt):
            raise Interrupted("interrupted on a worker")
        return [{"study": study_name, "status": "failed", "metrics": {}, "arrays": None,
                 "error": f"dask: {type(exc).__name__}: {exc}", "elapsed_s": None} for _ in range(count)]
    records = future.result()
    for record in records:
        if record["status"] == "interrupted":
            raise Interrupted(f"interrupted on a worker: {record['error']}")
    return records


def _results(sweeps: Sequence[_Sweep], client):
    """Yield ``(sweep, task, record)`` as rows finish: in order serially, as completed on Dask.

    A serial sweep pins OpenBLAS to one thread, as Dask's nannies do for their
    workers (``OPENBLAS_NUM_THREADS=1``), so both run the same arithmetic.
    """
    if client is None:
        from sensorplan.studies.blas import single_threaded_blas

        single_threaded_blas()
        for sweep in sweeps:
            study = sweep.plan.study
            for task in sweep.open():
                yield sweep, task, execute(study.name, study.run, task.point, task.seed)
        return
    yield from _DaskWindow(sweeps, client).results()


class _DaskWindow:
    """A bounded window of chunk tasks on a Dask cluster, fed by the sweeps in order.

    The scheduler never holds a huge sweep at once, and an interrupted parent leaves
    little work behind; when a sweep has no chunk left to submit the next sweep's first
    chunks take the free places.
    """

    def __init__(self, sweeps: Sequence[_Sweep], client):
        nthreads = client.nthreads()  # one scheduler round trip
        self.client, self.workers = client, sorted(nthreads)
        self.slots = max(1, sum(nthreads.values()))
        self.queue = list(sweeps)
        self.chunkers: dict = {}  # sweep -> (Chunker, pickled run)
        self.home: dict = {}  # (sweep, group) -> the worker it is kept on (its per-process caches stay warm)
        self.futures: dict = {}

    def results(self):
        from dask.distributed import as_completed

        self.completed = as_completed()
        for _ in range(max(4, 2 * self.slots)):
            self.submit_next()
        try:
            for future in self.completed:
                sweep, tasks = self.futures.pop(future)
                records = _dask_records(sweep.plan.study.name, future, len(tasks))
                future.release()
                self.chunkers[sweep][0].observe(records)
                self.submit_next()
                for task, record in zip(tasks, records):
                    yield sweep, task, record
        except (asyncio.CancelledError, OSError, TimeoutError) as exc:
            raise SchedulerLost(describe_error(exc)) from None
        finally:
            for future in self.futures:
                future.cancel()

    def submit_next(self) -> None:
        while self.queue:
            sweep = self.queue[0]
            if sweep not in self.chunkers:
                import cloudpickle

                todo = sweep.open()
                self.chunkers[sweep] = (Chunker(todo, self.slots, groups_of(sweep.plan.study, todo)),
                                        cloudpickle.dumps(sweep.plan.study.run))
            chunker, payload = self.chunkers[sweep]
            chunk = chunker.next()
            if chunk is not None:
                self.submit(sweep, payload, *chunk)
                return
            self.queue.pop(0)

    def submit(self, sweep: _Sweep, payload: bytes, group, tasks: list) -> None:
        where = {}
        if group is not None and self.workers:
            key = (id(sweep), group)
            self.home.setdefault(key, self.workers[len(self.home) % len(self.workers)])
            where = {"workers": [self.home[key]], "allow_other_workers": True}
        items = [(task.point, task.seed) for task in tasks]
        future = self.client.submit(execute_chunk_remote, sweep.plan.study.name, payload, items, pure=False, **where)
        self.futures[future] = (sweep, tasks)
        self.completed.add(future)


def groups_of(study: Study, todo: list) -> list:
    """Each task's group: the values of the study's ``shared_by`` axes (None: no grouping)."""
    axes = tuple(getattr(study, "shared_by", ()) or ())
    if not axes:
        return [None] * len(todo)
    return [tuple(task.point.get(axis) for axis in axes) for task in todo]


class Chunker:
    """Cuts the pending rows into Dask tasks of useful size.

    The first ``slots`` chunks are single rows; then a chunk holds as many rows
    as fit in :attr:`TARGET_S` seconds at the mean measured row time, at most
    :attr:`MAX_ROWS`, and never so many that fewer than two chunks per worker
    slot remain (a study with few, long rows still uses every worker). Rows of
    one group (:func:`groups_of`) are chunked together and in plan order, so a
    group's per-process cache (e.g. a precomputed Markov chain) is built once
    per worker it lands on. Chunking changes where rows run, never their
    seeds, so tables are identical for any chunk size.
    """

    TARGET_S = 2.0
    MAX_ROWS = 64

    def __init__(self, todo: list, slots: int, groups: list):
        self.slots = slots
        order: dict = {}
        for task, group in zip(todo, groups):
            order.setdefault(group, []).append(task)
        self.queues = list(order.items())  # [(group, [tasks...])], groups in first-appearance order
        self.left = len(todo)
        self.rows_timed, self.seconds = 0, 0.0
        self.turn = 0

    def observe(self, records: list) -> None:
        for record in records:
            if record.get("elapsed_s") is not None:
                self.rows_timed += 1
                self.seconds += float(record["elapsed_s"])

    def size(self) -> int:
        if self.rows_timed == 0:
            return 1
        mean = self.seconds / self.rows_timed
        wanted = int(self.TARGET_S / mean) if mean > 0 else self.MAX_ROWS
        fair = max(1, self.left // (2 * self.slots))
        return max(1, min(wanted, self.MAX_ROWS, fair))

    def next(self):
        """``(group, tasks)`` of the next chunk, or None when every row is out; groups take turns."""
        self.queues = [(g, q) for g, q in self.queues if q]
        if not self.queues:
            return None
        group, queue = self.queues[self.turn % len(self.queues)]
        self.turn += 1
        n = self.size()
        tasks, queue[:] = queue[:n], queue[n:]
        self.left -= len(tasks)
        return group, tasks
