"""The render pool: a bounded set of render threads, each owning its own Sessions (a Session renders
one thing at a time; OpenGL contexts are bound to one thread), fed from one bounded FIFO queue.

Renders never run on the event loop: a route submits a Job and awaits its FrameSink. A watchdog
cancels renders that pass the time limit (the last finished frame is kept: "truncated") and jobs that
waited too long in the queue (503)."""

from __future__ import annotations

import contextvars
import itertools
import logging
import math
import threading
import time
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import manylights as ml

from .errors import ApiError
from .logs import log_event, request_id
from .sink import FrameSink, Outcome

log = logging.getLogger("manylights_server.pool")

# A job that would rather run on the render thread that holds its previous results (stage cache)
# waits this long for it before any free thread takes it.
AFFINITY_WAIT_S = 0.05

_ids = itertools.count(1)


@dataclass(eq=False)
class Job:
    scene_id: str
    scene_path: Path
    method: str
    params: dict[str, Any]
    sink: FrameSink
    client: str | None = None  # counted against max_queue_per_client (REST renders)
    affinity: int | None = None  # the render thread this job prefers
    id: int = field(default_factory=lambda: next(_ids))
    request_id: str | None = field(default_factory=request_id.get)
    submitted: float = field(default_factory=time.monotonic)
    started: float | None = None
    ended: float | None = None
    worker: int | None = None
    cancel_reason: str | None = None
    cancel_at: float | None = None
    _stream: Any = None
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def cancel(self, reason: str = "cancelled") -> None:
        """Any thread: the render stops at its next check (the path tracer checks per tile)."""
        with self._lock:
            if self.cancel_reason is not None:
                return
            self.cancel_reason = reason
            self.cancel_at = time.monotonic()
            stream = self._stream
        if stream is not None:
            stream.cancel()

    def attach(self, stream: Any) -> None:
        with self._lock:
            self._stream = stream
            cancelled = self.cancel_reason is not None
        if cancelled:
            stream.cancel()

    @property
    def cancelled(self) -> bool:
        return self.cancel_reason is not None


class Worker(threading.Thread):
    """One render thread and its sessions (LRU by scene file)."""

    def __init__(self, pool: RenderPool, index: int) -> None:
        super().__init__(name=f"render-{index}", daemon=True)
        self.pool = pool
        self.index = index
        self.busy = False
        self.job: Job | None = None
        self.sessions: OrderedDict[Path, Any] = OrderedDict()
        self.evict: set[Path] = set()

    def session(self, path: Path) -> Any:
        for gone in self.pool.take_evictions(self):
            self.sessions.pop(gone, None)
        if path in self.sessions:
            self.sessions.move_to_end(path)
            return self.sessions[path]
        session = ml.Session(str(path))
        self.sessions[path] = session
        while len(self.sessions) > self.pool.max_sessions:
            self.sessions.popitem(last=False)
        return session

    def warm(self, path: Path) -> None:
        """Loads a scene and renders a tiny image, so the first real render finds the BVH built."""
        try:
            session = self.session(path)
            if self.pool.warm_method:
                session.render(self.pool.warm_method, width=8, height=8)
        except Exception as error:  # a broken preload must not stop the thread
            log_event(log, "preload failed", level=logging.WARNING, scene=str(path), error=str(error))

    def run(self) -> None:
        for path in self.pool.preload:
            if self.pool.closed:
                return
            self.warm(path)
        self.pool.mark_ready(self)
        while True:
            job = self.pool.take(self)
            if job is None:
                return
            contextvars.Context().run(self.run_job, job)

    def run_job(self, job: Job) -> None:
        request_id.set(job.request_id)
        session = None
        outcome = Outcome("cancelled", job.cancel_reason or "")
        try:
            if not job.cancelled:
                session = self.session(job.scene_path)
                stream = session.progressive(job.method, **job.params)
                job.attach(stream)
                for frame in stream:
                    job.sink.put(frame)
                outcome = Outcome("done")
        except ml.Cancelled:
            if job.cancel_reason == "time limit":
                outcome = Outcome("truncated", f"the render passed the limit of {self.pool.max_render_s:g} s")
            else:
                outcome = Outcome("cancelled", job.cancel_reason or "")
        except ml.ParameterError as error:
            name = getattr(error, "field", "") or ""
            outcome = Outcome("error", error=ApiError(422, f"params.{error}" if name else str(error),
                                                      field=f"params.{name}" if name else "params"))
        except ml.UnknownMethodError as error:
            outcome = Outcome("error", error=ApiError(404, f"unknown method: {error}", field="method"))
        except ml.SceneError as error:
            outcome = Outcome("error", error=ApiError(422, f"scene: {error}", field="scene"))
        except ml.DeviceUnavailableError as error:  # a GL method on a machine without a GL device
            outcome = Outcome("error", error=ApiError(503, f"{job.method}: {error}", field="method"))
        except ml.OutOfMemoryError as error:  # past the budget check: the server lives on
            outcome = Outcome("error", error=ApiError(503, str(error), field="params"))
        except Exception as error:
            log.exception("render failed")
            outcome = Outcome("error", error=ApiError(500, f"render failed: {type(error).__name__}: {error}"))
        finally:
            if session is not None and self.pool.cache_bytes and session.cache_bytes > self.pool.cache_bytes:
                session.clear_cache()
            # the slot is free before the answer goes out: a client's next request finds it free
            self.pool.done(self, job, outcome)
            job.sink.finish(outcome)


