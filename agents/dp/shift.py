"""The per-shift env's DP (``hislo/StrutMaintenance-v0``): one decision per shift.

State: ``L`` (PI points lost apart from pending shocks, linear interpolation on ``n_loss`` nodes
over ``[0, 1 - pi_floor]``); ``tau``, the hours since SM (or CM / rebuild), a multiple of the
shift capped at ``max_hours_since_sm_h`` (beyond it ageing continues at the cap's rate); the
ages in shifts of the oldest and the second-oldest unrepaired shock, each capped at
``max_pending_shifts`` (a third is ignored); and the decision epoch, to the horizon.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np

from hislo.agents.dp.problem import (
    FORBIDDEN,
    DPGrid,
    StrutProblem,
    dp_loss_per_truck,
    interp_weights,
    peak_rss_mb,
    quadrature,
    quantized,
)
from hislo.sims.ageing.pi import performance_index
from hislo.sims.ageing.process import AgeingProcess, AgeingState, Maintenance


@dataclass
class StageOperator:
    """One stage of a step as sparse rows: ``value(s) = cost[s] + sum_k weight[s,k] *
    next_value[index[s,k]]`` (an extra leading axis over actions for the decision stage)."""

    cost: np.ndarray
    weight: np.ndarray
    index: np.ndarray


SMRow = tuple[np.ndarray, np.ndarray]
"""The SM action's row of a decision stage: next-state indices and weights, ``(states, 2)``."""


