"""The optimum as the yardstick: finite-horizon dynamic programming for both strut envs.

Both framings of :class:`~hislo.sims.maintenance.MaintenanceSim` are solved by backward
induction over a discretised *full-information* state, with the env's own cost model (``Costs``,
``w_wbv``, ``cost_scale``, ``pi_floor``, the failure cost with its per-remaining-hour part,
downtime) and the env's own seat metric (a table of exposure per working hour built once from
the truck's strut model and seat surrogate). :class:`OptimalPolicy` then acts in the real env
by reading the TRUE state (``env.unwrapped.sim.state``), so its cost is measured on the same
paired episodes as every other policy; it is a yardstick, not an agent.

State of ``hislo/StrutMaintenance-v0`` (one decision per ``decision_hours`` shift):

- ``L``: PI points lost apart from pending shocks (type I loss plus residual shock loss left
  by earlier CMs), linear interpolation on ``n_loss`` nodes over ``[0, 1 - pi_floor]``;
- ``tau``: hours since SM (or CM / rebuild), a multiple of the shift, capped at
  ``max_hours_since_sm_h`` (beyond it ageing continues at the cap's rate);
- pending shocks: ages in shifts of the oldest and the second-oldest unrepaired shock, each
  capped at ``max_pending_shifts``; a third pending shock is ignored;
- time: the decision epoch (the truck's age), to the horizon.

State of ``hislo/StrutMaintenanceInterval-v0`` (one decision per SM): ``L``, the age in hours of
a shock still pending at the SM (younger than ``cm_delay_h``, or none), and the epoch; hours
since SM are 0 at every decision. Within an interval the env's rules (CM ``cm_delay_h`` after
a shock, rebuild below ``rebuild_pi`` at the end of each work chunk, SM at the end) are
followed hour by hour, with the first shock of each fresh ageing cycle at every possible hour.

Approximations (also in docs/optimum.md):

1. The per-cycle parameter draws (a, b, c, d, CSM) enter through their expectations: the
   DP moves along the expected loss path ``E[a] (E[(v+t)^b] - E[v^b])`` and the expected shock
   damage ``E[c s^d]``; CSM is its mean. CCM (spread 0.35 in log) is integrated by
   Gauss-Hermite quadrature on ``n_ccm_nodes`` nodes.
2. The Kijima virtual age is ``q * (age - tau)``, i.e. the hours since rebuild are taken as the
   truck's age: a rebuild resets PI and shocks in the DP but not the virtual age (it
   slightly undervalues rebuilds); the virtual age is held fixed over blocks of
   ``block_h`` hours.
3. Residual shock loss after a CM (damage beyond CCM) is added to ``L``: it lowers PI (and is
   given back first by the next CM) as in the env, but in the seat table it counts as gas loss
   rather than orifice wear.
4. A shock's age within its arrival shift is averaged over the 8 possible arrival hours; the
   damage of a shock that arrived during the current shift is left out of that shift's
   exposure and failure test (at most ``c 7^d``, 3e-4 PI).
5. Interval env: shocks arriving while one is pending (inside the ``cm_delay_h`` window) are
   cleared by its CM without their own damage; intervals' epochs are multiples of the gcd of
   the interval set.
6. Shock arrivals are the Poisson process, never the sim's pre-drawn next arrival (that would
   be clairvoyance); the policy reads every other field of the true state.
"""

from __future__ import annotations

import hashlib
import math
import pickle
import resource
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property, partial
from typing import Any

import numpy as np

from hislo.sims.ageing.config import AgeingConfig, ParamDist
from hislo.sims.ageing.process import AgeingState, Maintenance
from hislo.sims.maintenance import PI_SCORED_RANGE, Costs

# -- grids -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OptimumGrid:
    """Resolution of the DP; each field is refined in docs/optimum.md.

    :param n_loss: nodes of the loss ``L`` over ``[0, 1 - pi_floor]``.
    :param max_hours_since_sm_h: cap of the hours-since-SM axis (per-shift env).
    :param max_pending_shifts: cap of a pending shock's age in shifts (per-shift env).
    :param n_ccm_nodes: Gauss-Hermite nodes for the CM restoration CCM.
    :param block_h: hours over which the virtual age (and the operators) are held fixed.
    """

    n_loss: int = 41
    max_hours_since_sm_h: int = 200
    max_pending_shifts: int = 8
    n_ccm_nodes: int = 3
    block_h: int = 400

    def __post_init__(self) -> None:
        if self.n_loss < 2:
            raise ValueError(f"`n_loss` must be at least 2, got {self.n_loss}")
        if self.max_hours_since_sm_h < 1:
            raise ValueError(
                f"`max_hours_since_sm_h` must be >= 1, got {self.max_hours_since_sm_h}"
            )
        if self.max_pending_shifts < 0:
            raise ValueError(f"`max_pending_shifts` must be >= 0, got {self.max_pending_shifts}")
        if self.n_ccm_nodes < 1:
            raise ValueError(f"`n_ccm_nodes` must be >= 1, got {self.n_ccm_nodes}")
        if self.block_h < 1:
            raise ValueError(f"`block_h` must be >= 1, got {self.block_h}")

    @classmethod
    def parse(cls, text: str) -> OptimumGrid:
        """From ``"n_loss=61,max_pending_shifts=10"`` (unnamed fields keep their defaults)."""
        kwargs: dict[str, int] = {}
        names = set(cls.__dataclass_fields__)
        for part in filter(None, (p.strip() for p in text.split(","))):
            key, sep, value = part.partition("=")
            if not sep or key not in names:
                raise ValueError(
                    f"grid entry {part!r} is not NAME=INT with NAME one of "
                    f"{', '.join(sorted(names))}"
                )
            try:
                kwargs[key] = int(value)
            except ValueError:
                raise ValueError(f"grid entry {part!r}: {value!r} is not a whole number") from None
        return cls(**kwargs)


# -- the model the DP sees -----------------------------------------------------------------------


