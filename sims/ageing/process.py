"""The stochastic strut ageing process: performance index (PI) against working hours.

One hour of the process, for every truck at once (numpy arrays over trucks x struts):

1. **Type I ageing** (gas diffusion, oil leakage). Within an ageing cycle that began ``tau`` hours
   ago the loss is ``a * ((v + tau)**b - v**b)``; ``v`` is the Kijima virtual age the cycle
   started from (0 in the source's model). Each cycle draws its own ``a`` and ``b``.
2. **Shocks** (fatigue, elastomer damage, contamination) arrive as a homogeneous Poisson process
   in working hours. Each opens a shock cycle whose damage grows as ``c * s**d`` with ``s`` hours
   since it arrived, until a CM repairs it; each shock draws its own ``c`` and ``d``.
3. **Maintenance** chosen by a policy at the end of the hour:
   - SM (nitrogen and oil service) gives back ``CSM`` of the type I loss and starts a new ageing
     cycle;
   - CM (corrective repair) gives back ``CCM``, first from the pending shock damage, the rest
     from type I loss (a major repair includes the service), clears the shocks and starts a new
     ageing cycle (so the 40-hour service clock restarts, as in the source's Table 5.1);
   - rebuild makes the strut new: PI = 1, virtual age 0.

PI = 1 - (type I loss) - (shock loss), never below 0 and never above ``pi_max``. Maintenance is
instantaneous in working hours: downtime is not working time (environments charge for it).

The state is an explicit, copyable :class:`AgeingState`, so an environment can step it and a
policy can read it. All randomness comes from one ``numpy.random.Generator``: shocks and the
per-cycle parameter draws use two streams spawned from it, so the shock sequence is the same for
every policy given the same seed (common random numbers). Given one generator *per truck*, each
truck draws from its own two streams and its hours are split only at its own shock arrivals, so
a truck's path does not depend on which other trucks are simulated with it: a batch of
environments and one environment per truck give the same numbers, bit for bit. In that mode,
unless a parameter is drawn uniform, :meth:`AgeingProcess.advance` and
:meth:`AgeingProcess.apply` run truck by truck in compiled loops (:mod:`.compiled_process`), which
follow this module's numpy code operation for operation.
"""

from __future__ import annotations

import copy
import operator
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, fields
from enum import IntEnum
from typing import Literal

import numpy as np

from hislo.sims.ageing import compiled_process
from hislo.sims.ageing.config import AgeingConfig, ParamDist
from hislo.sims.ageing.pi import performance_index
from hislo.sims.ageing.streams import TruckStreams, runs
from hislo.sims.compiled import c_writable

HOURS_PER_DAY = 15
DAYS_PER_YEAR = 330
HOURS_PER_YEAR = HOURS_PER_DAY * DAYS_PER_YEAR  # 4,950 working hours: one truck year
STRUT_LIFE_H = 7 * HOURS_PER_YEAR  # 34,650 working hours: the source's 7-year strut life

_EMPTY = compiled_process.EMPTY  # marks an unused shock slot


class Maintenance(IntEnum):
    """What is done to a truck at the end of a working hour."""

    OPERATE = 0
    SM = 1
    CM = 2
    REBUILD = 3


# Plain ints for the hot paths: looking a member up on an Enum class goes through
# EnumType.__getattr__ (about a microsecond in Python 3.11), and these run every truck-hour.
_OPERATE, _SM, _CM = int(Maintenance.OPERATE), int(Maintenance.SM), int(Maintenance.CM)
_REBUILD = int(Maintenance.REBUILD)
assert (_OPERATE, _SM, _CM, _REBUILD) == (
    compiled_process.OPERATE,
    compiled_process.SM,
    compiled_process.CM,
    compiled_process.REBUILD,
), "the compiled loops read actions by these values"


