"""Renders on a Ray cluster: a `pt` reference split into sample ranges over workers and merged
exactly, and sweeps of independent renders (benchmarks). Local by default (a Ray instance of this
machine's cores), a cluster with `address` ("HOST:PORT" of its head, or "auto").

    with RayWorkers(workers=2) as pool:
        ref = pool.reference("scenes/cornell-box.gltf", spp=4096, width=256, height=256)
        ref.image   # (H, W, 3) float32: the mean of samples [0, 4096), as one `pt` render of them

Why the merge is exact: `pt` indexes its samples (pixel (x, y), sample s draws from
Rng(hash(seed, pixel), s)), so the range [a, b) that a worker renders with first_sample=a, spp=b-a
holds the very samples that a single render of [0, n) adds up. The merge is the mean weighted by each
range's sample count; it differs from the single render only by the float rounding of the means.

The scene travels with the jobs (its file and the files it references, read from its folder only),
so workers need `manylights` installed but not the scene's folder.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import shutil
import struct
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np
import ray
import ray.exceptions

# Parameters of a sample range that the pool sets itself; a reference's params may not.
RANGE_PARAMS = ("spp", "first_sample", "threads", "time_budget_s")
DEFAULT_CHUNKS = 16  # sample ranges of a reference when chunk_spp is not given
IN_FLIGHT = 2  # jobs queued per worker, so that a worker never waits for the driver between jobs


# --------------------------------------------------------------------------------------------------
# The scene, shipped by content


@dataclass(frozen=True)
class SceneFiles:
    """A scene file and the files it references, as bytes; `key` names the content."""

    name: str  # the scene file's name, e.g. "cornell-box.gltf"
    files: dict[str, bytes]  # relative path -> content, the scene file among them
    key: str = ""

    @classmethod
    def read(cls, path: str | Path) -> SceneFiles:
        path = Path(path)
        data = path.read_bytes()
        folder = path.parent.resolve()
        files = {path.name: data}
        for uri in _external_uris(data, path.suffix.lower()):
            relative = unquote(uri)
            target = (folder / relative).resolve()
            # Only files inside the scene's folder travel; the loader refuses the rest by itself.
            if target.is_relative_to(folder) and target.is_file():
                files[target.relative_to(folder).as_posix()] = target.read_bytes()
        digest = hashlib.sha256()
        for name in sorted(files):
            digest.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
        return cls(path.name, files, digest.hexdigest())

    def write(self, folder: Path) -> Path:
        """Writes the files under `folder`; the scene file's path."""
        root = folder.resolve()
        for name, content in self.files.items():
            target = (root / name).resolve()
            if not target.is_relative_to(root):
                raise ValueError(f"scene file {name!r} lies outside the scene's folder")
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content)
        return root / self.name


def _external_uris(data: bytes, suffix: str) -> list[str]:
    """The buffer and image URIs of a glTF (.gltf JSON, or the JSON chunk of a .glb) that are files."""
    try:
        if suffix == ".glb":
            if len(data) < 20 or data[:4] != b"glTF":
                return []
            length, kind = struct.unpack_from("<I4s", data, 12)
            if kind != b"JSON":
                return []
            document = json.loads(data[20:20 + length])
        else:
            document = json.loads(data)
    except (ValueError, struct.error):
        return []  # not a glTF: the loader on the worker says what is wrong with it
    if not isinstance(document, dict):
        return []
    uris = []
    for group in ("buffers", "images"):
        for item in document.get(group) or []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and uri and not uri.startswith("data:"):
                uris.append(uri)
    return uris


# --------------------------------------------------------------------------------------------------
# Sample ranges and their merge


@dataclass(frozen=True)
class Pass:
    """One sample range of a `pt` render: the mean of samples [first_sample, first_sample + spp)."""

    first_sample: int
    spp: int
    image: np.ndarray  # (H, W, 3) float32
    seconds: float = 0.0  # the worker's wall-clock time for it
    worker: str = ""
    stats: dict[str, Any] = field(default_factory=dict)
    cpu_seconds: float = 0.0  # the CPU time the worker got for it (all its threads)


