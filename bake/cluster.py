"""Several scenes baked as tasks on Dask distributed (``penumbra bake A B C ...``).

Each scene is planned here (manifest, input digests, step keys: cheap), then
every step that the shared cache lacks becomes one task keyed by its step key,
so a step that two scenes share (the BRDF LUT, an environment) is one task and
runs once; each scene's assembly is a task that depends on its steps. Workers
write step results into the shared content-addressed cache (``<out>/.cache``
or ``--cache``), atomically (write to a temporary name, rename), and tasks pass
only keys between them, never arrays. The assembly reads the steps back from
the cache and writes the pack atomically, byte-identical to the serial bake
(same step results, same assembly code).

Faults: a scene whose manifest or step fails is reported in one line while the
others finish; a worker that dies mid-task is replaced and its task run again
by the scheduler (``distributed.scheduler.allowed-failures``); steps are
deterministic, so the retry writes the same bytes.

Cluster: ``scheduler`` (or ``$PENUMBRA_SCHEDULER``, ``tcp://HOST:PORT``) names an
existing one; otherwise a ``LocalCluster`` with ``workers`` processes (default:
one per core), one thread each. docs/bake.md, "Baking many scenes on a cluster".
"""

from __future__ import annotations

import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from bake.cache import StepCache
from penumbra_core.errors import PenumbraError

SCHEDULER_ENV = "PENUMBRA_SCHEDULER"
#: Fault injection for the tests: "<label substring>|<marker file>" kills the worker running the first
#: step whose label matches (SIGKILL, as an OOM killer would), once: the marker file records that it happened.
FAULT_ENV = "PENUMBRA_FAULT_KILL_STEP"


@dataclass
class SceneOutcome:
    source: str
    pack: Path | None = None
    error: str | None = None
    steps: int = 0
    seconds: float = 0.0


@dataclass
class ClusterReport:
    scenes: list[SceneOutcome] = field(default_factory=list)
    steps_run: int = 0
    steps_cached: int = 0
    workers: int = 0
    seconds: float = 0.0

    @property
    def failed(self) -> list[SceneOutcome]:
        return [s for s in self.scenes if s.error is not None]


def _maybe_die(label: str) -> None:
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    needle, marker = spec.split("|", 1)
    if needle in label:
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        os.close(fd)
        os.kill(os.getpid(), signal.SIGKILL)


def run_step(job, cache_location: str) -> dict:
    """Task: run one step unless the shared cache has it; store the result there. Returns a small summary."""
    from bake.pipeline import _run_job, _summary

    cache = StepCache(Path(cache_location))
    cached = cache.load(job.step, job.key)
    if cached is not None:
        return {"label": job.label, "ran": False, "summary": _summary(cached), "seconds": 0.0}
    _maybe_die(job.label)
    started = time.perf_counter()
    result, _ = _run_job(job)
    cache.store(job.step, job.key, result)
    return {"label": job.label, "ran": True, "summary": _summary(result), "seconds": time.perf_counter() - started}


def assemble_scene(manifest, digests, jobs, build_key: str, pack_path: str, cache_location: str, *steps) -> str:
    """Task: read the scene's steps from the cache, assemble the pack and write it atomically."""
    from bake.pack_writer import write_pack_atomic
    from bake.pipeline import assemble

    cache = StepCache(Path(cache_location))
    results = {}
    for job in jobs:
        result = cache.load(job.step, job.key)
        if result is None:
            raise PenumbraError(f"{manifest.path}: step {job.label} is missing from the cache {cache_location}")
        results[job.key] = result
    data = assemble(manifest, digests, jobs, results, build_key)
    path = Path(pack_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_pack_atomic(path, data)
    return str(path)


def _client(scheduler: str | None, workers: int | None):
    distributed = __import__("distributed")
    scheduler = scheduler or os.environ.get(SCHEDULER_ENV)
    if scheduler:
        return distributed.Client(scheduler), None
    n = workers or os.cpu_count() or 1
    cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=40)
    return distributed.Client(cluster), cluster