@dataclass
class AgeingState:
    """Everything needed to continue the process; arrays over trucks (n) and struts (S).

    Per strut (n, S): ``loss_ageing`` and ``loss_shock`` (PI points lost to each mechanism, net
    of maintenance), ``cycle_loss_ageing`` and ``cycle_loss_shock`` (lost since the cycle began),
    ``virtual_age_h``, this cycle's ``a`` and ``b``, ``n_shocks``, ``next_shock_h`` (age at which
    the next shock arrives). Per shock slot (n, S, K): ``shock_age_h`` (-1 = empty), its ``c``,
    ``d``. Per truck (n,): ``age_h`` and the hours since SM, CM and rebuild, and the counts
    (``n_sm_since_rebuild``: the SMs of the struts as they are, what a drifting SM quality reads).
    """

    loss_ageing: np.ndarray
    cycle_loss_ageing: np.ndarray
    loss_shock: np.ndarray
    cycle_loss_shock: np.ndarray
    virtual_age_h: np.ndarray
    a: np.ndarray
    b: np.ndarray
    n_shocks: np.ndarray
    next_shock_h: np.ndarray
    shock_age_h: np.ndarray
    shock_c: np.ndarray
    shock_d: np.ndarray
    age_h: np.ndarray
    hours_since_sm: np.ndarray
    hours_since_cm: np.ndarray
    hours_since_rebuild: np.ndarray
    n_sm: np.ndarray
    n_cm: np.ndarray
    n_rebuild: np.ndarray
    n_sm_since_rebuild: np.ndarray

    @property
    def pi(self) -> np.ndarray:
        """Performance index per truck and strut, (n, S)."""
        return performance_index(self.loss_ageing, self.loss_shock)

    @property
    def pending_shocks(self) -> np.ndarray:
        """Unrepaired shock cycles per truck and strut, (n, S)."""
        return (self.shock_age_h != _EMPTY).sum(axis=-1)

    @property
    def oldest_pending_shock_h(self) -> np.ndarray:
        """Hours since the oldest unrepaired shock on any strut of each truck; -1 if none, (n,)."""
        return self.shock_age_h.reshape(self.shock_age_h.shape[0], -1).max(axis=1)

    def copy(self) -> AgeingState:
        """A deep copy (the arrays are not shared)."""
        return copy.deepcopy(self)

    def select(self, index: int | slice | np.ndarray) -> AgeingState:
        """The state of some trucks, as a new state (copies)."""
        return AgeingState(**{f.name: getattr(self, f.name)[index].copy() for f in fields(self)})

    def set_truck(self, truck: int, other: AgeingState, other_truck: int = 0) -> None:
        """Overwrite one truck with a truck of another state (same struts and shock slots)."""
        for f in fields(self):
            getattr(self, f.name)[truck] = getattr(other, f.name)[other_truck]


Policy = Callable[[AgeingState], np.ndarray]
"""A maintenance policy: reads the state at the end of an hour, returns one action per truck."""


@dataclass(frozen=True)
class FixedSchedule:
    """Rule-based maintenance: SM on a fixed clock, CM a fixed delay after a shock, rebuild rules.

    The source's regime is ``FixedSchedule(sm_interval_h=40, cm_delay_h=12)``: SM every 40
    working hours since the last SM or CM, CM 12 h after a shock (its ``TC``), no rebuild.

    :param sm_interval_h: hours between SMs (counted from the last SM or CM); None: never.
    :param cm_delay_h: CM this many hours after a shock arrived; None: never repair shocks.
    :param rebuild_pi: rebuild when the lowest strut PI of a truck falls below this; None: never.
    :param rebuild_interval_h: rebuild every this many hours since the last rebuild; None: never.
    """

    sm_interval_h: int | None = 40
    cm_delay_h: int | None = 12
    rebuild_pi: float | None = None
    rebuild_interval_h: int | None = None

    def __post_init__(self) -> None:
        for name in ("sm_interval_h", "rebuild_interval_h"):
            v = getattr(self, name)
            if v is not None and (int(v) != v or v < 1):
                raise ValueError(f"`{name}` must be a positive whole number of hours, got {v}")
        if self.cm_delay_h is not None and (
            int(self.cm_delay_h) != self.cm_delay_h or self.cm_delay_h < 0
        ):
            raise ValueError(
                f"`cm_delay_h` must be a whole number of hours >= 0, got {self.cm_delay_h}"
            )
        if self.rebuild_pi is not None and not 0.0 < self.rebuild_pi < 1.0:
            raise ValueError(f"`rebuild_pi` must lie in (0, 1), got {self.rebuild_pi}")

    def __call__(self, state: AgeingState) -> np.ndarray:
        n = state.age_h.shape[0]
        action = np.full(n, _OPERATE, dtype=np.int8)
        if self.sm_interval_h is not None:
            action[state.hours_since_sm >= self.sm_interval_h] = _SM
        if self.cm_delay_h is not None:
            action[state.oldest_pending_shock_h >= self.cm_delay_h] = _CM
        if self.rebuild_pi is not None:
            action[state.pi.min(axis=1) < self.rebuild_pi] = _REBUILD
        if self.rebuild_interval_h is not None:
            action[state.hours_since_rebuild >= self.rebuild_interval_h] = _REBUILD
        return action


BASELINE_POLICY = FixedSchedule(sm_interval_h=40, cm_delay_h=12)
"""The source's regime: SM every 40 h, CM 12 h after each shock, no rebuild."""


def hours_per_truck(hours: int | np.ndarray, n: int) -> np.ndarray:
    """``hours`` (one number, or one per truck) as a new C-ordered int64 array of ``n``: the
    compiled loops take one signature whatever was passed."""
    if isinstance(hours, np.ndarray) and hours.shape == (n,):
        return hours.astype(np.int64)  # a copy, C-ordered
    return np.array(np.broadcast_to(np.asarray(hours, dtype=np.int64), (n,)))