def split_samples(spp: int, chunk_spp: int) -> list[tuple[int, int]]:
    """[0, spp) as consecutive (first_sample, count) ranges of chunk_spp samples (the last may be shorter)."""
    if spp < 1 or chunk_spp < 1:
        raise ValueError(f"spp and chunk_spp must be at least 1 (got {spp}, {chunk_spp})")
    return [(first, min(chunk_spp, spp - first)) for first in range(0, spp, chunk_spp)]


def merge(passes: Sequence[Pass]) -> np.ndarray:
    """The mean of the passes' samples: their means weighted by their sample counts, summed in
    float64 in the order of first_sample (so the result does not depend on which worker finished
    first). The passes must hold disjoint sample ranges of one image."""
    if not passes:
        raise ValueError("no passes to merge")
    ordered = sorted(passes, key=lambda p: p.first_sample)
    for a, b in zip(ordered, ordered[1:], strict=False):
        if a.first_sample + a.spp > b.first_sample:
            raise ValueError(f"sample ranges overlap: [{a.first_sample}, {a.first_sample + a.spp}) and "
                             f"[{b.first_sample}, {b.first_sample + b.spp})")
    shape = ordered[0].image.shape
    total = np.zeros(shape, dtype=np.float64)
    for p in ordered:
        if p.image.shape != shape:
            raise ValueError(f"passes of different shapes: {shape} and {p.image.shape}")
        total += p.spp * p.image.astype(np.float64)
    return (total / sum(p.spp for p in ordered)).astype(np.float32)


@dataclass
class Reference:
    """A merged reference (or, while it renders, the samples so far)."""

    image: np.ndarray  # (H, W, 3) float32
    spp: int  # samples per pixel merged
    total_spp: int  # samples per pixel asked for
    passes: list[Pass]
    seconds: float  # since the render was started

    @property
    def done(self) -> bool:
        return self.spp == self.total_spp

    def stats(self) -> dict[str, Any]:
        """The frame stats of `manylights render --stats`, for the merged image."""
        stages: dict[str, dict[str, Any]] = {}
        for p in self.passes:
            for name, stage in (p.stats.get("stages") or {}).items():
                entry = stages.setdefault(name, {"status": stage.get("status"), "ms": 0.0})
                entry["ms"] += float(stage.get("ms") or 0.0)
        first = self.passes[0].stats if self.passes else {}
        params = {k: v for k, v in (first.get("params") or {}).items() if k not in RANGE_PARAMS}
        return {
            "method": "pt", "scene": first.get("scene"), "width": int(self.image.shape[1]),
            "height": int(self.image.shape[0]), "spp": self.spp, "total_spp": self.total_spp,
            "time_s": self.seconds, "stages": stages, "nonfinite": int(np.count_nonzero(~np.isfinite(self.image))),
            "params": {**params, "spp": self.spp}, "workers": len({p.worker for p in self.passes}),
            "passes": [{"first_sample": p.first_sample, "spp": p.spp, "seconds": p.seconds, "worker": p.worker}
                       for p in sorted(self.passes, key=lambda p: p.first_sample)],
            "worker_seconds": sum(p.seconds for p in self.passes),
            "worker_cpu_seconds": sum(p.cpu_seconds for p in self.passes),
        }


# --------------------------------------------------------------------------------------------------
# The workers