def bake_many(sources: list, out, *, scheduler: str | None = None, workers: int | None = None,
              cache: str | Path | None = None, use_cache: bool = True, stream=None, quiet: bool = False,
              client=None) -> ClusterReport:
    """Bake every source (folder, scene.toml, .glb/.gltf/.obj) into ``out/<scene>.pack`` on a Dask cluster."""
    from bake.manifest import load_manifest
    from bake.pipeline import _existing_build_key, _plan, input_digests, pack_build_key

    stream = stream if stream is not None else sys.stderr

    def say(message: str) -> None:
        if not quiet:
            print(message, file=stream, flush=True)

    started = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache_location = str(Path(cache) if cache is not None else out / ".cache")
    if not use_cache:
        import tempfile
        cache_location = tempfile.mkdtemp(prefix="penumbra-cluster-cache-", dir=out)
    report = ClusterReport()
    planned = []
    for source in sources:
        outcome = SceneOutcome(source=str(source))
        report.scenes.append(outcome)
        try:
            manifest = load_manifest(source)
            for warning in manifest.warnings:
                say(f"warning: {warning}")
            for note in manifest.notes:
                say(f"info: {note}")
            digests = input_digests(manifest)
            jobs = _plan(manifest, digests)
        except PenumbraError as exc:
            outcome.error = str(exc)
            continue
        build_key = pack_build_key(manifest, digests, jobs)
        pack_path = out / f"{manifest.name}.pack"
        outcome.pack = pack_path
        outcome.steps = len(jobs)
        if use_cache and _existing_build_key(pack_path) == build_key:
            say(f"{pack_path}: up to date")
            continue
        planned.append((outcome, manifest, digests, jobs, build_key, pack_path))

    names = [p[1].name for p in planned]
    duplicates = {n for n in names if names.count(n) > 1}
    for item in planned:
        if item[1].name in duplicates:
            item[0].error = f"{item[1].path}: scene name {item[1].name!r} is baked by another source too"
    planned = [p for p in planned if p[0].error is None]

    if planned:
        own_client = client is None
        cluster = None
        if own_client:
            client, cluster = _client(scheduler, workers)
        try:
            report.workers = len(client.scheduler_info().get("workers", {}))
            _run(client, planned, cache_location, report, say)
        finally:
            if own_client:
                client.close()
                if cluster is not None:
                    cluster.close()
    if not use_cache:
        import shutil
        shutil.rmtree(cache_location, ignore_errors=True)
    report.seconds = time.perf_counter() - started
    return report


def _run(client, planned, cache_location: str, report: ClusterReport, say) -> None:
    from distributed import as_completed

    import uuid

    run = uuid.uuid4().hex[:12]  # task keys are unique to this run: across runs, the cache is what is shared
    step_futures = {}  # step key → future (one task per distinct step)
    scene_futures = {}
    total_steps = 0
    for outcome, manifest, digests, jobs, build_key, pack_path in planned:
        deps = []
        for job in jobs:
            if job.key not in step_futures:
                step_futures[job.key] = client.submit(run_step, job, cache_location, key=f"step-{job.key}-{run}",
                                                      pure=False, retries=0)
                total_steps += 1
            deps.append(step_futures[job.key])
        future = client.submit(assemble_scene, manifest, digests, jobs, build_key, str(pack_path), cache_location,
                               *deps, key=f"pack-{manifest.name}-{run}", pure=False)
        scene_futures[future.key] = (future, outcome)
    owners = {}
    for outcome, manifest, digests, jobs, build_key, pack_path in planned:
        for job in jobs:
            owners.setdefault(job.key, []).append(outcome)
    done_steps = done_scenes = 0
    total_scenes = len(scene_futures)
    by_key = {f.key: k for k, f in step_futures.items()}
    for future in as_completed(list(step_futures.values()) + [f for f, _ in scene_futures.values()]):
        if future.key in scene_futures:
            _, outcome = scene_futures[future.key]
            done_scenes += 1
            try:
                future.result()
                outcome.seconds = 0.0
                say(f"[scenes {done_scenes}/{total_scenes}] {outcome.pack}: written")
            except Exception as exc:  # noqa: BLE001 - a failing scene is reported, the others go on
                if outcome.error is None:
                    outcome.error = _one_line(exc)
                say(f"[scenes {done_scenes}/{total_scenes}] {outcome.source}: FAILED: {outcome.error}")
            continue
        done_steps += 1
        try:
            info = future.result()
        except Exception as exc:  # noqa: BLE001
            message = _one_line(exc)
            for outcome in owners.get(by_key[future.key], []):
                outcome.error = outcome.error or message
            say(f"[steps {done_steps}/{total_steps}] FAILED: {message}")
            continue
        if info["ran"]:
            report.steps_run += 1
        else:
            report.steps_cached += 1
        say(f"[steps {done_steps}/{total_steps}] {info['label']}: {info['summary']}"
            + (f" ({info['seconds']:.2f} s)" if info["ran"] else " (cached)"))


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, PenumbraError):
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")