_STATE_FIELDS = tuple(f.name for f in fields(AgeingState))
_arrays: Callable[[AgeingState], tuple[np.ndarray, ...]] = operator.attrgetter(*_STATE_FIELDS)
"""The state's arrays in field order, as :mod:`.compiled_process` takes them (one C call)."""


_NO_PATH = np.empty((0, 1, 1))
_RESERVE = 8
"""Unused draws each truck's block holds before a compiled loop runs (so that a loop rarely
stops for a refill)."""
_LOOP_MODES = {
    "absolute": compiled_process.ABSOLUTE,
    "relative": compiled_process.RELATIVE,
    "renew": compiled_process.RENEW,
}


def _loop_dist(dist: ParamDist) -> tuple[float, float, float]:
    """A parameter draw as a row of :mod:`.compiled_process`' ``dists``: kind, value, spread."""
    if not dist.random:
        return (compiled_process.FIXED, dist.value, 0.0)
    kinds = {"normal": compiled_process.NORMAL, "lognormal": compiled_process.LOGNORMAL}
    return (kinds[dist.dist], dist.value, dist.spread)


class AgeingProcess:
    """Steps an :class:`AgeingState` hour by hour for many trucks at once.

    :param config: the process parameters.
    :param rng: the only source of randomness; two streams are spawned from it (shocks, draws).
        A sequence of generators, one per truck, gives every truck its own two streams (the
        state must then have that many trucks) and keeps trucks independent of each other.
    :param loops: ``"compiled"`` steps per-truck processes one truck at a time in compiled
        loops (:mod:`.compiled_process`), ``"numpy"`` all trucks at once in numpy (the reference,
        and the only way for a shared generator or a uniform parameter draw, which use it
        whatever this says).
    """

    def __init__(
        self,
        config: AgeingConfig,
        rng: np.random.Generator | Sequence[np.random.Generator],
        loops: Literal["compiled", "numpy"] = "compiled",
    ) -> None:
        if loops not in ("compiled", "numpy"):
            raise ValueError(f"`loops` must be 'compiled' or 'numpy', got {loops!r}")
        self.config = config
        self.truckwise = not isinstance(rng, np.random.Generator)
        if isinstance(rng, np.random.Generator):
            self._shock_rng, self._draw_rng = rng.spawn(2)
        else:
            if len(rng) < 1:
                raise ValueError("`rng`: give one generator, or one per truck (at least one)")
            pairs = [g.spawn(2) for g in rng]
            self._shocks = TruckStreams([s for s, _ in pairs], "exponential")
            # The parameter draws read ahead too unless one of them is uniform (another kind of
            # draw on the same stream); then each truck draws directly, one call at a time.
            uniform = any(d.random and d.dist == "uniform" for d in config.draws())
            self._draw_rngs = [d for _, d in pairs]
            self._draws = None if uniform else TruckStreams(self._draw_rngs, "normal")
        # Floor of the type I loss: 0 keeps PI <= 1; negative only for better-than-new.
        self._floor = 1.0 - config.pi_max
        self._loops = loops
        self._effects = bool(config.effects)  # read every step: computed once (frozen config)
        if self.compiled:
            self._dists = np.array([_loop_dist(d) for d in config.draws()])
            self._modes = np.array([_LOOP_MODES[config.sm.mode], _LOOP_MODES[config.cm.mode]])
            rate = config.shock_rate_per_h
            self._interarrival_h = 1.0 / rate if rate > 0.0 else np.inf
            self._scratch = compiled_process.scratch(config.n_struts, config.max_pending_shocks)

    @property
    def compiled(self) -> bool:
        """Whether :meth:`advance` and :meth:`apply` run in :mod:`.compiled_process` (per-truck
        mode with the parameter draws read ahead, unless built with ``loops="numpy"``)."""
        return (
            self._loops == "compiled"
            and self.truckwise
            and self._draws is not None
            and not self._effects  # the loops hold the source's model only
        )

    @classmethod
    def per_truck(cls, config: AgeingConfig, n_trucks: int) -> AgeingProcess:
        """A per-truck process whose trucks receive their streams by :meth:`adopt_truck`
        (placeholders until then; nothing is spawned from any caller's generator)."""
        return cls(config, [np.random.default_rng(0) for _ in range(n_trucks)])

    def adopt_truck(self, truck: int, other: AgeingProcess, other_truck: int = 0) -> None:
        """Continue one truck with the random streams of a truck of another per-truck process
        (with :meth:`AgeingState.set_truck`, a truck built alone joins a batch unchanged; the
        other process must not draw for that truck again)."""
        if not (self.truckwise and other.truckwise):
            raise ValueError("adopt_truck needs processes built with one generator per truck")
        if (self._draws is None) != (other._draws is None):
            raise ValueError(
                "adopt_truck needs processes that draw alike: one reads its parameter draws "
                "ahead, the other (a uniform parameter) draws directly; give both one config"
            )
        self._shocks.adopt(truck, other._shocks, other_truck)
        self._draw_rngs[truck] = other._draw_rngs[other_truck]
        if self._draws is not None:
            assert other._draws is not None  # both read ahead (checked above)
            self._draws.adopt(truck, other._draws, other_truck)

    # -- random draws -------------------------------------------------------------------------
    def _sample(self, dist: ParamDist, trucks: np.ndarray) -> np.ndarray:
        """One draw of ``dist`` per entry of ``trucks`` (sorted truck indices), each from its
        truck's draw stream in per-truck mode."""
        if not self.truckwise:
            return dist.sample(self._draw_rng, (len(trucks),))
        return self._per_truck_draws((dist,), trucks)[0]

    def _per_truck_draws(self, dists: Sequence[ParamDist], trucks: np.ndarray) -> list[np.ndarray]:
        """Per-truck mode: for each truck with ``k`` entries in ``trucks`` (sorted), ``k`` draws of
        ``dists[0]`` from its draw stream, then ``k`` of ``dists[1]``, ... (as the truck alone
        draws them); one array per dist, in the order of ``trucks``."""
        if len(trucks) == 0:
            return [np.empty(0) for _ in dists]
        ids, starts, counts = runs(trucks)
        if self._draws is None:
            out = [np.empty(len(trucks)) for _ in dists]
            for i, start, k in zip(ids, starts, counts, strict=True):
                for values, dist in zip(out, dists, strict=True):
                    values[start : start + k] = dist.sample(self._draw_rngs[i], (int(k),))
            return out
        # Truck i's draws, laid out as its entries are: k of the first random dist, k of the next.
        n_random = sum(d.random for d in dists)
        z = self._draws.take_runs(ids, n_random * counts)
        first = np.repeat(starts, counts)
        at = n_random * first + (np.arange(len(trucks)) - first)
        k = np.repeat(counts, counts)
        out, j = [], 0
        for dist in dists:
            if dist.random:
                out.append(dist.from_standard_normal(z[at + j * k]))
                j += 1
            else:
                out.append(np.full(len(trucks), dist.value))
        return out

    def _draw_interarrival(self, trucks: np.ndarray) -> np.ndarray:
        """Hours to the next shock, one per entry of ``trucks`` (sorted truck indices)."""
        rate = self.config.shock_rate_per_h
        if rate == 0.0:
            return np.full(len(trucks), np.inf)
        if not self.truckwise:
            return self._shock_rng.exponential(1.0 / rate, size=len(trucks))
        return (1.0 / rate) * self._shocks.take(trucks)

    def _power_law_age(self, s_h: np.ndarray, interarrival_h: np.ndarray) -> np.ndarray:
        """The age since rebuild of the next shock after age ``s_h``, from the draws of the
        homogeneous process (``interarrival_h``: its hours, an exponential of mean 1 / rate):
        the power law's cumulative intensity ``rate T (s / T)**beta`` moves on by as much as
        the homogeneous one would (the same draws, so common random numbers hold)."""
        beta = self.config.shock_rate_age_exponent
        if beta == 1.0:
            return s_h + interarrival_h
        big_t = self.config.shock_rate_reference_h
        return big_t * ((s_h / big_t) ** beta + interarrival_h / big_t) ** (1.0 / beta)

    def _next_arrival(self, state: AgeingState, due: np.ndarray) -> None:
        """The next arrival where a shock just arrived (``due``: per strut)."""
        trucks = np.nonzero(due)[0]
        gaps = self._draw_interarrival(trucks)
        if self.config.shock_rate_age_exponent == 1.0:
            state.next_shock_h[due] += gaps
            return
        rebuilt_at = (state.age_h - state.hours_since_rebuild)[trucks]
        s = state.next_shock_h[due] - rebuilt_at
        state.next_shock_h[due] = rebuilt_at + self._power_law_age(s, gaps)

    def _restart_arrivals(self, state: AgeingState, trucks: np.ndarray) -> None:
        """At a rebuild (before its counters reset): the power law starts again from age 0,
        with what was left of the pending arrival's exponential (memoryless: no new draw)."""
        beta = self.config.shock_rate_age_exponent
        if beta == 1.0:
            return
        big_t = self.config.shock_rate_reference_h
        now = state.hours_since_rebuild[trucks, None].astype(np.float64)
        s_next = state.next_shock_h[trucks] - (state.age_h[trucks, None] - now)
        left = big_t * ((s_next / big_t) ** beta - (now / big_t) ** beta)  # in HPP hours
        state.next_shock_h[trucks] = state.age_h[trucks, None] + self._power_law_age(
            np.zeros_like(left), left
        )

    # -- construction -------------------------------------------------------------------------
    def new_state(self, n_trucks: int) -> AgeingState:
        """``n_trucks`` trucks with brand-new struts at age 0."""
        if n_trucks < 1:
            raise ValueError(f"`n_trucks` must be at least 1, got {n_trucks}")
        if self.truckwise and n_trucks != len(self._draw_rngs):
            raise ValueError(
                f"this process has one generator per truck ({len(self._draw_rngs)}); "
                f"asked for {n_trucks} trucks"
            )
        S, K = self.config.n_struts, self.config.max_pending_shocks
        zeros = np.zeros((n_trucks, S))
        izeros = np.zeros(n_trucks, dtype=np.int64)
        state = AgeingState(
            loss_ageing=zeros.copy(),
            cycle_loss_ageing=zeros.copy(),
            loss_shock=zeros.copy(),
            cycle_loss_shock=zeros.copy(),
            virtual_age_h=zeros.copy(),
            a=zeros.copy(),
            b=zeros.copy(),
            n_shocks=np.zeros((n_trucks, S), dtype=np.int64),
            next_shock_h=self._power_law_age(
                np.zeros(n_trucks * S),
                self._draw_interarrival(np.repeat(np.arange(n_trucks), S)),
            ).reshape(n_trucks, S),
            shock_age_h=np.full((n_trucks, S, K), _EMPTY, dtype=np.int64),
            shock_c=np.zeros((n_trucks, S, K)),
            shock_d=np.zeros((n_trucks, S, K)),
            age_h=izeros.copy(),
            hours_since_sm=izeros.copy(),
            hours_since_cm=izeros.copy(),
            hours_since_rebuild=izeros.copy(),
            n_sm=izeros.copy(),
            n_cm=izeros.copy(),
            n_rebuild=izeros.copy(),
            n_sm_since_rebuild=izeros.copy(),
        )
        self._new_ageing_cycle(state, np.ones((n_trucks, S), dtype=bool))
        return state

    # -- one hour -----------------------------------------------------------------------------
    def advance_hour(self, state: AgeingState) -> None:
        """Age every truck by one working hour and let shocks arrive (in place)."""
        self.advance(state, 1)

    def advance(
        self, state: AgeingState, hours: int | np.ndarray, path: bool = False
    ) -> np.ndarray | None:
        """Age every truck by ``hours`` working hours without maintenance (in place).

        The losses have closed forms between shock arrivals, so the hours go in segments that
        end where a shock arrives, not one by one; a shock arriving during an hour opens its
        cycle at the end of that hour and its damage grows from the next. Segments end at any
        truck's arrival, or (per-truck mode) at each truck's own.

        :param hours: working hours to advance (>= 1), or one number per truck (>= 0; per-truck
            mode only).
        :param path: return the PI at the end of every hour, shape (max hours, n, S); a truck
            with fewer hours leaves the rest of its rows undefined (NaN or finite values that
            are not its PI: mask them by its hours, not by ``isnan``).
        """
        n = state.age_h.shape[0]
        scalar = np.ndim(hours) == 0
        per_truck = hours_per_truck(hours, n)
        if scalar and int(hours) < 1:
            raise ValueError(f"`hours` must be at least 1, got {hours}")
        lowest, total = int(per_truck.min()), int(per_truck.max())
        if not scalar and (not self.truckwise or lowest < 0):
            raise ValueError(
                f"`hours` per truck needs a per-truck process and whole numbers >= 0, got {hours}"
            )
        pis = np.full((total, *state.loss_ageing.shape), np.nan) if path else None
        if self.compiled:
            self._advance_compiled(state, per_truck, pis)
            return pis
        done = np.zeros(n, dtype=np.int64)
        while (done < per_truck).any():
            # The segment runs to the hour of the next shock arrival (or the end).
            if self.truckwise:
                next_arrival = np.ceil(state.next_shock_h.min(axis=1)) - state.age_h
            else:
                next_arrival = np.full(n, np.ceil(state.next_shock_h.min()) - state.age_h.min())
            seg = np.minimum(per_truck - done, np.maximum(1.0, next_arrival)).astype(np.int64)
            seg[done >= per_truck] = 0
            self._age_segment(state, seg, done, pis)
            done += seg
            due = state.next_shock_h <= state.age_h[:, None]
            while due.any():
                self._open_shocks(state, due)
                self._next_arrival(state, due)
                due = state.next_shock_h <= state.age_h[:, None]
        return pis

    def _loop_arrays(self, state: AgeingState) -> tuple[np.ndarray, ...]:
        """The state's arrays for :mod:`.compiled_process`, once its shape is checked: the loops
        index the streams and their scratch by it, and numba checks no bounds."""
        shape = (len(self._draw_rngs), self.config.n_struts, self.config.max_pending_shocks)
        if state.shock_age_h.shape != shape:
            raise ValueError(
                f"this process steps {shape[0]} trucks of {shape[1]} strut(s) with "
                f"{shape[2]} shock slots each; the state has (trucks, struts, slots) "
                f"{state.shock_age_h.shape}: use a state from this process's new_state"
            )
        return _arrays(state)

    def _advance_compiled(
        self, state: AgeingState, hours: np.ndarray, pis: np.ndarray | None
    ) -> None:
        """:meth:`advance` in :mod:`.compiled_process` (per-truck mode, draws read ahead)."""
        st = self._loop_arrays(state)
        path = _NO_PATH if pis is None else pis
        shocks, draws = self._shocks, self._draws
        assert draws is not None  # compiled only where the draws are read ahead
        shocks.reserve(_RESERVE)
        draws.reserve(_RESERVE)
        start = 0
        while True:
            status = compiled_process.advance(
                hours,
                st,
                path,
                pis is not None,
                (shocks.block, shocks.used, draws.block, draws.used),
                self._dists,
                self._interarrival_h,
                *self._scratch,
                start,
            )
            if status == compiled_process.DONE:
                return
            start, short = divmod(status, 2)
            (shocks if short == compiled_process.SHORT_SHOCKS else draws).make_room(start)

    def _apply_compiled(self, state: AgeingState, actions: np.ndarray) -> None:
        """:meth:`apply` in :mod:`.compiled_process` (per-truck mode, draws read ahead)."""
        st = self._loop_arrays(state)
        draws = self._draws
        assert draws is not None
        draws.reserve(_RESERVE)
        start = 0
        while True:
            status = compiled_process.apply(
                actions,
                st,
                draws.block,
                draws.used,
                self._dists,
                self._modes,
                self.config.virtual_age_factor,
                self._floor,
                start,
            )
            if status == compiled_process.DONE:
                return
            start = status // 2
            draws.make_room(start)

    def _age_segment(
        self, state: AgeingState, m: np.ndarray, offset: np.ndarray, pis: np.ndarray | None
    ) -> None:
        """Age truck ``i`` by ``m[i]`` hours (0: not at all), its path rows from ``offset[i]``."""
        m_max = int(m.max())
        moving = m > 0
        rows = np.flatnonzero(moving)
        # After a mid-step shock arrival only a few trucks have hours left: compute theirs alone
        # (element by element the same numbers as over every truck).
        sel: slice | np.ndarray = slice(None) if len(rows) == len(m) else rows
        last = m[rows] - 1  # row of each moving truck's last hour in the segment arrays
        k = np.arange(1, m_max + 1, dtype=np.float64)[:, None, None]
        t0 = state.virtual_age_h[sel] + state.hours_since_sm[sel, None]
        b = state.b[sel]
        start = t0**b
        ageing = state.a[sel] * ((t0 + k) ** b - start)  # (m, moving, S), since segment start
        cov = self.config.covariate
        if cov is not None and cov.ageing_rate_per_sd != 0.0:
            # Hour by hour, each hour's loss at the covariate of its loss-weighted mean time
            # (late minutes of an hour age more: d(x**b)), as the fit's replay weighs a stretch.
            x0, x1 = t0 + k - 1.0, t0 + k
            grown = x1**b - x0**b
            with np.errstate(divide="ignore", invalid="ignore"):
                mean_x = b / (b + 1) * (x1 ** (b + 1) - x0 ** (b + 1)) / grown
            within = np.where(grown > 0, mean_x - x0, 0.5)
            t_mean = state.age_h[sel][None, :, None] + k - 1.0 + within
            rate = np.exp(cov.ageing_rate_per_sd * cov.z(t_mean))
            ageing = np.cumsum(np.diff(ageing, axis=0, prepend=0.0) * rate, axis=0)
        shock = np.zeros_like(ageing) if pis is not None else None
        # Shock cycles are rare (a few trucks at a time): work on the active slots only.
        truck, strut, slot = np.nonzero((state.shock_age_h != _EMPTY) & moving[:, None, None])
        d_end = np.zeros_like(state.loss_shock)
        if len(truck):
            s0 = state.shock_age_h[truck, strut, slot].astype(np.float64)
            d = state.shock_d[truck, strut, slot]
            c = state.shock_c[truck, strut, slot]
            grow = c * ((s0 + k[:, :, 0]) ** d - s0**d)  # (m, active)
            np.add.at(d_end, (truck, strut), grow[m[truck] - 1, np.arange(len(truck))])
            if shock is not None:
                at = truck if isinstance(sel, slice) else np.searchsorted(rows, truck)
                np.add.at(shock, (slice(None), at, strut), grow)  # type: ignore[arg-type]
            state.shock_age_h[truck, strut, slot] += m[truck]
        if pis is not None and shock is not None:
            full = performance_index(state.loss_ageing[sel] + ageing, state.loss_shock[sel] + shock)
            o = offset[rows]
            if (o == o[0]).all():
                # The usual segment: every moving truck from the same row. A truck with fewer
                # hours gets rows past its own: each row below its hours is written last by the
                # later segment that covers it, and the rest lie past its hours (undefined, as
                # `advance` documents).
                pis[o[0] : o[0] + m_max, sel] = full
            else:
                hour, who = np.nonzero(np.arange(m_max)[:, None] < m[rows][None, :])
                pis[offset[rows[who]] + hour, rows[who]] = full[hour, who]
        step = ageing[last, np.arange(len(rows))]
        state.loss_ageing[rows] += step
        state.cycle_loss_ageing[rows] += step
        state.loss_shock += d_end
        state.cycle_loss_shock += d_end
        for counter in (
            state.age_h,
            state.hours_since_sm,
            state.hours_since_cm,
            state.hours_since_rebuild,
        ):
            counter += m

    def apply(self, state: AgeingState, actions: np.ndarray) -> None:
        """Carry out one action per truck (in place); see :class:`Maintenance`."""
        actions = np.asarray(actions)
        if actions.shape != state.age_h.shape:
            raise ValueError(
                f"expected one action per truck, shape {state.age_h.shape}, got {actions.shape}"
            )
        outside = actions.size > 0 and (actions.min() < _OPERATE or actions.max() > _REBUILD)
        fractional = not np.issubdtype(actions.dtype, np.integer) and (actions % 1 != 0).any()
        if outside or fractional:
            raise ValueError(f"actions must be 0..3 (operate, SM, CM, rebuild), got {actions}")
        if self.compiled:
            if actions.any():
                # A writable int64 copy where needed: one compiled signature.
                self._apply_compiled(state, c_writable(actions, np.int64))
            return
        if (sm := actions == _SM).any():
            self._scheduled_maintenance(state, sm)
        if (cm := actions == _CM).any():
            self._corrective_maintenance(state, cm)
        if (rb := actions == _REBUILD).any():
            self._rebuild(state, rb)

    def inject_shock(self, state: AgeingState, trucks: np.ndarray) -> None:
        """Open a shock cycle now on every strut of the selected trucks (for scripted runs)."""
        mask = np.zeros(state.n_shocks.shape, dtype=bool)
        mask[np.asarray(trucks)] = True
        self._open_shocks(state, mask)

    # -- maintenance ---------------------------------------------------------------------------
    def _scheduled_maintenance(self, state: AgeingState, trucks: np.ndarray) -> None:
        m = np.broadcast_to(trucks[:, None], state.loss_ageing.shape)
        sm = self.config.sm
        if sm.mode == "renew":
            state.loss_ageing[m] = 0.0
            state.virtual_age_h[m] = 0.0
        else:
            give = self._restoration_amount(sm.mode, sm.amount, state.cycle_loss_ageing, m)
            give = give * self._sm_quality(state, m)
            state.loss_ageing[m] = np.maximum(state.loss_ageing[m] - give, self._floor)
        state.n_sm[trucks] += 1
        state.n_sm_since_rebuild[trucks] += 1
        self._new_ageing_cycle(state, m, keep_virtual_age=sm.mode != "renew")
        state.hours_since_sm[trucks] = 0

    def _corrective_maintenance(self, state: AgeingState, trucks: np.ndarray) -> None:
        m = np.broadcast_to(trucks[:, None], state.loss_shock.shape)
        cm = self.config.cm
        if cm.mode == "renew":
            state.loss_shock[m] = 0.0
        else:
            give = self._restoration_amount(cm.mode, cm.amount, state.cycle_loss_shock, m)
            from_shock = np.minimum(give, state.loss_shock[m])
            state.loss_shock[m] -= from_shock
            state.loss_ageing[m] = np.maximum(
                state.loss_ageing[m] - (give - from_shock), self._floor
            )
        state.cycle_loss_shock[m] = 0.0
        state.shock_age_h[trucks] = _EMPTY
        state.n_cm[trucks] += 1
        self._new_ageing_cycle(state, m, keep_virtual_age=True)
        state.hours_since_sm[trucks] = 0
        state.hours_since_cm[trucks] = 0

    def _rebuild(self, state: AgeingState, trucks: np.ndarray) -> None:
        m = np.broadcast_to(trucks[:, None], state.loss_ageing.shape)
        for arr in (
            state.loss_ageing,
            state.loss_shock,
            state.cycle_loss_shock,
            state.virtual_age_h,
        ):
            arr[m] = 0.0
        state.shock_age_h[trucks] = _EMPTY
        state.n_rebuild[trucks] += 1
        state.n_sm_since_rebuild[trucks] = 0
        self._restart_arrivals(state, trucks)
        self._new_ageing_cycle(state, m, keep_virtual_age=False)
        for counter in (state.hours_since_sm, state.hours_since_cm, state.hours_since_rebuild):
            counter[trucks] = 0

    # -- helpers -------------------------------------------------------------------------------
    def _sm_quality(self, state: AgeingState, m: np.ndarray) -> np.ndarray | float:
        """The factor on what an SM gives back where ``m`` (per strut): the drift with the SMs
        since the rebuild and the covariate at this hour (1 in the source's model)."""
        cfg, factor = self.config, 1.0
        if cfg.sm_quality_drift_per_sm != 0.0:
            k = np.broadcast_to(state.n_sm_since_rebuild[:, None], m.shape)[m]
            factor = np.maximum(1.0 + cfg.sm_quality_drift_per_sm * k, 0.0)
        if cfg.covariate is not None and cfg.covariate.sm_quality_per_sd != 0.0:
            t = np.broadcast_to(state.age_h[:, None], m.shape)[m]
            factor = factor * np.exp(cfg.covariate.sm_quality_per_sd * cfg.covariate.z(t))
        return factor

    def _restoration_amount(
        self,
        mode: str,
        amount: ParamDist,
        cycle_loss: np.ndarray,
        m: np.ndarray,
    ) -> np.ndarray:
        draw = self._sample(amount, np.nonzero(m)[0])
        return draw * cycle_loss[m] if mode == "relative" else draw

    def _new_ageing_cycle(
        self, state: AgeingState, m: np.ndarray, keep_virtual_age: bool = False
    ) -> None:
        """Start a new type I cycle where ``m``: bank the virtual age, draw this cycle's a, b."""
        if keep_virtual_age:
            hours = np.broadcast_to(state.hours_since_sm[:, None], m.shape)[m]
            state.virtual_age_h[m] += self.config.virtual_age_factor * hours
        state.cycle_loss_ageing[m] = 0.0
        trucks = np.nonzero(m)[0]
        if self.truckwise:  # per truck: its a draws, then its b draws (as one truck alone)
            state.a[m], state.b[m] = self._per_truck_draws((self.config.a, self.config.b), trucks)
            return
        state.a[m] = self._sample(self.config.a, trucks)
        state.b[m] = self._sample(self.config.b, trucks)

    def _open_shocks(self, state: AgeingState, due: np.ndarray) -> None:
        state.n_shocks[due] += 1
        slots = state.shock_age_h[due]  # (k, K) copy
        free = slots == _EMPTY
        has_free = free.any(axis=1)
        first = np.argmax(free, axis=1)
        rows = np.flatnonzero(has_free)
        slots[rows, first[rows]] = 0
        state.shock_age_h[due] = slots
        trucks = np.nonzero(due)[0][rows]
        c = state.shock_c[due]
        d = state.shock_d[due]
        if self.truckwise:  # per truck: its c draws, then its d draws (as one truck alone)
            c_new, d_new = self._per_truck_draws((self.config.c, self.config.d), trucks)
        else:
            c_new = self._sample(self.config.c, trucks)
            d_new = self._sample(self.config.d, trucks)
        c[rows, first[rows]] = c_new
        d[rows, first[rows]] = d_new
        state.shock_c[due] = c
        state.shock_d[due] = d


