"""Engines for exact HISLO events: where the chunks of ``mujoco.rollout`` run.

:func:`~hislo.sims.truck.surrogate.exact_metrics` splits a list of strut variants into chunks and
hands them to the engine in force:

- :class:`SerialEngine` (default): the chunks one after another in this process, each a
  multithreaded ``mujoco.rollout``, the next chunk's equilibria and the last one's metrics
  computed while it steps;
- :class:`RayEngine`: the chunks as Ray tasks, on this machine (``ray.init(num_cpus=N)``) or a
  cluster (``address="auto"`` or ``"ray://host:10001"``). Each worker process builds the truck's
  MuJoCo model once (a module-level cache keyed by the truck config) and runs its chunk's
  rollout on one thread; the chunks' metrics are put back in chunk order, so the result is
  identical, bit for bit, to the serial engine's (every event's equilibrium and rollout depend
  on that event alone). A chunk whose worker dies is re-run (``max_retries``).

An engine is chosen for a block of code with :func:`use_engine`, as joblib's
``parallel_backend`` does, so that everything below (``hislo life --exact``, the env's exact
physics in ``hislo evaluate``) runs on it unchanged. ``ray`` is imported only by
:class:`RayEngine`: the rest of the project never loads it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from hislo.sims.truck.config import TruckConfig
    from hislo.sims.truck.model import Truck

ENGINES: tuple[str, ...] = ("serial", "ray")
_RAY_CHUNKS_PER_CPU = 4  # chunks per CPU when the caller's chunk would leave CPUs idle
_RAY_MIN_CHUNK = 8  # events: a task costs about a millisecond, an event about 15-20 ms


def chunk_metrics(truck: Truck, variants: Sequence[Any], nthread: int | None = None) -> Any:
    """The seat metrics of one chunk: one ``mujoco.rollout`` batch, scored.

    :param truck: the truck.
    :param variants: strut variants, one event each.
    :param nthread: rollout threads (default: the CPUs available, at most one per event).
    :return: every metric of :func:`~hislo.sims.truck.model.batch_seat_metrics`.
    """
    response = truck.simulate(variants, nthread=nthread)
    return response.all_metrics(truck.config.load.window_s)


@contextmanager
def _numbered_from(start: int) -> Iterator[None]:
    """Preparing or scoring the chunk that starts at event ``start``: a run that diverged, or
    that has no static equilibrium, is named by its place among all the events, not in its
    chunk."""
    from hislo.sims.errors import NoStaticEquilibriumError, SimulationDivergedError

    try:
        yield
    except SimulationDivergedError as e:
        cause = getattr(e, "cause", e)  # Ray's task error wraps the worker's own
        raise SimulationDivergedError([start + r for r in cause.runs], cause.dt_s) from e
    except NoStaticEquilibriumError as e:
        cause = getattr(e, "cause", e)
        run = None if cause.run is None else start + cause.run
        raise NoStaticEquilibriumError(cause.worst_m_s2, cause.solver, run) from e


class ExactEngine(Protocol):
    """Runs chunks of exact HISLO events and returns their metrics in order."""

    name: str

    def run(
        self, truck: Truck, variants: Sequence[Any], chunk: int, metrics: Sequence[str], bar: Any
    ) -> dict[str, np.ndarray]:
        """The ``metrics`` of one event per variant, in variant order.

        :param truck: the truck.
        :param variants: strut variants.
        :param chunk: events per rollout batch asked for by the caller.
        :param metrics: which metrics to return.
        :param bar: a tqdm bar (``total`` is set here to the number of events).
        """
        ...


class SerialEngine:
    """Chunks one after another in this process, pipelined.

    While one chunk steps (``mujoco.rollout`` releases the GIL), this thread prepares the next
    (struts, model copies, static equilibria) and scores the one before (the ISO 2631-1
    weighting): per event that Python work costs about a fifth of the stepping, hidden where a
    core is free (with as many rollout threads as cores it saves about 1 %:
    docs/benchmarks.md). Every event depends on its variant alone, so the metrics are the same,
    bit for bit, as chunk by chunk.

    :param nthread: rollout threads per chunk (default: the CPUs available).
    """

    name = "serial"

    def __init__(self, nthread: int | None = None) -> None:
        self.nthread = nthread

    def run(
        self, truck: Truck, variants: Sequence[Any], chunk: int, metrics: Sequence[str], bar: Any
    ) -> dict[str, np.ndarray]:
        from concurrent.futures import Future, ThreadPoolExecutor

        from hislo.sims.truck.model import SeatResponse

        window_s = truck.config.load.window_s
        chunks = [variants[start : start + chunk] for start in range(0, len(variants), chunk)]
        bar.reset(total=len(variants))
        parts: list[dict[str, np.ndarray]] = []

        def score(response: SeatResponse) -> None:
            with _numbered_from(len(parts) * chunk):
                part = response.all_metrics(window_s)
            parts.append({m: part[m] for m in metrics})
            bar.update(len(response.accel))

        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="hislo-rollout") as stepper:
            stepping: Future[SeatResponse] | None = None
            for i, part in enumerate(chunks):
                # The truck's two sets of model copies: one chunk steps on one while the next
                # is prepared on the other.
                with _numbered_from(i * chunk):
                    batch = truck.prepare(part, pool=i % 2)
                stepped = stepping.result() if stepping is not None else None
                stepping = stepper.submit(truck.roll_out, batch, self.nthread)
                if stepped is not None:
                    score(stepped)
            if stepping is not None:
                score(stepping.result())
        return {m: np.concatenate([p[m] for p in parts]) for m in metrics}

    def close(self) -> None:
        """Nothing to release."""


# -- Ray ---------------------------------------------------------------------------------------
_WORKER_TRUCKS: dict[str, Truck] = {}
"""Per worker process: the trucks built so far, by config (JSON), so each is built once."""


def _worker_truck(config: TruckConfig) -> Truck:
    """This worker's truck of ``config``, built on first use."""
    from hislo.sims.truck.model import Truck

    key = config.model_dump_json()
    if key not in _WORKER_TRUCKS:
        _WORKER_TRUCKS[key] = Truck(config)
    return _WORKER_TRUCKS[key]