@ray.remote
class RenderWorker:
    """A Ray actor holding sessions (scenes with their BVH and caches) by content key; it renders
    with `threads` threads, the CPUs it reserved."""

    def __init__(self, threads: int) -> None:
        self.threads = threads
        self.sessions: dict[str, Any] = {}
        self.name = f"{ray.get_runtime_context().get_node_id()[:8]}/{os.getpid()}"

    def node(self) -> str:
        return ray.get_runtime_context().get_node_id()

    def _session(self, key: str, boxed: list[Any]) -> Any:
        import manylights as ml

        if key not in self.sessions:
            scene: SceneFiles = ray.get(boxed[0])  # boxed: the driver's ObjectRef, fetched once per worker
            folder = Path(tempfile.mkdtemp(prefix="manylights-scene-"))
            try:
                self.sessions[key] = ml.Session(str(scene.write(folder)))
            finally:
                shutil.rmtree(folder, ignore_errors=True)
        return self.sessions[key]

    def render(self, key: str, boxed: list[Any], method: str, params: dict[str, Any]) -> dict[str, Any]:
        session = self._session(key, boxed)
        start, cpu = time.perf_counter(), time.process_time()
        frame = session.render(method, **{"threads": self.threads, **params})
        return {"image": np.array(frame.image), "stats": frame.stats, "seconds": time.perf_counter() - start,
                "cpu_seconds": time.process_time() - cpu, "worker": self.name}


def _reraise(error: ray.exceptions.RayTaskError) -> None:
    """A worker's own error (a bad parameter, a broken scene) as itself, not as Ray's wrapper."""
    cause = getattr(error, "cause", None)
    if isinstance(cause, Exception) and not isinstance(cause, ray.exceptions.RayError):
        raise cause from None
    raise error