@dataclass
class FleetHistory:
    """Result of :func:`simulate_fleet`.

    ``t_h`` (R,) are the recorded working hours; ``pi`` (R, n, S) is the PI at the end of each
    recorded hour, after that hour's maintenance (float32 to keep 1,000 trucks x 7 years small);
    ``final`` is the state at the end.
    """

    t_h: np.ndarray
    pi: np.ndarray
    final: AgeingState

    def mean_pi(self) -> np.ndarray:
        """Mean PI over trucks and struts at each recorded hour, (R,)."""
        return self.pi.mean(axis=(1, 2), dtype=np.float64)


def simulate_fleet(
    n_trucks: int,
    hours: int,
    policy: Policy | None = None,
    rng: np.random.Generator | int | None = None,
    config: AgeingConfig | None = None,
    record_every_h: int = 1,
    progress: bool = False,
) -> FleetHistory:
    """Run ``n_trucks`` trucks from new for ``hours`` working hours under ``policy``.

    :param n_trucks: number of trucks, simulated together as numpy arrays.
    :param hours: working hours to simulate (34,650 for a 7-year strut life).
    :param policy: maintenance policy; default the source's regime, :data:`BASELINE_POLICY`.
    :param rng: a ``numpy.random.Generator`` (or a seed for one); the same seed gives the same
        path, bit for bit.
    :param config: process parameters; default :class:`AgeingConfig` ().
    :param record_every_h: keep the PI every this many hours (and always hour 0).
    :param progress: show a progress bar.
    """
    if hours < 0 or int(hours) != hours:
        raise ValueError(f"`hours` must be a whole number >= 0, got {hours}")
    if record_every_h < 1:
        raise ValueError(f"`record_every_h` must be at least 1, got {record_every_h}")
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    process = AgeingProcess(config or AgeingConfig(), generator)
    policy = policy or BASELINE_POLICY
    state = process.new_state(n_trucks)
    record_h = np.arange(0, hours + 1, record_every_h)
    pi = np.empty((len(record_h), n_trucks, process.config.n_struts), dtype=np.float32)
    pi[0] = state.pi
    r = 1
    steps: Iterable[int] = range(1, hours + 1)
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, desc="ageing", unit="h", mininterval=0.5, disable=None)
    for h in steps:
        process.advance_hour(state)
        process.apply(state, policy(state))
        if r < len(record_h) and h == record_h[r]:
            pi[r] = state.pi
            r += 1
    return FleetHistory(t_h=record_h, pi=pi, final=state)