def _mean_power(x: np.ndarray, p: ParamDist) -> np.ndarray:
    """``E[x ** e]`` for an exponent ``e`` drawn from ``p`` (normal: closed form; else centre)."""
    x = np.asarray(x, dtype=np.float64)
    out = np.zeros_like(x)
    pos = x > 0
    lx = np.log(x[pos])
    if p.dist == "normal" and p.spread > 0:
        out[pos] = np.exp(p.value * lx + 0.5 * (p.spread * lx) ** 2)
    elif p.dist == "uniform" and p.spread > 0:
        lo, hi = p.value - p.spread, p.value + p.spread
        small = np.abs(lx) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            val = (np.exp(hi * lx) - np.exp(lo * lx)) / ((hi - lo) * lx)
        out[pos] = np.where(small, 1.0, val)
    else:  # fixed, or lognormal exponent (not used by the defaults): its centre
        out[pos] = np.exp(p.value * lx)
    return out


def _mean(p: ParamDist) -> float:
    """Mean of one parameter draw."""
    if p.dist == "lognormal" and p.spread > 0:
        return p.value * math.exp(0.5 * p.spread**2)
    return p.value


def _quadrature(p: ParamDist, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of a draw from ``p`` (Gauss-Hermite; lognormal in log space)."""
    if p.dist == "fixed" or p.spread == 0.0 or n == 1:
        return np.array([_mean(p)]), np.ones(1)
    x, w = np.polynomial.hermite_e.hermegauss(n)
    w = w / w.sum()
    if p.dist == "lognormal":
        return p.value * np.exp(p.spread * x), w
    if p.dist == "normal":
        return np.maximum(p.value + p.spread * x, 0.0), w
    u = np.linspace(-1, 1, n)  # uniform: equal-weight midpoints
    return p.value + p.spread * u, np.full(n, 1.0 / n)


@dataclass
class StrutProblem:
    """Everything of one env the DP needs: process, costs, reward weights, seat table.

    Build it with :meth:`from_env`; costs are in money per episode (``-reward * cost_scale``).
    """

    ageing: AgeingConfig
    costs: Costs
    pi_floor: float
    horizon_h: int
    exposure_cost_per_unit: float
    """Money per unit of exposure: ``w_wbv * cost_scale``."""
    table_loss: np.ndarray
    table_shock: np.ndarray
    table_exposure: np.ndarray
    """Exposure of one working hour at (loss, pending shock loss) nodes."""
    table_rms: np.ndarray
    """Vertical seat RMS of one HISLO event (what the observation measures), m/s², at the
    same nodes: the certainty-equivalent policy reads PI back from it."""
    _interp: Any = field(default=None, repr=False)

    @classmethod
    def from_env(cls, env: Any) -> StrutProblem:
        """Read the process, costs, weights and seat table of a (wrapped) strut env.

        :param env: a ``hislo/StrutMaintenance*-v0`` env (the gymnasium wrapper is fine).
        :raises ValueError: for a process the DP does not model (four independent struts,
            non-absolute restorations).
        """
        u = env.unwrapped
        sim, config = u.sim, u.config
        cfg: AgeingConfig = sim.ageing
        if cfg.independent_struts:
            raise ValueError("the DP models one PI per truck; use `independent_struts: false`")
        for name in ("sm", "cm"):
            if getattr(cfg, name).mode != "absolute":
                raise ValueError(
                    f"the DP models absolute restorations; `{name}.mode` is "
                    f"{getattr(cfg, name).mode!r}"
                )
        table_loss = np.linspace(0.0, 0.75, 151)
        table_shock = np.array([0, 2.5e-4, 5e-4, 1e-3, 2e-3, 5e-3, 0.01, 0.02, 0.05, 0.1, 0.25])
        mesh_l, mesh_s = np.meshgrid(table_loss, table_shock, indexing="ij")
        pi = np.clip(1.0 - mesh_l - mesh_s, *PI_SCORED_RANGE).reshape(-1)
        # The env scores a strut through its strut model at (PI, shock loss) and the surrogate
        # (MaintenanceSim.strut_states); the same two calls here, once, on the table's nodes.
        states = sim.surrogate.clip(sim.strut_model.state(pi, mesh_s.reshape(-1)))
        metrics = sim.surrogate(states)
        # Daily exposures priced per hour as if the day's hours were alike (PI moves little
        # within an 8-hour operator day): the env closes each day as it ends.
        daily = sim.daily.excess_per_hour(metrics["aw_z"], metrics["vdv_z"])
        exposure = {
            "rms": metrics["rms_vertical"],
            "aw": metrics["aw_z"],
            "a8_excess": daily["a8_excess"],
            "vdv_excess": daily["vdv_excess"],
        }[config.exposure_metric]
        return cls(
            ageing=cfg,
            costs=sim.costs,
            pi_floor=float(sim.pi_floor),
            horizon_h=int(config.horizon_h),
            exposure_cost_per_unit=float(config.w_wbv * config.cost_scale),
            table_loss=table_loss,
            table_shock=table_shock,
            table_exposure=exposure.reshape(mesh_l.shape),
            table_rms=np.asarray(metrics["rms_vertical"]).reshape(mesh_l.shape),
        )

    def exposure_per_h(self, loss: np.ndarray, shock: np.ndarray | float) -> np.ndarray:
        """Exposure of one working hour at losses ``loss`` with pending shock loss ``shock``."""
        if self._interp is None:
            from scipy.interpolate import RegularGridInterpolator

            self._interp = RegularGridInterpolator(
                (self.table_loss, self.table_shock), self.table_exposure, method="linear"
            )
        loss = np.asarray(loss, dtype=np.float64)
        s = np.broadcast_to(np.asarray(shock, dtype=np.float64), loss.shape)
        pts = np.stack(
            [
                np.clip(loss, self.table_loss[0], self.table_loss[-1]),
                np.clip(s, self.table_shock[0], self.table_shock[-1]),
            ],
            axis=-1,
        )
        return np.asarray(self._interp(pts.reshape(-1, 2))).reshape(loss.shape)

    def ageing_loss(
        self, virtual_age_h: float, start_h: np.ndarray, hours: np.ndarray
    ) -> np.ndarray:
        """Expected type I loss from ``start_h`` to ``start_h + hours`` of a cycle.

        :param virtual_age_h: the cycle's Kijima virtual age.
        :param start_h: hours since the cycle began.
        :param hours: working hours to add (broadcast against ``start_h``).
        """
        a = _mean(self.ageing.a)
        x0 = virtual_age_h + np.asarray(start_h, dtype=np.float64)
        x1 = x0 + np.asarray(hours, dtype=np.float64)
        return a * (_mean_power(x1, self.ageing.b) - _mean_power(x0, self.ageing.b))

    def shock_damage(self, age_h: np.ndarray) -> np.ndarray:
        """Expected damage of one shock ``age_h`` hours after it opened."""
        return _mean(self.ageing.c) * _mean_power(np.asarray(age_h, float), self.ageing.d)

    def shock_damage_after(self, shifts: np.ndarray, decision_hours: int) -> np.ndarray:
        """Expected damage of a shock ``shifts`` decisions old (0 where ``shifts`` < 0: none):
        its arrival hour within its first shift is uniform, so its age is h*k + u, u < h."""
        k = np.asarray(shifts)
        u = np.arange(decision_hours)
        d = self.shock_damage(decision_hours * np.maximum(k, 0)[..., None] + u).mean(axis=-1)
        return np.where(k >= 0, d, 0.0)

    def mean_restoration(self, action: Maintenance) -> float:
        """PI points an SM or a CM restores on average (the DP's CSM; CCM's mean)."""
        restoration = {Maintenance.SM: self.ageing.sm, Maintenance.CM: self.ageing.cm}[action]
        return _mean(restoration.amount)

    def price(self, action: Maintenance) -> float:
        """Money of one maintenance action, downtime included."""
        money, downtime_h = self.costs.price(action)
        return money + downtime_h * self.costs.downtime_cost_per_h

    def failure_cost(self, remaining_h: np.ndarray | float) -> np.ndarray:
        """Cost of a failure with ``remaining_h`` working hours left to the horizon."""
        c = self.costs
        return c.failure_cost + c.failure_cost_per_remaining_h * np.maximum(remaining_h, 0.0)

    def fingerprint(self) -> str:
        """A digest of everything the DP reads from this problem: equal digests, equal DPs."""
        content = (
            self.ageing.model_dump(),
            self.costs.model_dump(),
            self.pi_floor,
            self.horizon_h,
            self.exposure_cost_per_unit,
            *(
                # Fresh copies with numpy's own dtype object: pickle writes a dtype once and
                # then refers back to it only when it is the same object, so arrays made by a
                # compiled loop loaded from numba's cache (an equal dtype, another object)
                # would pickle to other bytes. The digest stays what it was with plain numpy.
                a.astype(a.dtype.str)  # a dtype made from its name is numpy's own object
                for a in (self.table_loss, self.table_shock, self.table_exposure, self.table_rms)
            ),
        )
        return hashlib.sha256(pickle.dumps(content, protocol=4)).hexdigest()

    @property
    def loss_max(self) -> float:
        """Loss at which PI reaches the failure floor (the top of the loss axis)."""
        return 1.0 - self.pi_floor


_FORBIDDEN = 1e15  # cost of an action the DP may not take in a state


def _interp_weights(grid: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower node index and weight of the upper node, for linear interpolation (clamped)."""
    x = np.clip(x, grid[0], grid[-1])
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2)
    w = (x - grid[i]) / (grid[i + 1] - grid[i])
    return i, w