def _ray_chunk(
    config: TruckConfig, variants: Sequence[Any], metrics: Sequence[str]
) -> dict[str, np.ndarray]:
    """The body of one Ray task: one chunk on this worker's truck, on one thread."""
    part = chunk_metrics(_worker_truck(config), variants, nthread=1)
    return {m: np.asarray(part[m]) for m in metrics}


def ray_init(address: str | None, num_cpus: int | None) -> None:
    """Start a local Ray (``num_cpus``, no dashboard) or join ``address``; the one place both
    the engine and ``hislo sweep`` start Ray.

    Workers inherit the driver's environment: BLAS and torch are kept to one thread each.
    """
    import ray

    env = {"env_vars": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}}
    if address is not None:
        ray.init(address=address, runtime_env=env, log_to_driver=False)
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, runtime_env=env)


class RayEngine:
    """Chunks as Ray tasks, one CPU each, merged in chunk order.

    Connects on first use: to ``address`` when given (``"auto"``: the cluster this machine is
    part of, started with ``ray start``; ``"ray://host:10001"``: Ray Client), else a local Ray
    of ``num_cpus`` CPUs (default: all) with no dashboard. A Ray already initialised in this
    process (a sweep, a test) is used as it is and left running.

    :param address: a cluster address, or None for a local Ray.
    :param num_cpus: CPUs of the local Ray (ignored with ``address``).
    :param max_retries: re-runs of a chunk whose worker process or node dies.
    :param chunk: events per task (default: the caller's chunk, made smaller where it would
        leave CPUs idle).
    """

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        num_cpus: int | None = None,
        max_retries: int = 3,
        chunk: int | None = None,
    ) -> None:
        if num_cpus is not None and num_cpus < 1:
            raise ValueError(f"`num_cpus` must be at least 1, got {num_cpus}")
        if max_retries < 0:
            raise ValueError(f"`max_retries` must be 0 or more, got {max_retries}")
        if chunk is not None and chunk < 1:
            raise ValueError(f"`chunk` must be at least 1 event, got {chunk}")
        self.address = address
        self.num_cpus = num_cpus
        self.max_retries = max_retries
        self.chunk = chunk
        self._started = False
        self._task: Any = None

    def _connect(self) -> Any:
        try:
            import ray
        except ImportError as e:
            raise ImportError(
                "the ray engine needs Ray: pip install -e '.[scale]' (ray[tune])"
            ) from e
        if not ray.is_initialized():
            ray_init(self.address, self.num_cpus)
            self._started = True
        if self._task is None:
            self._task = ray.remote(num_cpus=1, max_retries=self.max_retries)(_ray_chunk)
        return ray

    def cluster_cpus(self) -> int:
        """CPUs of the Ray cluster (connecting first)."""
        ray = self._connect()
        return int(ray.cluster_resources().get("CPU", 1))

    def task_chunk(self, n_events: int, chunk: int) -> int:
        """Events per task: ``self.chunk``, else ``chunk`` made small enough that every CPU
        gets several tasks (never below a few events, where the task overhead would show)."""
        if self.chunk is not None:
            return self.chunk
        spread = math.ceil(n_events / (_RAY_CHUNKS_PER_CPU * self.cluster_cpus()))
        return max(1, min(chunk, max(spread, _RAY_MIN_CHUNK)))

    def run(
        self, truck: Truck, variants: Sequence[Any], chunk: int, metrics: Sequence[str], bar: Any
    ) -> dict[str, np.ndarray]:
        ray = self._connect()
        size = self.task_chunk(len(variants), chunk)
        starts = list(range(0, len(variants), size))
        bar.reset(total=len(variants))
        config = ray.put(truck.config)
        # A bounded window of tasks in flight keeps the driver's memory flat on long runs.
        window = 2 * self.cluster_cpus()
        parts: list[dict[str, np.ndarray] | None] = [None] * len(starts)
        pending: dict[Any, int] = {}
        queue = iter(enumerate(starts))
        for i, start in queue:
            pending[self._task.remote(config, variants[start : start + size], metrics)] = i
            if len(pending) >= window:
                break
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                i = pending.pop(ref)
                with _numbered_from(starts[i]):
                    parts[i] = ray.get(ref)
                bar.update(min(size, len(variants) - starts[i]))
            for i, start in queue:
                pending[self._task.remote(config, variants[start : start + size], metrics)] = i
                if len(pending) >= window:
                    break
        return {m: np.concatenate([p[m] for p in parts if p is not None]) for m in metrics}

    def close(self) -> None:
        """Shut down the local Ray this engine started (a cluster keeps running)."""
        if self._started:
            import ray

            ray.shutdown()
            self._started = False
            self._task = None


def make_engine(
    name: str, address: str | None = None, num_cpus: int | None = None
) -> SerialEngine | RayEngine:
    """An engine by name (``serial`` or ``ray``), or a ``ValueError`` naming the valid ones.

    :param name: ``serial`` or ``ray``.
    :param address: the Ray cluster (ray only).
    :param num_cpus: CPUs of a local Ray (ray only).
    """
    if name == "serial":
        if address is not None or num_cpus is not None:
            raise ValueError("--address and --num-cpus need --engine ray")
        return SerialEngine()
    if name == "ray":
        return RayEngine(address=address, num_cpus=num_cpus)
    raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {name!r}")


_CURRENT: list[ExactEngine] = [SerialEngine()]


def current_engine() -> ExactEngine:
    """The engine :func:`~hislo.sims.truck.surrogate.exact_metrics` uses now."""
    return _CURRENT[-1]


@contextmanager
def use_engine(engine: ExactEngine) -> Iterator[ExactEngine]:
    """Run every exact event inside the block on ``engine``; closed when the block ends."""
    _CURRENT.append(engine)
    try:
        yield engine
    finally:
        _CURRENT.pop()
        close = getattr(engine, "close", None)
        if close is not None:
            close()
