"""Converged `pt` references rendered on a Ray cluster (manylights.distributed), for the web UI's
comparisons: POST /api/references starts one, GET /api/references/jobs/{id} follows it, and once done
GET /api/references lists it beside those of tests/bench/make_reference.py (the same file layout, so
either reuses the other's). Optional: without a cluster (settings.ray_address) the POST answers 503.

One reference renders at a time, on a thread of its own (never on the event loop or the render pool):
it is long by design, the interactive limits (max_spp, max_render_s) do not apply to it."""

from __future__ import annotations

import itertools
import json
import logging
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt, StrictStr, ValidationError

from .errors import ApiError, from_validation
from .logs import log_event
from .scenes import SceneCatalog
from .settings import Settings

log = logging.getLogger("manylights_server.references")

KEEP_JOBS = 32  # finished jobs kept for GET /api/references/jobs/{id}
_ids = itertools.count(1)


class ReferenceRequest(BaseModel):
    """A `pt` reference: the parameters its file name holds (tests/bench/make_reference.py)."""

    model_config = ConfigDict(extra="forbid")
    scene: Annotated[StrictStr, Field(min_length=1, max_length=128)] = "cornell-box"
    width: Annotated[StrictInt, Field(ge=1, description="at most the server's max_resolution")] = 256
    height: Annotated[StrictInt, Field(ge=1, description="at most the server's max_resolution")] = 256
    spp: Annotated[StrictInt, Field(ge=1, description="at most the server's max_reference_spp")] = 4096
    max_depth: Annotated[StrictInt, Field(ge=1, le=100000)] = 8
    seed: Annotated[StrictInt, Field(ge=0, le=4294967295)] = 1000


class ReferenceJob(BaseModel):
    """A reference job: running, done (its file is listed by GET /api/references), error or cancelled."""

    id: str
    status: Literal["running", "done", "error", "cancelled"]
    scene: str
    width: int
    height: int
    spp: int
    max_depth: int
    seed: int
    spp_done: int = 0
    seconds: float = 0.0
    workers: int = 0
    url: str | None = None
    error: str | None = None


def file_stem(r: ReferenceRequest, scene: str) -> str:
    """The name of tests/bench/make_reference.py's reference_path(), without the suffix."""
    return f"{scene}-{r.width}x{r.height}-pt-spp{r.spp}-depth{r.max_depth}-seed{r.seed}"


@dataclass(eq=False)
class _Job:
    info: ReferenceJob
    scene_path: Path
    request: ReferenceRequest
    cancelled: threading.Event = field(default_factory=threading.Event)
    thread: threading.Thread | None = None