class RayWorkers:
    """Render workers on Ray: `workers` actors of `threads_per_worker` CPUs each, spread over the
    cluster's nodes. Connects to `address` (a running cluster), else starts a local Ray instance of
    workers x threads_per_worker CPUs; when it connected, close() disconnects."""

    def __init__(self, workers: int | None = None, *, threads_per_worker: int = 1, address: str | None = None,
                 object_store_bytes: int = 256 << 20, start_timeout_s: float = 120.0) -> None:
        if threads_per_worker < 1:
            raise ValueError(f"threads_per_worker must be at least 1 (got {threads_per_worker})")
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be at least 1 (got {workers})")
        self.threads_per_worker = threads_per_worker
        self._owns_ray = False
        if not ray.is_initialized():
            if address:
                ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False)
            else:
                cpus = (workers or max(1, (os.cpu_count() or 1) // threads_per_worker)) * threads_per_worker
                # "local": never join a cluster that another user of this machine started
                ray.init(address="local", num_cpus=cpus, include_dashboard=False, logging_level=logging.WARNING,
                         object_store_memory=object_store_bytes, log_to_driver=False)
            self._owns_ray = True
        if workers is None:
            workers = max(1, int(ray.available_resources().get("CPU", 1)) // threads_per_worker)
        self.actors = [RenderWorker.options(num_cpus=threads_per_worker, scheduling_strategy="SPREAD",
                                            max_restarts=1, max_task_retries=1).remote(threads_per_worker)
                       for _ in range(workers)]
        self._scenes: dict[str, tuple[SceneFiles, ray.ObjectRef]] = {}
        try:  # an actor waits for free CPUs: say so rather than wait for ever
            self.node_ids = ray.get([a.node.remote() for a in self.actors], timeout=start_timeout_s)
        except ray.exceptions.GetTimeoutError:
            free = ray.available_resources().get("CPU", 0)
            self.close()
            raise TimeoutError(f"{workers} Ray workers of {threads_per_worker} CPUs did not start in "
                               f"{start_timeout_s:g} s (the cluster has {free:g} CPUs free)") from None
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> RayWorkers:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    @property
    def workers(self) -> int:
        return len(self.actors)

    def close(self) -> None:
        for actor in self.actors:
            ray.kill(actor)
        self.actors = []
        self._scenes.clear()
        if self._owns_ray and ray.is_initialized():
            ray.shutdown()
        self._owns_ray = False

    def _scene(self, scene: str | Path | SceneFiles) -> tuple[str, list[ray.ObjectRef]]:
        files = scene if isinstance(scene, SceneFiles) else SceneFiles.read(scene)
        if files.key not in self._scenes:
            self._scenes[files.key] = (files, ray.put(files))
        return files.key, [self._scenes[files.key][1]]

    def run(self, scene: str | Path | SceneFiles, jobs: Sequence[tuple[str, dict[str, Any]]]
            ) -> Iterator[tuple[int, dict[str, Any]]]:
        """Renders (method, params) jobs of one scene over the workers; yields (job index, result) as
        they finish, a result being {image, stats, seconds, cpu_seconds, worker}. Each worker holds IN_FLIGHT
        jobs at most, so a fast worker takes more of them. Closing the iterator early cancels the rest."""
        if not self.actors:
            raise RuntimeError("the workers are closed")
        key, boxed = self._scene(scene)
        todo = list(enumerate(jobs))[::-1]
        running: dict[ray.ObjectRef, tuple[int, int]] = {}  # ref -> (job, actor)
        load = [0] * len(self.actors)

        def submit() -> None:
            while todo:
                actor = min(range(len(self.actors)), key=load.__getitem__)
                if load[actor] >= IN_FLIGHT:
                    return
                index, (method, params) = todo.pop()
                running[self.actors[actor].render.remote(key, boxed, method, params)] = (index, actor)
                load[actor] += 1

        try:
            submit()
            while running:
                (ref,), _ = ray.wait(list(running), num_returns=1)
                index, actor = running.pop(ref)
                load[actor] -= 1
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError as error:
                    _reraise(error)
                submit()
                yield index, result
        finally:
            for ref in running:
                ray.cancel(ref)

    def passes(self, scene: str | Path | SceneFiles, *, spp: int, chunk_spp: int | None = None,
               **params: Any) -> Iterator[Reference]:
        """A `pt` reference of spp samples per pixel, rendered as sample ranges over the workers:
        yields the samples merged so far after every range, the last time the exact merge of all
        (merge(), independent of the order in which the ranges finished)."""
        given = [name for name in RANGE_PARAMS if name in params]
        if given:
            raise ValueError(f"{given[0]}: set by the sample ranges of the reference; not a parameter here")
        chunk = chunk_spp or max(1, math.ceil(spp / DEFAULT_CHUNKS))
        ranges = split_samples(spp, chunk)
        start = time.perf_counter()
        done: list[Pass] = []
        total: np.ndarray | None = None  # running float64 sum for the frames on the way
        jobs = [("pt", {**params, "first_sample": first, "spp": count}) for first, count in ranges]
        for index, result in self.run(scene, jobs):
            stats = result["stats"]
            first, count = ranges[index]
            if (stats.get("first_sample"), stats.get("spp")) != (first, count):
                raise RuntimeError(f"a worker rendered samples [{stats.get('first_sample')}, ...) x "
                                   f"{stats.get('spp')} for the range [{first}, {first + count})")
            p = Pass(first, count, result["image"], result["seconds"], result["worker"], stats, result["cpu_seconds"])
            done.append(p)
            weighted = p.spp * p.image.astype(np.float64)
            total = weighted if total is None else total + weighted
            merged = sum(q.spp for q in done)
            image = merge(done) if merged == spp else (total / merged).astype(np.float32)
            yield Reference(image, merged, spp, list(done), time.perf_counter() - start)

    def reference(self, scene: str | Path | SceneFiles, *, spp: int, chunk_spp: int | None = None,
                  on_pass: Callable[[Reference], None] | None = None, **params: Any) -> Reference:
        """The merged reference (passes() to its end); on_pass sees every frame on the way."""
        last = None
        for last in self.passes(scene, spp=spp, chunk_spp=chunk_spp, **params):
            if on_pass is not None:
                on_pass(last)
        assert last is not None and last.done
        return last


def render_reference(scene: str | Path, *, spp: int, workers: int | None = None, threads_per_worker: int = 1,
                     address: str | None = None, chunk_spp: int | None = None, **params: Any) -> Reference:
    """One reference on workers started for it (RayWorkers.reference)."""
    with RayWorkers(workers, threads_per_worker=threads_per_worker, address=address) as pool:
        return pool.reference(scene, spp=spp, chunk_spp=chunk_spp, **params)