# -- a finite-horizon DP with a post-decision stage -----------------------------------------------


@dataclass
class StageOperator:
    """One stage of a step as sparse rows: ``value(s) = cost[s] + sum_k weight[s,k] *
    next_value[index[s,k]]`` (an extra leading axis over actions for the decision stage)."""

    cost: np.ndarray
    weight: np.ndarray
    index: np.ndarray


def backward_induction(
    n_steps: int,
    decision: list[StageOperator],
    work: list[StageOperator],
    block_of_step: np.ndarray,
    work_cost_of_step: Any = None,
    post_out: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Finite-horizon backward induction with a decision stage then a work stage per step.

    ``V_N = 0``; ``W_t = work.cost + work.weight @ V_{t+1}``; ``Q_t[a] = decision.cost[a] +
    decision.weight[a] @ W_t``; ``V_t = min_a Q_t[a]``.

    :param n_steps: number of decision epochs.
    :param decision: per block, the decision stage (arrays with a leading action axis).
    :param work: per block, the work stage (from post-decision to next pre-decision states).
    :param block_of_step: which block's operators each step uses.
    :param work_cost_of_step: optional ``f(step, block) -> cost`` replacing ``work.cost``
        (time-dependent parts such as the failure cost per remaining hour).
    :param post_out: optional ``(n_steps, states)`` array filled with ``W_t`` (the
        post-decision values), from which ``Q_t`` of every action can be rebuilt later.
    :return: ``V_0`` over states and the policy (n_steps, states) as int8 action indices.
    """
    n_states = work[0].cost.shape[0]
    value = np.zeros(n_states)
    policy = np.empty((n_steps, n_states), dtype=np.int8)
    for t in range(n_steps - 1, -1, -1):
        b = int(block_of_step[t])
        wk = work[b]
        cost = wk.cost if work_cost_of_step is None else work_cost_of_step(t, b)
        post = cost + np.einsum("sk,sk->s", wk.weight, value[wk.index])
        if post_out is not None:
            post_out[t] = post
        dec = decision[b]
        q = dec.cost + np.einsum("ask,ask->as", dec.weight, post[dec.index])
        policy[t] = np.argmin(q, axis=0)
        value = q[policy[t], np.arange(n_states)]
    return value, policy


# -- the per-shift env ---------------------------------------------------------------------------


@dataclass
class ShiftSolution:
    """The solved ``hislo/StrutMaintenance-v0``: its grid, policy table and value."""

    problem: StrutProblem
    grid: OptimumGrid
    decision_hours: int
    loss_nodes: np.ndarray
    pending: list[tuple[int, int]]
    policy: np.ndarray
    """(steps, n_loss, n_tau, n_pending) action per node."""
    value_start: float
    """Expected total cost (money) from a new truck at age 0."""
    wall_s: float
    memory_mb: float
    n_states: int
    decision: StageOperator | None = None
    """The decision stage (time-independent), kept with :attr:`post_value`."""
    post_value: np.ndarray | None = None
    """(steps, states) float32 expected cost (money) after each decision to the horizon
    (``W_t``), kept only when solved with ``keep_action_costs`` (about 1 GB at the default
    grid)."""

    def action(self, state: AgeingState) -> int:
        """The DP's action at the true state of the (single) truck."""
        h = self.decision_hours
        ages = np.sort(state.shock_age_h[0].reshape(-1))[::-1]
        ages = ages[ages >= 0]
        oldest = int(ages[0]) // h if len(ages) else -1
        second = int(ages[1]) // h if len(ages) > 1 else -1
        return int(
            self.actions(
                np.array([int(state.age_h[0])]),
                np.array([_dp_loss(state)]),
                np.array([int(state.hours_since_sm[0])]),
                np.array([oldest]),
                np.array([second]),
            )[0]
        )

    def actions(
        self,
        age_h: np.ndarray,
        loss: np.ndarray,
        hours_since_sm_h: np.ndarray,
        oldest_shifts: np.ndarray,
        second_shifts: np.ndarray,
    ) -> np.ndarray:
        """The policy table at states given per truck: whole working hours of age and since SM,
        the loss ``L``, and the ages in shifts of the two oldest pending shocks (-1: none;
        capped at the grid's ``max_pending_shifts``)."""
        step, node = self._nodes(age_h, loss, hours_since_sm_h, oldest_shifts, second_shifts)
        return self.policy.reshape(len(self.policy), -1)[step, node]

    def action_costs(self, *state: np.ndarray) -> np.ndarray:
        """Expected cost to the horizon (money) of each action, ``(n, 4)`` in
        :class:`~hislo.sims.ageing.process.Maintenance` order, at the states given as to
        :meth:`actions` and the nodes it reads; the policy's action is their argmin (within
        the float32 rounding of :attr:`post_value`). An action the DP does not allow there
        (operating on a shock as old as the pending axis) is ``inf``.

        :raises ValueError: for a solution solved without ``keep_action_costs``.
        """
        if self.post_value is None or self.decision is None:
            raise ValueError(
                "this solution kept no action costs: solve it with keep_action_costs=True "
                "(solve(env, keep_action_costs=True))"
            )
        step, node = self._nodes(*state)
        dec = self.decision
        post = self.post_value[step[None, :, None], dec.index[:, node]].astype(np.float64)
        costs = dec.cost[:, node] + np.einsum("ank,ank->an", dec.weight[:, node], post)
        return np.where(dec.cost[:, node] >= _FORBIDDEN, np.inf, costs).T

    def _nodes(self, *state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The decision step and the flat state index of each truck's state (the arguments
        of :meth:`actions`)."""
        age_h, loss, hours_since_sm_h, oldest_shifts, second_shifts = state
        h = self.decision_hours
        n_steps, n_loss, n_tau, n_p = self.policy.shape
        step = np.minimum(np.asarray(age_h, dtype=np.int64) // h, n_steps - 1)
        # The node at or above the loss: on the safe side of the failure floor.
        i = np.minimum(np.searchsorted(self.loss_nodes, loss), n_loss - 1)
        tau = np.minimum(np.asarray(hours_since_sm_h, dtype=np.int64) // h, n_tau - 1)
        k_max = self.grid.max_pending_shifts
        oldest = np.minimum(oldest_shifts, k_max)
        second = np.minimum(second_shifts, k_max)
        return step, (i * n_tau + tau) * n_p + self._pending_lookup[oldest + 1, second + 1]

    @cached_property
    def _pending_lookup(self) -> np.ndarray:
        """Index in :attr:`pending` of each (oldest, second) pair of ages, offset by one."""
        k_max = self.grid.max_pending_shifts
        lookup = np.zeros((k_max + 2, k_max + 2), dtype=np.int64)
        for i, (k1, k2) in enumerate(self.pending):
            lookup[k1 + 1, k2 + 1] = i
        return lookup


def _dp_loss(state: AgeingState) -> float:
    """The DP's ``L``: type I loss plus shock loss left from earlier CMs (worst strut)."""
    residual = state.loss_shock - state.cycle_loss_shock
    return float((state.loss_ageing + residual).max())


def _pending_states(k_max: int) -> list[tuple[int, int]]:
    states = [(-1, -1)]
    for k1 in range(k_max + 1):
        states.append((k1, -1))
        states.extend((k1, k2) for k2 in range(k1 + 1))
    return states


def solve_shift(
    problem: StrutProblem,
    decision_hours: int,
    grid: OptimumGrid,
    keep_action_costs: bool = False,
) -> ShiftSolution:
    """Backward induction for ``hislo/StrutMaintenance-v0``.

    :param problem: the env's model (:meth:`StrutProblem.from_env`).
    :param decision_hours: working hours per step.
    :param grid: the resolution.
    :param keep_action_costs: keep what :meth:`ShiftSolution.action_costs` needs (the
        post-decision values of every step: ``steps x states`` float32, about 1 GB at the
        default grid).
    """
    t0 = time.perf_counter()
    h = int(decision_hours)
    H = problem.horizon_h
    n_steps = -(-H // h)
    L = np.linspace(0.0, problem.loss_max, grid.n_loss)
    n_tau = max(grid.max_hours_since_sm_h // h, 1) + 1
    tau_h = np.arange(n_tau) * h
    pend = _pending_states(grid.max_pending_shifts)
    n_p = len(pend)
    pidx = {p: i for i, p in enumerate(pend)}
    k_max = grid.max_pending_shifts
    nL = grid.n_loss
    shape = (nL, n_tau, n_p)
    n_states = nL * n_tau * n_p

    def flat(il: np.ndarray, it: np.ndarray, ip: np.ndarray) -> np.ndarray:
        return (il * n_tau + it) * n_p + ip

    def damage_k(k: np.ndarray) -> np.ndarray:
        return problem.shock_damage_after(k, h)

    k1 = np.array([p[0] for p in pend])
    k2 = np.array([p[1] for p in pend])
    dmg_now = damage_k(k1) + damage_k(k2)
    aged = [
        (min(a + 1, k_max) if a >= 0 else -1, min(b + 1, k_max) if b >= 0 else -1) for a, b in pend
    ]
    after_shock = []
    for a, b in pend:
        if a < 0:
            after_shock.append((0, -1))
        elif b < 0:
            after_shock.append((min(a + 1, k_max), 0))
        else:  # a third pending shock is not tracked
            after_shock.append((min(a + 1, k_max), min(b + 1, k_max)))
    # End-of-shift damage samples per pending state: the oldest shock over its arrival hour
    # and its (c, d) quadrature; the second shock at its mean.
    c_nodes, c_w = _quadrature(problem.ageing.c, 3)
    d_nodes, d_w_q = _quadrature(problem.ageing.d, 3)
    u_h = np.arange(h)
    spread_w = (c_w[:, None, None] * d_w_q[None, :, None] * np.full(h, 1.0 / h)).reshape(-1)
    dmg_spread = np.zeros((n_p, len(spread_w)))
    for i_p, (a, b) in enumerate(aged):
        if a >= 0:
            age = h * a + u_h
            dmg_spread[i_p] = (
                c_nodes[:, None, None] * (age[None, None, :] ** d_nodes[None, :, None])
            ).reshape(-1)
        if b >= 0:
            dmg_spread[i_p] += float(damage_k(np.array(b)))
    dmg_spread_w = spread_w[None, :]
    ip_aged = np.array([pidx[p] for p in aged])
    ip_shock = np.array([pidx[p] for p in after_shock])
    dmg_end = np.array([damage_k(np.array(a)) + damage_k(np.array(b)) for a, b in aged]).reshape(-1)

    il, it, ip = (
        x.reshape(-1)
        for x in np.meshgrid(np.arange(nL), np.arange(n_tau), np.arange(n_p), indexing="ij")
    )
    q = problem.ageing.virtual_age_factor
    p_shock = 1.0 - math.exp(-problem.ageing.shock_rate_per_h * h)
    csm = problem.mean_restoration(Maintenance.SM)
    ccm, ccm_w = _quadrature(problem.ageing.cm.amount, grid.n_ccm_nodes)
    e_cost = problem.exposure_cost_per_unit

    # Decision stage (does not depend on time): operate, SM, CM, rebuild.
    kmax_dec = 2 * len(ccm)
    d_w = np.zeros((4, n_states, kmax_dec))
    d_i = np.zeros((4, n_states, kmax_dec), dtype=np.int64)
    d_c = np.zeros((4, n_states))
    d_w[0, :, 0] = 1.0
    d_i[0, :, 0] = np.arange(n_states)
    i_sm, w_sm = _interp_weights(L, np.maximum(L[il] - csm, 0.0))
    d_i[1, :, 0], d_i[1, :, 1] = flat(i_sm, 0 * it, ip), flat(i_sm + 1, 0 * it, ip)
    d_w[1, :, 0], d_w[1, :, 1] = 1.0 - w_sm, w_sm
    d_c[1] = problem.price(Maintenance.SM)
    for j, (g, wq) in enumerate(zip(ccm, ccm_w, strict=True)):
        # CCM goes first to the pending damage, the rest to L; damage beyond it stays in L.
        i_cm, w_cm = _interp_weights(L, np.maximum(L[il] + dmg_now[ip] - g, 0.0))
        d_i[2, :, 2 * j] = flat(i_cm, 0 * it, 0 * ip)
        d_i[2, :, 2 * j + 1] = flat(i_cm + 1, 0 * it, 0 * ip)
        d_w[2, :, 2 * j], d_w[2, :, 2 * j + 1] = wq * (1.0 - w_cm), wq * w_cm
    d_c[2] = problem.price(Maintenance.CM)
    d_w[3, :, 0] = 1.0
    d_i[3, :, 0] = flat(np.zeros_like(il), 0 * it, 0 * ip)
    d_c[3] = problem.price(Maintenance.REBUILD)
    # A shock as old as the pending axis's cap must be repaired now: the DP may delay a CM by
    # at most `max_pending_shifts` shifts (its damage is not tracked beyond).
    at_cap = k1[ip] >= k_max
    d_c[0, at_cap] = d_c[1, at_cap] = _FORBIDDEN
    decision = StageOperator(d_c, d_w, d_i)

    # Work stage, per block of steps (the virtual age moves the loss path).
    block_steps = max(grid.block_h // h, 1)
    last_h = H - (n_steps - 1) * h
    starts = list(range(0, n_steps - 1, block_steps))
    block_of_step = np.zeros(n_steps, dtype=np.int64)
    works: list[StageOperator] = []
    fails: list[np.ndarray] = []

    def work_block(age_h: float, hours: int) -> tuple[StageOperator, np.ndarray]:
        v = q * np.maximum(age_h - tau_h[it], 0.0)
        j = np.arange(1, hours + 1)
        path = L[il][:, None] + problem.ageing_loss(0.0, (v + tau_h[it])[:, None], j[None, :])
        expo = problem.exposure_per_h(path, dmg_end[ip][:, None]).sum(axis=1)
        end = path[:, -1]
        # Failure is a probability: within its age bucket (arrival hour) and over the shock's
        # own c, d draws the oldest shock's damage spreads; a DP that tested the mean only
        # would walk the truck right up to the floor.
        p_fail = (((1.0 - end[:, None] - dmg_spread[ip]) < problem.pi_floor) * dmg_spread_w).sum(
            axis=1
        )
        i_n, w_n = _interp_weights(L, end)
        it_n = np.minimum(it + 1, n_tau - 1)
        idx = np.stack(
            [
                flat(i_n, it_n, ip_aged[ip]),
                flat(i_n + 1, it_n, ip_aged[ip]),
                flat(i_n, it_n, ip_shock[ip]),
                flat(i_n + 1, it_n, ip_shock[ip]),
            ],
            axis=1,
        )
        wts = np.stack(
            [
                (1 - p_shock) * (1 - w_n),
                (1 - p_shock) * w_n,
                p_shock * (1 - w_n),
                p_shock * w_n,
            ],
            axis=1,
        )
        wts *= (1.0 - p_fail)[:, None]  # a failure ends the episode
        return StageOperator(e_cost * expo, wts, idx), p_fail

    for b, s0 in enumerate(starts):
        block_of_step[s0 : s0 + block_steps] = b
        mid_h = (s0 + min(s0 + block_steps, n_steps - 1)) / 2 * h
        wk, fl = work_block(mid_h, h)
        works.append(wk)
        fails.append(fl)
    wk, fl = work_block((n_steps - 1) * h, last_h)
    works.append(wk)
    fails.append(fl)
    block_of_step[n_steps - 1] = len(works) - 1

    def work_cost(t: int, b: int) -> np.ndarray:
        end_h = min((t + 1) * h, H)
        return works[b].cost + fails[b] * problem.failure_cost(H - end_h)

    post = np.empty((n_steps, n_states), dtype=np.float32) if keep_action_costs else None
    value, policy = backward_induction(
        n_steps, [decision] * len(works), works, block_of_step, work_cost, post_out=post
    )
    start = flat(np.array(0), np.array(0), np.array(pidx[(-1, -1)]))
    mem = policy.nbytes + sum(w.weight.nbytes + w.index.nbytes for w in works)
    mem += d_w.nbytes + d_i.nbytes + (0 if post is None else post.nbytes)
    return ShiftSolution(
        problem=problem,
        grid=grid,
        decision_hours=h,
        loss_nodes=L,
        pending=pend,
        policy=policy.reshape(n_steps, *shape),
        value_start=float(value[start]),
        wall_s=time.perf_counter() - t0,
        memory_mb=max(mem / 2**20, _peak_rss_mb()),
        n_states=n_states,
        decision=decision if keep_action_costs else None,
        post_value=post,
    )


def _peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# -- the interval env ------------------------------------------------------------------------------


@dataclass
class IntervalSolution:
    """The solved ``hislo/StrutMaintenanceInterval-v0``."""

    problem: StrutProblem
    grid: OptimumGrid
    intervals_h: tuple[int, ...]
    cm_delay_h: int
    epoch_h: int
    loss_nodes: np.ndarray
    q_values: np.ndarray
    """(epochs, intervals, n_loss, 1 + cm_delay_h) expected cost of each interval choice;
    the last axis is the pending shock: 0 none, 1 + s a shock s hours old."""
    value_start: float
    wall_s: float
    memory_mb: float
    n_states: int
    """States per decision epoch."""

    def action(self, state: AgeingState) -> int:
        """The DP's interval index at the true state (a decision epoch of the env)."""
        s = int(state.oldest_pending_shock_h[0])
        js = 0 if s < 0 else 1 + min(s, self.cm_delay_h - 1)
        q = self.expected_costs(np.array([int(state.age_h[0])]), np.array([_dp_loss(state)]))
        return int(np.argmin(q[0, :, js]))

    def expected_costs(self, age_h: np.ndarray, loss: np.ndarray) -> np.ndarray:
        """Expected cost to the horizon of each interval choice, ``(n, intervals, 1 +
        cm_delay_h)``, at decisions of trucks aged ``age_h`` (working hours) with loss ``L``
        after the SM (linear between loss nodes); the last axis is the pending shock (0 none,
        1 + s a shock ``s`` hours old)."""
        e = np.minimum(np.asarray(age_h, dtype=np.int64) // self.epoch_h, len(self.q_values) - 1)
        i, w = _interp_weights(self.loss_nodes, np.asarray(loss, dtype=np.float64))
        w = w[:, None, None]
        return (1 - w) * self.q_values[e, :, i] + w * self.q_values[e, :, i + 1]


def solve_interval(
    problem: StrutProblem,
    intervals_h: tuple[int, ...],
    cm_delay_h: int,
    rebuild_pi: float,
    grid: OptimumGrid,
) -> IntervalSolution:
    """Backward induction over SM epochs for ``hislo/StrutMaintenanceInterval-v0``.

    Inside an interval the env's rules run hour by hour: a fresh ageing cycle (after the SM or
    a CM) meets its first shock at hour ``j`` with probability ``(1-p)^(j-1) p``; the shock is
    repaired ``cm_delay_h`` hours later (a new fresh cycle, so later shocks in the interval are
    counted too), or is still pending at the interval's end; rebuild below ``rebuild_pi`` at
    the end of each work chunk; SM at the end.

    :param problem: the env's model.
    :param intervals_h: the env's SM intervals (action order).
    :param cm_delay_h: hours from a shock to its CM.
    :param rebuild_pi: the rebuild rule's PI.
    :param grid: the resolution (``n_loss``, ``n_ccm_nodes``, ``block_h`` are used).
    """
    t0 = time.perf_counter()
    H = problem.horizon_h
    cm = int(cm_delay_h)
    if cm < 1 or min(intervals_h) <= cm:
        raise ValueError(
            f"the interval DP needs every interval longer than `cm_delay_h` ({cm} h) and "
            f"cm_delay_h >= 1; got intervals {intervals_h}"
        )
    g = math.gcd(*intervals_h)
    R = max(intervals_h)
    M = R + cm
    L = np.linspace(0.0, problem.loss_max, grid.n_loss)
    nL = len(L)
    n_s = 1 + cm  # none, then ages 0..cm-1
    epochs = np.arange(0, H, g)
    n_e = len(epochs)
    p = 1.0 - math.exp(-problem.ageing.shock_rate_per_h)
    csm = problem.mean_restoration(Maintenance.SM)
    ccm, ccm_w = _quadrature(problem.ageing.cm.amount, grid.n_ccm_nodes)
    e_cost = problem.exposure_cost_per_unit
    c_sm = problem.price(Maintenance.SM)
    c_cm = problem.price(Maintenance.CM)
    c_rb = problem.price(Maintenance.REBUILD)
    dmg = problem.shock_damage(np.arange(cm + 1))  # damage at age 0..cm hours
    d_cm = float(dmg[cm])
    shock_end = np.concatenate([[0.0], dmg[:cm]])  # per pending index: none, ages 0..cm-1
    q = problem.ageing.virtual_age_factor
    m_h = np.arange(M + 1)
    j_all = np.arange(1, R + 1)
    p_first = (1 - p) ** (j_all - 1) * p

    cache: dict[int, dict[str, np.ndarray]] = {}

    def block(t_h: float) -> dict[str, np.ndarray]:
        key = int(t_h // grid.block_h)
        if key not in cache:
            v = q * (key + 0.5) * grid.block_h
            path = L[:, None] + problem.ageing_loss(v, np.zeros((1, 1)), m_h[None, :])  # (nL, M+1)
            # cumulative exposure of m hours from a fresh cycle, per end-of-chunk shock loss
            per_h_cm = problem.exposure_per_h(path[:, 1:], d_cm)
            cum_cm = np.concatenate([np.zeros((nL, 1)), np.cumsum(per_h_cm, axis=1)], axis=1)
            per_h_s = problem.exposure_per_h(
                np.repeat(path[:, None, 1:], n_s, axis=1), shock_end[None, :, None]
            )
            cum_s = np.concatenate([np.zeros((nL, n_s, 1)), np.cumsum(per_h_s, axis=2)], axis=2)
            i_pre, w_pre = _interp_weights(L, path)
            cache.clear()
            cache[key] = {
                "path": path,
                "cum_cm": e_cost * cum_cm,
                "cum_s": e_cost * cum_s,
                "i_pre": i_pre,
                "w_pre": w_pre,
                "fail_cm": (1.0 - path - d_cm) < problem.pi_floor,
                "fail_s": (1.0 - path[:, None, :] - shock_end[None, :, None]) < problem.pi_floor,
            }
        return cache[key]

    # CM: L -> max(L + D(cm) - CCM, 0); then rebuild if PI < rebuild_pi.
    cm_targets = np.maximum(L[:, None] + d_cm - ccm[None, :], 0.0)  # (nL, Q)
    i_cmq, w_cmq = _interp_weights(L, cm_targets)
    rb_cmq = (1.0 - cm_targets) < rebuild_pi

    def end_values(v_te: np.ndarray | None, path_r: np.ndarray, at_horizon: bool) -> np.ndarray:
        """End of an interval at losses ``path_r`` (any shape) per pending index: rebuild rule,
        SM, then the next epoch's value. Returns (..., n_s)."""
        x = path_r[..., None]
        rb = (1.0 - x - shock_end) < rebuild_pi
        if at_horizon or v_te is None:
            return np.where(rb, c_rb, 0.0) * np.ones_like(x)
        i, w = _interp_weights(L, np.maximum(x - csm, 0.0) + 0 * shock_end)
        cont = (1 - w) * v_te[i, np.arange(n_s)] + w * v_te[i + 1, np.arange(n_s)]
        return np.where(rb, c_rb + c_sm + v_te[0, 0], c_sm + cont)

    def fresh_cycles(te: int, v_te: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """G[r] (cost to go from a fresh cycle r hours before the interval's end at ``te``)
        and Gq[r] (the same just before a CM), r = 0..R, on the loss nodes."""
        at_h = te >= H
        bl = block(te)
        path = bl["path"]
        r_max = min(R, te)
        G = np.zeros((R + 1, nL))
        Gq = np.zeros((R + 1, nL))
        ends = end_values(v_te, path[:, : r_max + 1].T, at_h)  # (r, nL, n_s)

        def post_cm(gr: np.ndarray) -> np.ndarray:
            cont = (1 - w_cmq) * gr[i_cmq] + w_cmq * gr[i_cmq + 1]
            return np.einsum("lq,q->l", np.where(rb_cmq, c_rb + gr[0], cont), ccm_w)

        G[0] = ends[0, :, 0]
        Gq[0] = post_cm(G[0])
        for r in range(1, r_max + 1):
            t_start = te - r
            total = np.zeros(nL)
            # (A) first shock at hour j, its CM at j + cm inside the interval
            n_a = r - cm
            if n_a >= 1:
                j = j_all[:n_a]
                m = j + cm
                fail = bl["fail_cm"][:, m]  # (nL, n_a)
                cont = (1 - bl["w_pre"][:, m]) * Gq[r - m, bl["i_pre"][:, m]] + bl["w_pre"][
                    :, m
                ] * Gq[r - m, bl["i_pre"][:, m] + 1]
                val = bl["cum_cm"][:, m] + np.where(
                    fail, problem.failure_cost(H - (t_start + m)), c_cm + cont
                )
                total += val @ p_first[:n_a]
            # (B) first shock at hour j, still pending at the end (age r - j < cm)
            j = j_all[max(n_a, 0) : r]
            s = r - j
            fail = bl["fail_s"][:, 1 + s, r]
            val = bl["cum_s"][:, 1 + s, r] + np.where(
                fail, problem.failure_cost(H - te), ends[r][:, 1 + s]
            )
            total += val @ p_first[j - 1]
            # (C) no shock
            fail0 = bl["fail_s"][:, 0, r]
            val0 = bl["cum_s"][:, 0, r] + np.where(
                fail0, problem.failure_cost(H - te), ends[r][:, 0]
            )
            total += (1 - p) ** r * val0
            G[r] = total
            Gq[r] = post_cm(total)
        return G, Gq

    n_i = len(intervals_h)
    qv = np.zeros((n_e, n_i, nL, n_s), dtype=np.float32)
    store: dict[int, tuple[np.ndarray, np.ndarray]] = {H: fresh_cycles(H, None)}
    values: dict[int, np.ndarray] = {}
    for e in range(n_e - 1, -1, -1):
        t = int(epochs[e])
        qe = np.zeros((n_i, nL, n_s))
        for a, iv in enumerate(intervals_h):
            te = min(t + iv, H)
            r = te - t
            G, Gq = store[te]
            qe[a, :, 0] = G[r]
            bl = block(te)
            for s0 in range(cm):
                m0 = cm - s0
                if m0 >= r:  # horizon cut: the shock is still pending at the end
                    pr = bl["path"][:, r]
                    ev = (
                        end_values(values.get(te), pr, te >= H)[:, 1 + s0 + r] if s0 + r < cm else 0
                    )
                    qe[a, :, 1 + s0] = bl["cum_s"][:, 1 + min(s0 + r, cm - 1), r] + ev
                    continue
                i_m, w_m = bl["i_pre"][:, m0], bl["w_pre"][:, m0]
                cont = (1 - w_m) * Gq[r - m0, i_m] + w_m * Gq[r - m0, i_m + 1]
                fail = bl["fail_cm"][:, m0]
                qe[a, :, 1 + s0] = bl["cum_cm"][:, m0] + np.where(
                    fail, problem.failure_cost(H - (t + m0)), c_cm + cont
                )
        qv[e] = qe
        values[t] = qe.min(axis=0)
        store[t] = fresh_cycles(t, values[t])
        for k in [k for k in store if k > t + R]:
            del store[k]
        for k in [k for k in values if k > t + R]:
            del values[k]
    mem = qv.nbytes + sum(a.nbytes + b.nbytes for a, b in store.values())
    return IntervalSolution(
        problem=problem,
        grid=grid,
        intervals_h=tuple(intervals_h),
        cm_delay_h=cm,
        epoch_h=g,
        loss_nodes=L,
        q_values=qv,
        value_start=float(values[0][0, 0]),
        wall_s=time.perf_counter() - t0,
        memory_mb=max(mem / 2**20, _peak_rss_mb()),
        n_states=nL * n_s,
    )


# -- solving an env, and the policy that reads its true state -------------------------------------


def is_interval(env: Any) -> bool:
    """Whether ``env`` is the SM-interval framing."""
    from hislo.envs.strut_maintenance import StrutMaintenanceIntervalEnv

    return isinstance(env.unwrapped, StrutMaintenanceIntervalEnv)


_SOLVED: OrderedDict[tuple[Any, ...], ShiftSolution | IntervalSolution] = OrderedDict()
_SOLVED_KEPT = 2
"""Solutions kept in memory (about 250 MB each per shift, 1.25 GB with action costs): a
training run solves its teacher's DP for the warm start and the comparison, an evaluation its
optimum's and its CE's."""


def solve(
    env: Any, grid: OptimumGrid | None = None, keep_action_costs: bool = False
) -> ShiftSolution | IntervalSolution:
    """Solve the env's MDP by backward induction (either framing).

    The last solutions are kept: an env whose model, framing and grid equal an earlier one's
    (its :meth:`StrutProblem.fingerprint`) gets that solution back instead of another
    0.5-1 minute solve. Solutions are read, never changed, by the policies built on them.

    :param env: a ``hislo/StrutMaintenance-v0`` or ``-Interval-v0`` env.
    :param grid: the resolution; default :class:`OptimumGrid` ().
    :param keep_action_costs: per shift, keep every action's expected cost
        (:meth:`ShiftSolution.action_costs`, about 1 GB more); the interval solution always
        has them (:meth:`IntervalSolution.expected_costs`).
    """
    grid = grid or OptimumGrid()
    problem = StrutProblem.from_env(env)
    config = env.unwrapped.config
    framing: tuple[Any, ...]
    run: Callable[[], ShiftSolution | IntervalSolution]
    if is_interval(env):
        framing = (
            "interval",
            tuple(config.sm_intervals_h),
            int(config.cm_delay_h),
            float(config.rebuild_pi),
        )
        run = partial(solve_interval, problem, *framing[1:], grid=grid)
    else:
        framing = ("shift", int(config.decision_hours))
        run = partial(
            solve_shift, problem, *framing[1:], grid=grid, keep_action_costs=keep_action_costs
        )
    key = (problem.fingerprint(), framing, grid)
    kept = _SOLVED.get(key)
    lacks_costs = isinstance(kept, ShiftSolution) and keep_action_costs and kept.post_value is None
    if kept is not None and not lacks_costs:
        _SOLVED.move_to_end(key)
        return kept
    solution = run()
    _SOLVED[key] = solution
    _SOLVED.move_to_end(key)  # a re-solve with action costs replaces the kept one in place
    while len(_SOLVED) > _SOLVED_KEPT:
        _SOLVED.popitem(last=False)
    return solution


def forget_action_costs() -> None:
    """Drop the action costs of the kept per-shift solutions (1 GB each at the default grid),
    keeping their policies: a training run needs them for its warm start only."""
    for key, solution in list(_SOLVED.items()):
        if isinstance(solution, ShiftSolution) and solution.post_value is not None:
            _SOLVED[key] = replace(solution, decision=None, post_value=None)


class OptimalPolicy:
    """The DP's action at the TRUE state of the env it acts in (not an observation policy).

    ``predict`` ignores the observation and reads ``env.unwrapped.sim.state``; it has the SB3
    signature so :func:`hislo.agents.evaluate.run_episode` drives it like any other policy,
    on the same paired episodes. Use it only in the env it was given.

    :param solution: the solved MDP (:func:`solve`).
    :param env: the env the policy acts in.
    :param name: label in reports.
    """

    needs_env = True
    """It reads its env's true state: evaluations run it in ``env``, episode by episode."""

    def __init__(
        self, solution: ShiftSolution | IntervalSolution, env: Any, name: str = "optimum"
    ) -> None:
        self.solution = solution
        self.env = env
        self.name = name

    def predict(
        self,
        observation: np.ndarray,
        state: object = None,
        episode_start: object = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, object]:
        """The DP's action at the env's true state (the observation is not used)."""
        sim_state = self.env.unwrapped.sim.state
        if sim_state is None:
            raise RuntimeError("reset the env before asking the optimal policy for an action")
        return np.array(self.solution.action(sim_state)), None


__all__ = [
    "IntervalSolution",
    "OptimalPolicy",
    "OptimumGrid",
    "ShiftSolution",
    "StrutProblem",
    "backward_induction",
    "forget_action_costs",
    "solve",
    "solve_interval",
    "solve_shift",
]