class ReferenceService:
    def __init__(self, settings: Settings, scenes: SceneCatalog, url_prefix: str) -> None:
        self.address = settings.ray_address or None  # empty (compose leaves it so): none
        self.workers = settings.ray_workers
        self.threads_per_worker = settings.ray_threads_per_worker
        self.max_resolution = settings.max_resolution
        self.max_spp = settings.max_reference_spp
        self.folder = settings.reference_dir.resolve()
        self.scenes = scenes
        self.url_prefix = url_prefix
        self._lock = threading.Lock()
        self._jobs: OrderedDict[str, _Job] = OrderedDict()
        self._running: _Job | None = None
        self.closed = False

    @property
    def enabled(self) -> bool:
        return bool(self.address)

    def parse(self, data: Any) -> ReferenceRequest:
        if not isinstance(data, dict):
            raise ApiError(422, "body: must be a JSON object", field="body")
        try:
            request = ReferenceRequest.model_validate(data)
        except ValidationError as error:
            raise from_validation(error) from None
        for key in ("width", "height"):
            if getattr(request, key) > self.max_resolution:
                raise ApiError(422, f"{key}: at most {self.max_resolution} (the server's max_resolution)", field=key)
        if request.spp > self.max_spp:
            raise ApiError(422, f"spp: at most {self.max_spp} (the server's max_reference_spp)", field="spp")
        return request

    def submit(self, data: Any) -> tuple[int, ReferenceJob]:
        """(200, a done job) when the reference exists or is being made; (202, the job) when it starts."""
        request = self.parse(data)
        scene = self.scenes.resolve(request.scene)
        stem = file_stem(request, scene.id)
        image = self.folder / f"{stem}.exr"
        if image.is_file() and image.with_suffix(".json").is_file():
            return 200, ReferenceJob(id=stem, status="done", scene=scene.id, spp_done=request.spp,
                                     url=f"{self.url_prefix}/{image.name}",
                                     **request.model_dump(exclude={"scene"}))
        if not self.enabled:
            raise ApiError(503, "no Ray cluster for references: the server runs without "
                                "MANYLIGHTS_SERVER_RAY_ADDRESS", field="ray_address")
        with self._lock:
            if self.closed:
                raise ApiError(503, "the server is shutting down", retry_after=5)
            running = self._running
            if running is not None:
                if running.info.id == stem:
                    return 200, running.info.model_copy()
                raise ApiError(503, f"another reference is rendering ({running.info.id}); try again later",
                               retry_after=max(1, min(600, int(running.info.seconds) + 10)))
            job = _Job(ReferenceJob(id=stem, status="running", scene=scene.id,
                                    **request.model_dump(exclude={"scene"})), scene.path, request)
            self._jobs[stem] = job
            self._jobs.move_to_end(stem)
            while len(self._jobs) > KEEP_JOBS:
                self._jobs.popitem(last=False)
            self._running = job
            job.thread = threading.Thread(target=self._run, args=(job,), name=f"reference-{next(_ids)}",
                                          daemon=True)
            job.thread.start()
            return 202, job.info.model_copy()

    def get(self, job_id: str) -> ReferenceJob:
        with self._lock:
            job = self._jobs.get(job_id)
            if job is None:
                raise ApiError(404, f"no reference job {job_id[:128]!r}", field="job_id")
            return job.info.model_copy()

    def _run(self, job: _Job) -> None:
        from manylights.distributed import RayWorkers  # Ray is imported only where references are made

        info, r = job.info, job.request
        start = time.monotonic()
        address = None if self.address == "local" else self.address
        try:
            with RayWorkers(self.workers, threads_per_worker=self.threads_per_worker, address=address) as pool:
                info.workers = pool.workers
                ref = None
                for ref in pool.passes(job.scene_path, spp=r.spp, width=r.width, height=r.height,
                                       max_depth=r.max_depth, seed=r.seed):
                    info.spp_done, info.seconds = ref.spp, time.monotonic() - start
                    if job.cancelled.is_set():
                        break
            if job.cancelled.is_set() or ref is None or not ref.done:
                info.status = "cancelled"
                return
            self._write(info, ref.image, ref.stats())
            info.url = f"{self.url_prefix}/{info.id}.exr"
            info.status = "done"
        except Exception as error:  # a bad scene, a lost cluster: the job says so, the server goes on
            log.exception("reference failed")
            info.status, info.error = "error", f"{type(error).__name__}: {error}"[:500]
        finally:
            info.seconds = time.monotonic() - start
            with self._lock:
                if self._running is job:
                    self._running = None
            log_event(log, "reference", job=info.id, status=info.status, spp=info.spp_done,
                      seconds=round(info.seconds, 2), workers=info.workers)

    def _write(self, info: ReferenceJob, image: Any, stats: dict[str, Any]) -> None:
        import manylights as ml

        self.folder.mkdir(parents=True, exist_ok=True)
        target = self.folder / f"{info.id}.exr"
        tmp = target.with_suffix(".tmp.exr")
        ml.write_exr(str(tmp), image)
        tmp.replace(target)
        meta = {"scene": info.scene, "width": info.width, "height": info.height, "spp": info.spp,
                "max_depth": info.max_depth, "seed": info.seed, "seconds": stats["time_s"],
                "workers": stats["workers"], "worker_seconds": stats["worker_seconds"]}
        sidecar = target.with_suffix(".json")
        sidecar_tmp = target.with_suffix(".tmp.json")
        sidecar_tmp.write_text(json.dumps(meta, indent=1))
        sidecar_tmp.replace(sidecar)  # last: the listing shows a reference once both files are there

    def close(self, timeout: float = 10.0) -> None:
        with self._lock:
            self.closed = True
            running = self._running
        if running is not None:
            running.cancelled.set()
            if running.thread is not None:
                running.thread.join(timeout)