class RenderPool:
    def __init__(self, *, workers: int, max_queue: int, max_queue_per_client: int, max_render_s: float,
                 max_wait_s: float, max_sessions: int = 4, cache_bytes: int = 0,
                 preload: list[Path] | None = None, warm_method: str | None = None) -> None:
        self.max_queue = max_queue
        self.max_queue_per_client = max_queue_per_client
        self.max_render_s = max_render_s
        self.max_wait_s = max_wait_s
        self.max_sessions = max_sessions
        self.cache_bytes = cache_bytes
        self.preload = list(preload or [])
        self.warm_method = warm_method
        self.closed = False
        self._cond = threading.Condition()
        self._queue: deque[Job] = deque()
        self._running: set[Job] = set()
        self._per_client: dict[str, int] = {}
        self._evictions: dict[int, set[Path]] = {}
        self._ready: set[int] = set()
        self._job_s = 1.0  # moving average of a render's time, for Retry-After
        self.completed = 0
        self.stop_ms: deque[float] = deque(maxlen=200)  # cancel() to the thread being free again
        self.workers = [Worker(self, i) for i in range(workers)]
        self._started = False
        self._watchdog = threading.Thread(target=self._watch, name="render-watchdog", daemon=True)

    # --- lifecycle -------------------------------------------------------------------------------
    def start(self) -> None:
        with self._cond:
            if self._started or self.closed:
                return
            self._started = True
        for w in self.workers:
            w.start()
        self._watchdog.start()

    def close(self, timeout: float = 5.0) -> None:
        with self._cond:
            self.closed = True
            queued = list(self._queue)
            self._queue.clear()
            running = list(self._running)
            self._cond.notify_all()
        for job in queued:
            job.sink.finish(Outcome("cancelled", "server shutting down"))
        for job in running:
            job.cancel("server shutting down")
        deadline = time.monotonic() + timeout
        for w in self.workers:
            if w.is_alive():
                w.join(max(0.0, deadline - time.monotonic()))

    # --- submitting ------------------------------------------------------------------------------
    def retry_after(self) -> int:
        with self._cond:
            waiting = len(self._queue) + 1
        return max(1, min(60, math.ceil(waiting * self._job_s / max(1, len(self.workers)))))

    def submit(self, job: Job, *, bounded: bool = True) -> None:
        """Queues a job. Bounded jobs (REST renders) are refused when the queue is full (503) or when
        their client has too many (429); WebSocket jobs are bounded by the connections (one each)."""
        self.start()
        with self._cond:
            if self.closed:
                raise ApiError(503, "the server is shutting down", retry_after=5)
            if bounded:
                waiting = sum(1 for j in self._queue if j.client is not None)
                if waiting >= self.max_queue and not self._idle_worker_locked():
                    raise ApiError(503, f"the render queue is full ({self.max_queue} waiting); try again later",
                                   retry_after=self._retry_after_locked())
                if job.client is not None and self._per_client.get(job.client, 0) >= self.max_queue_per_client:
                    raise ApiError(429, f"too many renders from this client (at most {self.max_queue_per_client} "
                                        "waiting or running)", retry_after=self._retry_after_locked())
            if job.client is not None:
                self._per_client[job.client] = self._per_client.get(job.client, 0) + 1
            self._queue.append(job)
            self._cond.notify_all()

    def _idle_worker_locked(self) -> bool:
        return any(not w.busy for w in self.workers) and not self._queue

    def _retry_after_locked(self) -> int:
        waiting = len(self._queue) + 1
        return max(1, min(60, math.ceil(waiting * self._job_s / max(1, len(self.workers)))))

    def cancel(self, job: Job, reason: str = "cancelled") -> None:
        """Cancels a job: a queued one leaves the queue at once, a running one stops at its next check."""
        job.cancel(reason)
        with self._cond:
            try:
                self._queue.remove(job)
            except ValueError:
                return
            self._release_client_locked(job)
        job.sink.finish(Outcome("cancelled", reason))

    def _release_client_locked(self, job: Job) -> None:
        if job.client is not None:
            left = self._per_client.get(job.client, 1) - 1
            if left > 0:
                self._per_client[job.client] = left
            else:
                self._per_client.pop(job.client, None)

    def evict(self, path: Path) -> None:
        """Every render thread drops its session of `path` before its next render (a deleted scene)."""
        with self._cond:
            for w in self.workers:
                self._evictions.setdefault(w.index, set()).add(path)

    # --- called by render threads ----------------------------------------------------------------
    def take_evictions(self, worker: Worker) -> set[Path]:
        with self._cond:
            return self._evictions.pop(worker.index, set())

    def mark_ready(self, worker: Worker) -> None:
        with self._cond:
            self._ready.add(worker.index)

    def take(self, worker: Worker) -> Job | None:
        with self._cond:
            while True:
                if self.closed:
                    return None
                now = time.monotonic()
                for job in self._queue:
                    pref = job.affinity
                    if (pref is None or pref == worker.index or pref >= len(self.workers)
                            or not self.workers[pref].busy or now - job.submitted > AFFINITY_WAIT_S):
                        self._queue.remove(job)
                        worker.busy = True
                        worker.job = job
                        job.worker = worker.index
                        job.started = now
                        self._running.add(job)
                        return job
                self._cond.wait(timeout=AFFINITY_WAIT_S if self._queue else None)

    def done(self, worker: Worker, job: Job, outcome: Outcome) -> None:
        now = time.monotonic()
        job.ended = now
        with self._cond:
            worker.busy = False
            worker.job = None
            self._running.discard(job)
            self._release_client_locked(job)
            self.completed += 1
            if job.started is not None and not job.cancelled:
                self._job_s = 0.8 * self._job_s + 0.2 * (now - job.started)
            if job.cancel_at is not None and job.cancel_reason not in ("time limit",):
                self.stop_ms.append((now - max(job.cancel_at, job.started or job.cancel_at)) * 1e3)
            self._cond.notify_all()
        log_event(log, "render", job=job.id, scene=job.scene_id, method=job.method, worker=worker.index,
                  wait_ms=round(((job.started or now) - job.submitted) * 1e3, 1),
                  render_ms=round((now - (job.started or now)) * 1e3, 1),
                  outcome=outcome.status, frames=job.sink.produced,
                  dropped=job.sink.dropped)

    # --- the watchdog ----------------------------------------------------------------------------
    def _watch(self) -> None:
        while True:
            time.sleep(0.05)
            expired: list[Job] = []
            with self._cond:
                if self.closed:
                    return
                now = time.monotonic()
                overdue = [j for j in self._running
                           if j.started is not None and now - j.started > self.max_render_s and not j.cancelled]
                for job in list(self._queue):
                    if now - job.submitted > self.max_wait_s:
                        self._queue.remove(job)
                        self._release_client_locked(job)
                        expired.append(job)
            for job in overdue:
                job.cancel("time limit")
            for job in expired:
                job.sink.finish(Outcome("error", error=ApiError(
                    503, f"no render thread was free for {self.max_wait_s:g} s; try again later",
                    retry_after=self.retry_after())))

    # --- reporting -------------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        with self._cond:
            stops = sorted(self.stop_ms)
            return {
                "workers": len(self.workers),
                "ready": len(self._ready),
                "busy": sum(1 for w in self.workers if w.busy),
                "queued": len(self._queue),
                "completed": self.completed,
                "cancel_stop_ms": {
                    "count": len(stops),
                    "median": stops[len(stops) // 2] if stops else None,
                    "max": stops[-1] if stops else None,
                },
            }
