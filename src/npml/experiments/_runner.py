"""Running experiments: the result cache, and two or more experiments at a time.

The cache
---------
``compute`` output is stored under ``OUT/.cache/<section>/<key>.json`` with a fingerprint of
everything that can change it: the source of the npml library (every module outside
``npml.experiments``), of the experiment's own module and of the experiments' shared
helpers, the versions of the numerical libraries, ``--quick`` and ``--seed``.  A later run
whose fingerprint matches takes the metrics from the cache and only renders them (which
is cheap), so an interrupted ``npml reproduce`` resumes where it stopped and a change to
the page's wording re-renders without recomputing.  ``--no-cache`` recomputes everything.

Parallel runs
-------------
Experiments that miss the cache run in worker processes (``forkserver``), longest first
(by the previous run's time where the cache knows it).  Each worker gets an equal share of
the cores as ``ctx.n_jobs`` and caps BLAS/OpenMP and numba threads to it, so two
experiments side by side do not oversubscribe the machine.  Rendering happens in the main
process, which rewrites the page after every experiment.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import multiprocessing
import os
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import _codec
from ._registry import Context, Experiment, find_experiment

__all__ = ["Outcome", "available_cores", "fingerprint", "run_all"]

_LIBRARIES = ("numpy", "scipy", "scikit-learn", "numba", "faiss-cpu", "mujoco", "gymnasium")
_PACKAGE = Path(__file__).resolve().parents[1]  # src/npml


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _library_digest() -> str:
    """Digest of npml's library code (everything but the experiments' section modules)."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        rel = path.relative_to(_PACKAGE).as_posix()
        if rel.startswith("experiments/") and not rel.startswith("experiments/_common"):
            continue  # section modules are hashed per experiment; the renderer not at all
        if rel == "cli.py":
            continue
        h.update(rel.encode())
        h.update(path.read_bytes())
    for name in _LIBRARIES:
        try:
            version = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            version = "absent"
        h.update(f"{name}={version}".encode())
    return h.hexdigest()


_DIGEST_CACHE: dict[str, str] = {}


def fingerprint(exp: Experiment, *, quick: bool, seed: int) -> str:
    """What the cached metrics of ``exp`` depend on."""
    if "library" not in _DIGEST_CACHE:
        _DIGEST_CACHE["library"] = _library_digest()
    module = importlib.import_module(exp.module)
    source = Path(module.__file__).read_bytes() if module.__file__ else b""
    h = hashlib.sha256()
    for part in (_DIGEST_CACHE["library"], exp.name, str(bool(quick)), str(int(seed))):
        h.update(part.encode())
    h.update(source)
    return h.hexdigest()


@dataclass
class Outcome:
    """One experiment's computation, fresh or from the cache."""

    exp: Experiment
    metrics: Any = None
    seconds: float = 0.0
    cpu_seconds: float = 0.0  # CPU time of the computing process (all its threads)
    cached: bool = False
    created: str = ""
    error: str | None = None
    trace: str = ""


class _Cache:
    def __init__(self, root: Path | None) -> None:
        self.root = root

    def _path(self, exp: Experiment) -> Path:
        assert self.root is not None
        return self.root / exp.section / f"{exp.key}.json"

    def _read(self, exp: Experiment) -> dict | None:
        if self.root is None:
            return None
        try:
            return json.loads(self._path(exp).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def get(self, exp: Experiment, print_: str) -> dict | None:
        entry = self._read(exp)
        if entry is None or entry.get("fingerprint") != print_:
            return None
        return entry

    def previous_seconds(self, exp: Experiment) -> float:
        """The last recorded compute time, even if stale (to schedule longest first)."""
        entry = self._read(exp)
        return float(entry.get("seconds", 0.0)) if entry else 0.0

    def put(
        self, exp: Experiment, print_: str, text: str, seconds: float, cpu: float, created: str
    ) -> None:
        if self.root is None:
            return
        path = self._path(exp)
        path.parent.mkdir(parents=True, exist_ok=True)
        entry = {
            "fingerprint": print_,
            "seconds": seconds,
            "cpu_seconds": cpu,
            "created": created,
        }
        tmp = path.with_suffix(".tmp")
        # The metrics text is already exact JSON; splice it in rather than re-encoding.
        body = json.dumps(entry)[:-1] + ', "metrics": ' + text + "}"
        tmp.write_text(body, encoding="utf-8")
        os.replace(tmp, path)

    @staticmethod
    def metrics_of(entry: dict) -> Any:
        return _codec.decode(entry["metrics"])


def _limit_threads(n: int):
    """Cap BLAS/OpenMP and numba threads of this process to ``n``; returns a keep-alive.

    threadpoolctl caps only the libraries already loaded, and scipy and scikit-learn bring
    their own OpenBLAS and OpenMP: load them first, so that the cap reaches every pool.
    """
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(n)  # read by pools that load later (e.g. FAISS's OpenMP)
    import scipy.linalg  # scipy's own OpenBLAS
    import scipy.sparse.linalg  # noqa: F401
    import sklearn.utils._openmp_helpers  # noqa: F401  (scikit-learn's OpenMP runtime)

    try:
        import numba
    except ImportError:
        numba = None

    if numba is not None:  # may load numba's OpenMP layer: before the cap below
        numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))
    keep = None
    try:
        from threadpoolctl import threadpool_limits

        keep = threadpool_limits(n)
    except ImportError:  # pragma: no cover
        pass
    return keep