def backward_induction(
    n_steps: int,
    decision: list[StageOperator],
    work: list[StageOperator],
    block_of_step: np.ndarray,
    work_cost_of_step: Any = None,
    post_out: np.ndarray | None = None,
    sm_row_of_step: Callable[[int], SMRow | None] | None = None,
    first_step: int = 0,
    rebuilt_post_of_step: Callable[[int], float | None] | None = None,
    fresh_out: tuple[int, np.ndarray] | None = None,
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
    :param sm_row_of_step: optional ``f(step)``: the SM action's row (action 1) at that step
        in place of the decision stage's, or None to keep it (an SM quality that changes with
        age).
    :param first_step: the first step solved (a life that starts later, :class:`RebuildLives`).
    :param rebuilt_post_of_step: optional ``f(step)``: the post-decision value of a truck
        rebuilt at that step where the rebuild starts another life (None: this one's new
        state).
    :param fresh_out: optional ``(state, out)``: ``out[t]`` is filled with ``W_t[state]``.
    :return: ``V_first`` over states and the policy (n_steps - first_step, states) as int8
        action indices.
    """
    n_states = work[0].cost.shape[0]
    value = np.zeros(n_states)
    policy = np.empty((n_steps - first_step, n_states), dtype=np.int8)
    for t in range(n_steps - 1, first_step - 1, -1):
        b = int(block_of_step[t])
        wk = work[b]
        cost = wk.cost if work_cost_of_step is None else work_cost_of_step(t, b)
        post = cost + np.einsum("sk,sk->s", wk.weight, value[wk.index])
        if post_out is not None:
            post_out[t] = post
        if fresh_out is not None:
            fresh_out[1][t] = post[fresh_out[0]]
        dec = decision[b]
        q = dec.cost + np.einsum("ask,ask->as", dec.weight, post[dec.index])
        sm_row = None if sm_row_of_step is None else sm_row_of_step(t)
        if sm_row is not None:
            index, weight = sm_row
            q[1] = dec.cost[1] + np.einsum("sk,sk->s", weight, post[index])
        rebuilt = None if rebuilt_post_of_step is None else rebuilt_post_of_step(t)
        if rebuilt is not None:
            q[Maintenance.REBUILD] = dec.cost[Maintenance.REBUILD] + rebuilt
        chosen = np.argmin(q, axis=0)
        policy[t - first_step] = chosen
        value = q[chosen, np.arange(n_states)]
    return value, policy


@dataclass
class RebuildLives:
    """A shock rate rising with the hours since the rebuild (approximation 9 of
    :mod:`.problem`): the DP is solved once per *life*, a truck rebuilt at step
    ``starts[i]`` (life 0: new struts at step 0), each life from the horizon back to
    ``first[i]``, half a life block before its start. A rebuild at step ``t`` starts life
    :meth:`life_of_step` ``(t)``, the one whose start is nearest: the hours since the rebuild
    the DP reads are off by at most half of the grid's ``rebuild_block_h`` (0 for a truck
    never rebuilt)."""

    life_steps: int
    """Steps between the lives' starts."""
    starts: np.ndarray
    first: np.ndarray
    n_states: int
    packed: list[np.ndarray]
    """Life ``i``'s policy, ``(n_steps - first[i], states)``, four actions to a byte
    (:func:`pack_actions`: the lives' tables are most of the solution's memory); life 0's is
    also the solution's :attr:`ShiftSolution.policy`."""

    def life_of_step(self, step: np.ndarray) -> np.ndarray:
        """The life a rebuild at decision step ``step`` starts."""
        life = (np.asarray(step, dtype=np.int64) + self.life_steps // 2) // self.life_steps
        return np.minimum(life, len(self.starts) - 1)

    def actions(self, life: int, step: np.ndarray, node: np.ndarray) -> np.ndarray:
        """Life ``life``'s actions at decision steps ``step`` and flat states ``node``."""
        byte = self.packed[life][step - self.first[life], node >> 2]
        return ((byte >> (2 * (node & 3))) & 3).astype(np.int8)

    def table(self, life: int) -> np.ndarray:
        """Life ``life``'s whole policy, ``(n_steps - first[life], states)`` int8."""
        packed = self.packed[life]
        bits = np.stack([(packed >> (2 * k)) & 3 for k in range(4)], axis=-1)
        return bits.reshape(len(packed), -1)[:, : self.n_states].astype(np.int8)


def pack_actions(policy: np.ndarray) -> np.ndarray:
    """``(steps, states)`` actions in 0..3 as ``(steps, ceil(states / 4))`` bytes, state ``s``
    in bits ``2 (s % 4)`` of byte ``s // 4``."""
    steps, n = policy.shape
    padded = np.zeros((steps, -(-n // 4) * 4), dtype=np.uint8)
    padded[:, :n] = policy
    return (
        padded[:, 0::4] | (padded[:, 1::4] << 2) | (padded[:, 2::4] << 4) | (padded[:, 3::4] << 6)
    )


def rebuild_life_starts(
    n_steps: int, decision_hours: int, grid: DPGrid
) -> tuple[int, np.ndarray, np.ndarray]:
    """The steps between lives (:class:`RebuildLives`, the grid's ``rebuild_block_h``), and the
    start and first solved step of each: every step's rebuild rounds to a life that has
    started by then."""
    life_steps = max(grid.rebuild_block_h // decision_hours, 1)
    n_lives = (n_steps - 1 + life_steps // 2) // life_steps + 1
    starts = np.arange(n_lives) * life_steps
    return life_steps, starts, np.maximum(starts - life_steps // 2, 0)


@dataclass
class ShiftSolution:
    """The solved ``hislo/StrutMaintenance-v0``: its grid, policy table and value."""

    problem: StrutProblem
    grid: DPGrid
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
    sm_factor_of_step: np.ndarray | None = None
    """Per step, the rounded factor on what an SM gives back (None: 1 at every step)."""
    work_operators_built: int = 0
    """Work-stage operators built (one per distinct step, or per block without effects)."""
    work_bases_built: int = 0
    """... and their costly parts (:class:`WorkBase`; as many without effects)."""
    sm_counts: np.ndarray | None = None
    """A drifting SM quality: the SMs since the rebuild by step the DP was solved with."""
    sm_count_change: float | None = None
    """... and the largest gap (SMs) between them and the counts its own policy gives."""
    lives: RebuildLives | None = None
    """A power-law shock rate: the policies of trucks rebuilt during the episode."""

    def action(self, state: AgeingState) -> int:
        """The DP's action at the true state of the (single) truck."""
        return int(self.actions(*self.true_state(state))[0])

    def true_state(self, state: AgeingState) -> tuple[np.ndarray, ...]:
        """What :meth:`actions` reads of every truck of a true state: age, ``L``, hours since
        SM, the ages in shifts of the two oldest pending shocks (-1: none), and the hours since
        the rebuild."""
        h, n = self.decision_hours, len(state.age_h)
        ages = -np.sort(-state.shock_age_h.reshape(n, -1), axis=1)  # oldest first, -1 empty
        oldest, second = (
            np.where(ages[:, k] >= 0, ages[:, k] // h, -1) if ages.shape[1] > k else np.full(n, -1)
            for k in (0, 1)
        )
        loss = dp_loss_per_truck(state, np.arange(n))
        return state.age_h, loss, state.hours_since_sm, oldest, second, state.hours_since_rebuild

    def actions(
        self,
        age_h: np.ndarray,
        loss: np.ndarray,
        hours_since_sm_h: np.ndarray,
        oldest_shifts: np.ndarray,
        second_shifts: np.ndarray,
        hours_since_rebuild_h: np.ndarray | None = None,
    ) -> np.ndarray:
        """The policy table at states given per truck: whole working hours of age and since SM,
        the loss ``L``, the ages in shifts of the two oldest pending shocks (-1: none; capped
        at the grid's ``max_pending_shifts``), and the hours since the rebuild (read only by a
        solution with :attr:`lives`, which needs them).

        :raises ValueError: for a solution with lives and no hours since the rebuild.
        """
        step, node = self._nodes(age_h, loss, hours_since_sm_h, oldest_shifts, second_shifts)
        chosen = self.policy.reshape(len(self.policy), -1)[step, node]
        if self.lives is None:
            return chosen
        if hours_since_rebuild_h is None:
            raise ValueError(
                "this DP was solved for a shock rate rising with the hours since the rebuild: "
                "give them (hours_since_rebuild_h, the last field of true_state)"
            )
        rebuilt_h = np.asarray(age_h, dtype=np.int64) - np.asarray(hours_since_rebuild_h)
        life = np.where(rebuilt_h > 0, self.lives.life_of_step(rebuilt_h // self.decision_hours), 0)
        for i in np.unique(life[life > 0]):
            trucks = life == i
            chosen[trucks] = self.lives.actions(int(i), step[trucks], node[trucks])
        return chosen

    def action_costs(self, *state: np.ndarray) -> np.ndarray:
        """Expected cost to the horizon (money) of each action, ``(n, 4)`` in
        :class:`~hislo.sims.ageing.process.Maintenance` order, at the states given as to
        :meth:`actions` and the nodes it reads; the policy's action is their argmin (within
        the float32 rounding of :attr:`post_value`). An action the DP does not allow there
        (operating on a shock as old as the pending axis) is ``inf``.

        :raises ValueError: for a solution solved without ``keep_action_costs``.
        """
        if self.lives is not None:
            raise ValueError(
                "a DP solved in lives (a shock rate rising with the hours since the rebuild) "
                "keeps no action costs"
            )
        if self.post_value is None or self.decision is None:
            raise ValueError(
                "this solution kept no action costs: solve it with keep_action_costs=True "
                "(solve(env, keep_action_costs=True))"
            )
        step, node = self._nodes(*state)
        dec = self.decision
        post = self.post_value[step[None, :, None], dec.index[:, node]].astype(np.float64)
        costs = dec.cost[:, node] + np.einsum("ank,ank->an", dec.weight[:, node], post)
        if self.sm_factor_of_step is not None:  # the SM row of each truck's step
            _, _, n_tau, n_p = self.policy.shape
            restored = self.problem.mean_restoration(Maintenance.SM)
            index, weight = sm_row(
                self.loss_nodes,
                node // (n_tau * n_p),
                node % n_p,
                n_tau,
                n_p,
                restored * self.sm_factor_of_step[step],
            )
            sm_post = self.post_value[step[:, None], index].astype(np.float64)
            costs[1] = dec.cost[1, node] + (weight * sm_post).sum(axis=1)
        return np.where(dec.cost[:, node] >= FORBIDDEN, np.inf, costs).T

    def _nodes(self, *state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The decision step and the flat state index of each truck's state (the arguments
        of :meth:`actions`)."""
        age_h, loss, hours_since_sm_h, oldest_shifts, second_shifts = state[:5]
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


def pending_states(k_max: int) -> list[tuple[int, int]]:
    """The pending-shock axis: (oldest, second-oldest) ages in shifts, -1 for none."""
    states = [(-1, -1)]
    for k1 in range(k_max + 1):
        states.append((k1, -1))
        states.extend((k1, k2) for k2 in range(k1 + 1))
    return states


class ShiftStates:
    """The per-shift DP's state space: loss nodes x hours since SM x pending shocks, flat.

    :param problem: the env's model.
    :param decision_hours: working hours per step.
    :param grid: the resolution.
    """

    def __init__(self, problem: StrutProblem, decision_hours: int, grid: DPGrid) -> None:
        self.h = h = int(decision_hours)
        self.n_steps = -(-problem.horizon_h // h)
        self.L = np.linspace(0.0, problem.loss_max, grid.n_loss)
        self.n_tau = max(grid.max_hours_since_sm_h // h, 1) + 1
        self.tau_h = np.arange(self.n_tau) * h
        self.pend = pending_states(grid.max_pending_shifts)
        self.n_p = len(self.pend)
        self.pidx = {p: i for i, p in enumerate(self.pend)}
        self.k_max = grid.max_pending_shifts
        self.nL = grid.n_loss
        self.shape = (self.nL, self.n_tau, self.n_p)
        self.n_states = self.nL * self.n_tau * self.n_p
        self.il, self.it, self.ip = (
            x.reshape(-1)
            for x in np.meshgrid(
                np.arange(self.nL), np.arange(self.n_tau), np.arange(self.n_p), indexing="ij"
            )
        )
        self.k1 = np.array([p[0] for p in self.pend])
        self.k2 = np.array([p[1] for p in self.pend])

    def flat(self, il: np.ndarray, it: np.ndarray, ip: np.ndarray) -> np.ndarray:
        """The flat index of (loss node, hours-since-SM node, pending state)."""
        return (il * self.n_tau + it) * self.n_p + ip


@dataclass
class ShockTransitions:
    """How the pending shocks move over one shift, per pending state."""

    dmg_now: np.ndarray
    """Expected damage of the pending shocks at the decision."""
    ip_aged: np.ndarray
    """The pending state a shift later without a new shock ..."""
    ip_shock: np.ndarray
    """... and with one (a third pending shock is not tracked)."""
    dmg_end: np.ndarray
    """Expected damage at the shift's end (the exposure reads it)."""
    dmg_spread: np.ndarray
    """End-of-shift damage samples: the oldest shock over its arrival hour and its (c, d)
    quadrature, the second at its mean; ``(pending states, samples)`` ..."""
    dmg_spread_w: np.ndarray
    """... and their weights, ``(1, samples)``."""


def shock_transitions(problem: StrutProblem, states: ShiftStates) -> ShockTransitions:
    """The pending shocks' damage and transitions of :class:`ShiftStates`."""
    h, k_max, pend, pidx = states.h, states.k_max, states.pend, states.pidx

    def damage_k(k: np.ndarray) -> np.ndarray:
        return problem.shock_damage_after(k, h)

    dmg_now = damage_k(states.k1) + damage_k(states.k2)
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
    c_nodes, c_w = quadrature(problem.ageing.c, 3)
    d_nodes, d_w_q = quadrature(problem.ageing.d, 3)
    u_h = np.arange(h)
    spread_w = (c_w[:, None, None] * d_w_q[None, :, None] * np.full(h, 1.0 / h)).reshape(-1)
    dmg_spread = np.zeros((states.n_p, len(spread_w)))
    for i_p, (a, b) in enumerate(aged):
        if a >= 0:
            age = h * a + u_h
            dmg_spread[i_p] = (
                c_nodes[:, None, None] * (age[None, None, :] ** d_nodes[None, :, None])
            ).reshape(-1)
        if b >= 0:
            dmg_spread[i_p] += float(damage_k(np.array(b)))
    return ShockTransitions(
        dmg_now=dmg_now,
        ip_aged=np.array([pidx[p] for p in aged]),
        ip_shock=np.array([pidx[p] for p in after_shock]),
        dmg_end=np.array([damage_k(np.array(a)) + damage_k(np.array(b)) for a, b in aged]).reshape(
            -1
        ),
        dmg_spread=dmg_spread,
        dmg_spread_w=spread_w[None, :],
    )


def decision_stage(
    problem: StrutProblem, states: ShiftStates, shocks: ShockTransitions, n_ccm_nodes: int
) -> StageOperator:
    """The decision stage (it does not depend on time): operate, SM, CM, rebuild."""
    L, il, it, ip, flat = states.L, states.il, states.it, states.ip, states.flat
    n_states = states.n_states
    csm = problem.mean_restoration(Maintenance.SM)
    ccm, ccm_w = quadrature(problem.ageing.cm.amount, n_ccm_nodes)
    kmax_dec = 2 * len(ccm)
    d_w = np.zeros((4, n_states, kmax_dec))
    d_i = np.zeros((4, n_states, kmax_dec), dtype=np.int64)
    d_c = np.zeros((4, n_states))
    d_w[0, :, 0] = 1.0
    d_i[0, :, 0] = np.arange(n_states)
    i_sm, w_sm = interp_weights(L, np.maximum(L[il] - csm, 0.0))
    d_i[1, :, 0], d_i[1, :, 1] = flat(i_sm, 0 * it, ip), flat(i_sm + 1, 0 * it, ip)
    d_w[1, :, 0], d_w[1, :, 1] = 1.0 - w_sm, w_sm
    d_c[1] = problem.price(Maintenance.SM)
    for j, (g, wq) in enumerate(zip(ccm, ccm_w, strict=True)):
        # CCM goes first to the pending damage, the rest to L; damage beyond it stays in L.
        i_cm, w_cm = interp_weights(L, np.maximum(L[il] + shocks.dmg_now[ip] - g, 0.0))
        d_i[2, :, 2 * j] = flat(i_cm, 0 * it, 0 * ip)
        d_i[2, :, 2 * j + 1] = flat(i_cm + 1, 0 * it, 0 * ip)
        d_w[2, :, 2 * j], d_w[2, :, 2 * j + 1] = wq * (1.0 - w_cm), wq * w_cm
    d_c[2] = problem.price(Maintenance.CM)
    d_w[3, :, 0] = 1.0
    d_i[3, :, 0] = flat(np.zeros_like(il), 0 * it, 0 * ip)
    d_c[3] = problem.price(Maintenance.REBUILD)
    # A shock as old as the pending axis's cap must be repaired now: the DP may delay a CM by
    # at most `max_pending_shifts` shifts (its damage is not tracked beyond).
    at_cap = states.k1[ip] >= states.k_max
    d_c[0, at_cap] = d_c[1, at_cap] = FORBIDDEN
    return StageOperator(d_c, d_w, d_i)


@dataclass
class WorkBase:
    """A work stage apart from its shock probability (which enters only the weights: a
    power law's steps alike but for it share this, :class:`EffectWorkStages`)."""

    cost: np.ndarray
    """Exposure cost (money) over the step, per state."""
    p_fail: np.ndarray
    index: np.ndarray
    """Next states ``(states, 4)``: lower and upper loss node, without and with a shock."""
    w_next: np.ndarray
    """Weight of the upper loss node."""

    def with_shock(self, p_shock: float) -> StageOperator:
        """The work stage with shock probability ``p_shock`` over the step."""
        w_n = self.w_next
        wts = np.stack(
            [
                (1 - p_shock) * (1 - w_n),
                (1 - p_shock) * w_n,
                p_shock * (1 - w_n),
                p_shock * w_n,
            ],
            axis=1,
        )
        wts *= (1.0 - self.p_fail)[:, None]  # a failure ends the episode
        return StageOperator(self.cost, wts, self.index)


def work_base(
    problem: StrutProblem,
    states: ShiftStates,
    shocks: ShockTransitions,
    age_h: float,
    hours: int,
    rate_factor: float = 1.0,
) -> WorkBase:
    """:func:`work_stage` but for its shock probability."""
    L, il, it, ip, flat = states.L, states.il, states.it, states.ip, states.flat
    q = problem.ageing.virtual_age_factor
    v = q * np.maximum(age_h - states.tau_h[it], 0.0)
    j = np.arange(1, hours + 1)
    ageing = problem.ageing_loss(0.0, (v + states.tau_h[it])[:, None], j[None, :])
    path = L[il][:, None] + (ageing if rate_factor == 1.0 else rate_factor * ageing)
    expo = problem.exposure_per_h(path, shocks.dmg_end[ip][:, None]).sum(axis=1)
    end = path[:, -1]
    # Failure is a probability: within its age bucket (arrival hour) and over the shock's own c,
    # d draws the oldest shock's damage spreads; a DP that tested the mean only would walk the
    # truck right up to the floor.
    below = performance_index(end[:, None], shocks.dmg_spread[ip]) < problem.pi_floor
    p_fail = (below * shocks.dmg_spread_w).sum(axis=1)
    i_n, w_n = interp_weights(L, end)
    it_n = np.minimum(it + 1, states.n_tau - 1)
    idx = np.stack(
        [
            flat(i_n, it_n, shocks.ip_aged[ip]),
            flat(i_n + 1, it_n, shocks.ip_aged[ip]),
            flat(i_n, it_n, shocks.ip_shock[ip]),
            flat(i_n + 1, it_n, shocks.ip_shock[ip]),
        ],
        axis=1,
    )
    return WorkBase(problem.exposure_cost_per_unit * expo, p_fail, idx, w_n)


def work_stage(
    problem: StrutProblem,
    states: ShiftStates,
    shocks: ShockTransitions,
    age_h: float,
    hours: int,
    shock_hours: int | None = None,
    rate_factor: float = 1.0,
    p_shock: float | None = None,
) -> tuple[StageOperator, np.ndarray]:
    """The work stage of ``hours`` working hours at truck age ``age_h`` (from post-decision to
    next pre-decision states), and each state's failure probability.

    :param shock_hours: the hours over which a shock may arrive (default: a whole shift, as the
        per-shift DP takes its shorter last step).
    :param rate_factor: a factor on the type I ageing rate over the step (a season's).
    :param p_shock: the probability of a shock in the step (default: the homogeneous rate's
        over ``shock_hours``).
    """
    exposed_h = states.h if shock_hours is None else shock_hours
    if p_shock is None:
        p_shock = 1.0 - math.exp(-problem.ageing.shock_rate_per_h * exposed_h)
    base = work_base(problem, states, shocks, age_h, hours, rate_factor)
    return base.with_shock(p_shock), base.p_fail


def sm_row(
    loss_nodes: np.ndarray, il: np.ndarray, ip: np.ndarray, n_tau: int, n_p: int, restored: float
) -> SMRow:
    """Where an SM restoring ``restored`` PI takes the states at loss nodes ``il`` with pending
    states ``ip`` (hours since SM 0, the shocks kept): indices and weights, ``(states, 2)``."""
    i_sm, w_sm = interp_weights(loss_nodes, np.maximum(loss_nodes[il] - restored, 0.0))
    index = np.stack([i_sm * n_tau * n_p + ip, (i_sm + 1) * n_tau * n_p + ip], axis=1)
    return index, np.stack([1.0 - w_sm, w_sm], axis=1)


class EffectWorkStages:
    """The work stages of a process with effects (approximation 8 of :mod:`.problem`), built
    when backward induction first asks for them and kept, the most recent
    :data:`KEPT_STAGES`, as a list-like of operators by key.

    Each step's key is its virtual-age block (when the virtual age moves), its hours, and its
    rounded ageing-rate factor and shock probability; steps with one key share one operator,
    across the lives of :class:`RebuildLives` too (:meth:`steps`).
    """

    KEPT_STAGES = 96
    """Operators kept at once (about 4 MB each at the default grid): a season's factor levels
    fit, so a season is built once, not once a year."""

    def __init__(
        self, problem: StrutProblem, states: ShiftStates, shocks: ShockTransitions, block_h: int
    ) -> None:
        self._problem, self._h, self._n_steps = problem, states.h, states.n_steps
        self._block_steps = max(block_h // states.h, 1)
        self._key_index: dict[tuple[float, int, float, float], int] = {}
        self.keys: list[tuple[float, int, float, float]] = []
        self.block_of_step = self.steps(0.0)
        """The operator of each step of a truck never rebuilt."""
        self._args = (problem, states, shocks)
        self._kept: OrderedDict[int, tuple[StageOperator, np.ndarray]] = OrderedDict()
        self._bases: OrderedDict[tuple[float, int, float], WorkBase] = OrderedDict()
        self.built = 0
        """Operators built so far (a key asked for again after it was dropped counts again)."""
        self.bases_built = 0
        """... and the costly part of them (:class:`WorkBase`): steps alike but for their
        shock probability share one."""

    def steps(self, rebuilt_at_h: float) -> np.ndarray:
        """The operator of each step of a truck rebuilt at working hour ``rebuilt_at_h`` (a
        power-law shock rate reads the hours since then; 0 before it), adding new keys."""
        problem, h, n_steps, block_steps = self._problem, self._h, self._n_steps, self._block_steps
        last_h = problem.horizon_h - (n_steps - 1) * h
        moving = problem.ageing.virtual_age_factor > 0
        power_law = problem.ageing.shock_rate_age_exponent != 1.0
        index = np.zeros(n_steps, dtype=np.int64)
        for t in range(n_steps):
            hours = h if t < n_steps - 1 else last_h
            s0 = (t // block_steps) * block_steps
            if not moving:
                v_age_h = 0.0
            elif t < n_steps - 1:  # the block's middle, as without effects
                v_age_h = (s0 + min(s0 + block_steps, n_steps - 1)) / 2 * h
            else:
                v_age_h = float((n_steps - 1) * h)
            rate = quantized(problem.ageing_rate_factor(t * h + hours / 2))
            # A whole shift's, as work_stage takes it.
            p = problem.shock_probability(max(t * h - rebuilt_at_h, 0.0), h)
            key = (v_age_h, hours, rate, quantized(p) if power_law else p)
            if key not in self._key_index:
                self._key_index[key] = len(self.keys)
                self.keys.append(key)
            index[t] = self._key_index[key]
        return index

    def __len__(self) -> int:
        return len(self.keys)

    def stage(self, k: int) -> tuple[StageOperator, np.ndarray]:
        """Operator ``k`` and its failure probabilities."""
        if k in self._kept:
            self._kept.move_to_end(k)
            return self._kept[k]
        v_age_h, hours, rate, p = self.keys[k]
        base_key = (v_age_h, hours, rate)
        if base_key in self._bases:
            self._bases.move_to_end(base_key)
            base = self._bases[base_key]
        else:
            base = work_base(*self._args, v_age_h, hours, rate_factor=rate)
            self._bases[base_key] = base
            self.bases_built += 1
            while len(self._bases) > self.KEPT_STAGES:
                self._bases.popitem(last=False)
        built = base.with_shock(p), base.p_fail
        self.built += 1
        self._kept[k] = built
        while len(self._kept) > self.KEPT_STAGES:
            self._kept.popitem(last=False)
        return built

    def __getitem__(self, k: int) -> StageOperator:
        return self.stage(k)[0]

    def fail(self, k: int) -> np.ndarray:
        return self.stage(k)[1]


def work_stages(
    problem: StrutProblem, states: ShiftStates, shocks: ShockTransitions, block_h: int
) -> tuple[list[StageOperator], list[np.ndarray], np.ndarray]:
    """The work stages per block of steps (the virtual age, held over a block, moves the loss
    path; the last, shorter step its own), their failure probabilities, and each step's block."""
    h, n_steps = states.h, states.n_steps
    block_steps = max(block_h // h, 1)
    last_h = problem.horizon_h - (n_steps - 1) * h
    block_of_step = np.zeros(n_steps, dtype=np.int64)
    works: list[StageOperator] = []
    fails: list[np.ndarray] = []
    for b, s0 in enumerate(range(0, n_steps - 1, block_steps)):
        block_of_step[s0 : s0 + block_steps] = b
        mid_h = (s0 + min(s0 + block_steps, n_steps - 1)) / 2 * h
        wk, fl = work_stage(problem, states, shocks, mid_h, h)
        works.append(wk)
        fails.append(fl)
    wk, fl = work_stage(problem, states, shocks, (n_steps - 1) * h, last_h)
    works.append(wk)
    fails.append(fl)
    block_of_step[n_steps - 1] = len(works) - 1
    return works, fails, block_of_step


def _sm_rows(
    problem: StrutProblem, states: ShiftStates, sm_counts: np.ndarray | None
) -> tuple[np.ndarray | None, Callable[[int], SMRow | None] | None]:
    """Each step's rounded SM quality factor and the SM rows they give (one per factor,
    built once), or (None, None) where the quality never changes.

    :param sm_counts: per step, the SMs since the rebuild (None: the age over 40 h)."""
    h = states.h
    counts = [None if sm_counts is None else float(sm_counts[t]) for t in range(states.n_steps)]
    factors = np.array(
        [quantized(problem.sm_quality_factor(t * h, k)) for t, k in enumerate(counts)]
    )
    if (factors == 1.0).all():
        return None, None
    csm = problem.mean_restoration(Maintenance.SM)
    rows: dict[float, SMRow] = {}

    def row(t: int) -> SMRow:
        f = float(factors[t])
        if f not in rows:
            rows[f] = sm_row(states.L, states.il, states.ip, states.n_tau, states.n_p, csm * f)
        return rows[f]

    return factors, row


SM_COUNT_ROUNDS = 2
"""Times a DP with a drifting SM quality is solved again with the SM counts by step that its
own policy gives (:func:`sm_counts_by_step`)."""
SM_COUNT_TRUCKS = 32
SM_COUNT_SEED = 424_242
"""Trucks and seed of the runs that count a policy's SMs (apart from every episode set)."""


def sm_counts_by_step(
    solution: ShiftSolution, n_trucks: int = SM_COUNT_TRUCKS, seed: int = SM_COUNT_SEED
) -> np.ndarray:
    """Mean SMs since the rebuild at each decision step when the DP's policy runs the ageing
    process from new struts (true state, as the DP policy reads it; a failed truck runs on)."""
    problem, h = solution.problem, solution.decision_hours
    n_steps = solution.policy.shape[0]
    process = AgeingProcess(
        problem.ageing, [np.random.default_rng([seed, i]) for i in range(n_trucks)]
    )
    state = process.new_state(n_trucks)
    counts = np.empty(n_steps)
    for t in range(n_steps):
        counts[t] = state.n_sm_since_rebuild.mean()
        actions = solution.actions(*solution.true_state(state))
        process.apply(state, actions.astype(np.int64))
        process.advance(state, min(h, problem.horizon_h - t * h))
    return counts


def solve_shift(
    problem: StrutProblem,
    decision_hours: int,
    grid: DPGrid,
    keep_action_costs: bool = False,
) -> ShiftSolution:
    """Backward induction for ``hislo/StrutMaintenance-v0``.

    With a drifting SM quality the DP is solved :data:`SM_COUNT_ROUNDS` more times, each with
    the SM counts by step that the previous policy gave (approximation 8 of :mod:`.problem`);
    the solution says how far its own policy's counts are from the ones it was solved with.

    :param problem: the env's model (:meth:`StrutProblem.from_env`).
    :param decision_hours: working hours per step.
    :param grid: the resolution.
    :param keep_action_costs: keep what :meth:`ShiftSolution.action_costs` needs (the
        post-decision values of every step: ``steps x states`` float32, about 1 GB at the
        default grid).
    """
    t0 = time.perf_counter()
    if problem.ageing.sm_quality_drift_per_sm == 0.0:
        return _solve_shift_once(problem, decision_hours, grid, keep_action_costs, None)
    counts = None
    for _ in range(SM_COUNT_ROUNDS):
        solution = _solve_shift_once(problem, decision_hours, grid, False, counts)
        counts = sm_counts_by_step(solution)
    solution = _solve_shift_once(problem, decision_hours, grid, keep_action_costs, counts)
    assert counts is not None
    change = float(np.abs(sm_counts_by_step(solution) - counts).max())
    return replace(
        solution, sm_counts=counts, sm_count_change=change, wall_s=time.perf_counter() - t0
    )


def _solve_shift_once(
    problem: StrutProblem,
    decision_hours: int,
    grid: DPGrid,
    keep_action_costs: bool,
    sm_counts: np.ndarray | None,
) -> ShiftSolution:
    """One backward induction of :func:`solve_shift` (``sm_counts``: the SMs since the
    rebuild by step that a drifting quality reads; None: the age over 40 h)."""
    t0 = time.perf_counter()
    states = ShiftStates(problem, decision_hours, grid)
    h, H, n_steps = states.h, problem.horizon_h, states.n_steps
    shocks = shock_transitions(problem, states)
    decision = decision_stage(problem, states, shocks, grid.n_ccm_nodes)
    works: list[StageOperator] | EffectWorkStages
    fail_of: Callable[[int], np.ndarray]
    sm_factors, sm_row_of_step = None, None
    if problem.ageing.effects:
        works = EffectWorkStages(problem, states, shocks, grid.block_h)
        fail_of, block_of_step = works.fail, works.block_of_step
        sm_factors, sm_row_of_step = _sm_rows(problem, states, sm_counts)
    else:
        works, fails, block_of_step = work_stages(problem, states, shocks, grid.block_h)
        fail_of = fails.__getitem__

    def work_cost(t: int, b: int) -> np.ndarray:
        end_h = min((t + 1) * h, H)
        return works[b].cost + fail_of(b) * problem.failure_cost(H - end_h)

    post = np.empty((n_steps, states.n_states), dtype=np.float32) if keep_action_costs else None
    fresh = int(states.flat(np.array(0), np.array(0), np.array(states.pidx[(-1, -1)])))
    lives = None
    if isinstance(works, EffectWorkStages) and problem.ageing.shock_rate_age_exponent != 1.0:
        if keep_action_costs:
            raise ValueError(
                "a DP for a shock rate rising with the hours since the rebuild is solved in "
                "lives and keeps no action costs: solve it with keep_action_costs=False"
            )
        life_steps, starts, firsts = rebuild_life_starts(n_steps, h, grid)
        lives = RebuildLives(life_steps, starts, firsts, states.n_states, [])
        life_blocks = [works.steps(float(start * h)) for start in starts]
    else:
        starts, firsts, life_blocks = np.zeros(1, np.int64), np.zeros(1, np.int64), [block_of_step]
    # Later lives first: a rebuild in an earlier life continues in a later one's new state.
    fresh_post = np.zeros((len(starts), n_steps))
    policies: list[np.ndarray] = [np.empty(0, np.int8)] * len(starts)
    life_of = None if lives is None else lives.life_of_step(np.arange(n_steps))
    for i in range(len(starts) - 1, -1, -1):

        def rebuilt_post(t: int, i: int = i) -> float | None:
            assert life_of is not None
            life = int(life_of[t])
            return None if life == i else float(fresh_post[life, t])

        value, life_policy = backward_induction(
            n_steps,
            [decision] * len(works),
            works,  # type: ignore[arg-type]  # a list, or the lazy stages of a list's interface
            life_blocks[i],
            work_cost,
            post_out=post,
            sm_row_of_step=sm_row_of_step,
            first_step=int(firsts[i]),
            rebuilt_post_of_step=None if lives is None else rebuilt_post,
            fresh_out=(fresh, fresh_post[i]),
        )
        policies[i] = life_policy if i == 0 else pack_actions(life_policy)
    policy = policies[0]
    if lives is not None:
        lives.packed.extend([pack_actions(policy), *policies[1:]])
    held = [w for w, _ in works._kept.values()] if isinstance(works, EffectWorkStages) else works
    mem = policy.nbytes + sum(w.weight.nbytes + w.index.nbytes for w in held)
    mem += decision.weight.nbytes + decision.index.nbytes + (0 if post is None else post.nbytes)
    mem += sum(p.nbytes for p in policies[1:])
    return ShiftSolution(
        problem=problem,
        grid=grid,
        decision_hours=h,
        loss_nodes=states.L,
        pending=states.pend,
        policy=policy.reshape(n_steps, *states.shape),
        value_start=float(value[fresh]),
        wall_s=time.perf_counter() - t0,
        memory_mb=max(mem / 2**20, peak_rss_mb()),
        n_states=states.n_states,
        decision=decision if keep_action_costs else None,
        post_value=post,
        sm_factor_of_step=sm_factors,
        work_operators_built=works.built if isinstance(works, EffectWorkStages) else len(works),
        work_bases_built=works.bases_built if isinstance(works, EffectWorkStages) else len(works),
        lives=lives,
    )