_WORKER: dict[str, Any] = {}


def _worker_init(counter, show_progress: bool, n_jobs: int) -> None:
    with counter.get_lock():
        slot = counter.value
        counter.value += 1
    _WORKER.update(slot=slot, show_progress=show_progress, n_jobs=n_jobs)
    _WORKER["limits"] = _limit_threads(n_jobs)
    import matplotlib

    matplotlib.use("Agg")


def _compute(
    name: str, module: str, quick: bool, seed: int, show_progress: bool, n_jobs: int, slot: int
):
    """Compute one experiment.

    Returns (metrics JSON text, wall seconds, CPU seconds, error, traceback).
    """
    importlib.import_module(module)  # registers experiments kept outside SECTION_MODULES
    exp = find_experiment(name)
    ctx = Context(
        quick=quick,
        seed=seed,
        show_progress=show_progress,
        key=exp.name,
        n_jobs=n_jobs,
        progress_position=slot,
    )
    try:
        cpu0 = time.process_time()
        metrics, seconds = exp.run_compute(ctx)
        cpu = time.process_time() - cpu0
        if exp.renderer is None:  # legacy: compute returned a Result, which cannot be cached
            return metrics, seconds, cpu, None, ""
        return _codec.dumps(metrics), seconds, cpu, None, ""
    except Exception as exc:  # one broken experiment must not lose the others
        return None, 0.0, 0.0, f"{type(exc).__name__}: {exc}", traceback.format_exc()


def _compute_in_worker(name: str, module: str, quick: bool, seed: int):
    w = _WORKER
    return _compute(name, module, quick, seed, w["show_progress"], w["n_jobs"], w["slot"] + 1)


def run_all(
    experiments: list[Experiment],
    *,
    quick: bool,
    seed: int,
    show_progress: bool,
    cache_dir: Path | None,
    use_cache: bool = True,
    n_jobs: int = 1,
    on_start: Callable[[Experiment, bool], None] | None = None,
) -> Iterator[Outcome]:
    """Yield each experiment's :class:`Outcome` as soon as it is known.

    Cache hits come first (in report order), then computations in completion order.
    ``n_jobs`` is the number of experiments computed at a time (1: in this process).
    """
    cache = _Cache(cache_dir)
    prints = {e.name: fingerprint(e, quick=quick, seed=seed) for e in experiments}
    todo: list[Experiment] = []
    for exp in experiments:
        entry = cache.get(exp, prints[exp.name]) if use_cache else None
        if entry is None:
            todo.append(exp)
            continue
        if on_start:
            on_start(exp, True)
        yield Outcome(
            exp,
            cache.metrics_of(entry),
            float(entry["seconds"]),
            float(entry.get("cpu_seconds", 0.0)),
            cached=True,
            created=str(entry.get("created", "")),
        )
    todo.sort(key=cache.previous_seconds, reverse=True)  # longest first balances workers

    def finish(exp: Experiment, text, seconds, cpu, error, trace) -> Outcome:
        created = time.strftime("%Y-%m-%d %H:%M")
        if error is not None:
            return Outcome(exp, error=error, trace=trace, created=created)
        if exp.renderer is None:
            return Outcome(exp, text, seconds, cpu, created=created)
        cache.put(exp, prints[exp.name], text, seconds, cpu, created)
        return Outcome(exp, _codec.loads(text), seconds, cpu, created=created)

    workers = max(1, min(n_jobs, len(todo)))
    cores = available_cores()
    if workers == 1:
        share = cores  # one experiment at a time may use the whole machine
        for exp in todo:
            if on_start:
                on_start(exp, False)
            yield finish(exp, *_compute(exp.name, exp.module, quick, seed, show_progress, share, 0))
        return
    share = max(1, cores // workers)
    mp = multiprocessing.get_context("forkserver")
    counter = mp.Value("i", 0)
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp,
        initializer=_worker_init,
        initargs=(counter, show_progress, share),
    ) as pool:
        running = {}
        try:
            for exp in todo:
                running[pool.submit(_compute_in_worker, exp.name, exp.module, quick, seed)] = exp
                if on_start:
                    on_start(exp, False)
            while running:
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    exp = running.pop(fut)
                    try:
                        result = fut.result()
                    except Exception as exc:  # a worker died (e.g. a crash in C code)
                        result = (None, 0.0, 0.0, f"{type(exc).__name__}: {exc}", "")
                    yield finish(exp, *result)
        except BaseException:
            for fut in running:
                fut.cancel()
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()  # an interrupt must not wait for long computations
            raise
