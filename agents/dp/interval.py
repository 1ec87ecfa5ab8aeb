"""The interval env's DP (``hislo/StrutMaintenanceInterval-v0``): one decision per SM.

State: ``L``, the age in hours of a shock still pending at the SM (younger than ``cm_delay_h``,
or none), and the epoch; hours since SM are 0 at every decision. Within an interval the env's
rules (CM ``cm_delay_h`` after a shock, rebuild below ``rebuild_pi`` at the end of each work
chunk, SM at the end) are followed hour by hour, with the first shock of each fresh ageing cycle
at every possible hour.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from hislo.agents.dp.problem import (
    DPGrid,
    StrutProblem,
    dp_loss,
    interp_weights,
    peak_rss_mb,
    quadrature,
)
from hislo.sims.ageing.pi import performance_index
from hislo.sims.ageing.process import AgeingState, Maintenance


@dataclass
class IntervalSolution:
    """The solved ``hislo/StrutMaintenanceInterval-v0``."""

    problem: StrutProblem
    grid: DPGrid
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
        q = self.expected_costs(np.array([int(state.age_h[0])]), np.array([dp_loss(state)]))
        return int(np.argmin(q[0, :, js]))

    def expected_costs(self, age_h: np.ndarray, loss: np.ndarray) -> np.ndarray:
        """Expected cost to the horizon of each interval choice, ``(n, intervals, 1 +
        cm_delay_h)``, at decisions of trucks aged ``age_h`` (working hours) with loss ``L``
        after the SM (linear between loss nodes); the last axis is the pending shock (0 none,
        1 + s a shock ``s`` hours old)."""
        e = np.minimum(np.asarray(age_h, dtype=np.int64) // self.epoch_h, len(self.q_values) - 1)
        i, w = interp_weights(self.loss_nodes, np.asarray(loss, dtype=np.float64))
        w = w[:, None, None]
        return (1 - w) * self.q_values[e, :, i] + w * self.q_values[e, :, i + 1]


class IntervalModel:
    """What the interval DP reads at every epoch: the loss nodes, the hourly shock law, the
    prices, and per block of ``block_h`` hours the expected ageing paths from a fresh cycle
    (their exposures and failures), all on the loss nodes.

    :param problem: the env's model.
    :param intervals_h: the env's SM intervals (action order).
    :param cm_delay_h: hours from a shock to its CM (>= 1, below every interval).
    :param rebuild_pi: the rebuild rule's PI.
    :param grid: the resolution (``n_loss``, ``n_ccm_nodes``, ``block_h`` are used).
    """

    def __init__(
        self,
        problem: StrutProblem,
        intervals_h: tuple[int, ...],
        cm_delay_h: int,
        rebuild_pi: float,
        grid: DPGrid,
    ) -> None:
        self.problem = problem
        self.H = problem.horizon_h
        self.cm = cm = int(cm_delay_h)
        self.R = R = max(intervals_h)
        self.rebuild_pi = rebuild_pi
        self.block_h = grid.block_h
        self.L = np.linspace(0.0, problem.loss_max, grid.n_loss)
        self.nL = len(self.L)
        self.n_s = 1 + cm  # none, then ages 0..cm-1
        self.p = 1.0 - math.exp(-problem.ageing.shock_rate_per_h)
        self.csm = problem.mean_restoration(Maintenance.SM)
        self.ccm, self.ccm_w = quadrature(problem.ageing.cm.amount, grid.n_ccm_nodes)
        self.e_cost = problem.exposure_cost_per_unit
        self.c_sm = problem.price(Maintenance.SM)
        self.c_cm = problem.price(Maintenance.CM)
        self.c_rb = problem.price(Maintenance.REBUILD)
        dmg = problem.shock_damage(np.arange(cm + 1))  # damage at age 0..cm hours
        self.d_cm = float(dmg[cm])
        self.shock_end = np.concatenate([[0.0], dmg[:cm]])  # per pending index
        self.q = problem.ageing.virtual_age_factor
        self.m_h = np.arange(R + cm + 1)
        self.j_all = np.arange(1, R + 1)
        self.p_first = (1 - self.p) ** (self.j_all - 1) * self.p
        # CM: L -> max(L + D(cm) - CCM, 0); then rebuild if PI < rebuild_pi.
        cm_targets = np.maximum(self.L[:, None] + self.d_cm - self.ccm[None, :], 0.0)  # (nL, Q)
        self.i_cmq, self.w_cmq = interp_weights(self.L, cm_targets)
        self.rb_cmq = performance_index(cm_targets, 0.0) < rebuild_pi
        self._blocks: dict[int, dict[str, np.ndarray]] = {}

    def block(self, t_h: float) -> dict[str, np.ndarray]:
        """The expected paths of the block holding hour ``t_h`` (the last block is kept)."""
        key = int(t_h // self.block_h)
        if key not in self._blocks:
            self._blocks.clear()
            self._blocks[key] = self._paths(self.q * (key + 0.5) * self.block_h)
        return self._blocks[key]

    def _paths(self, v: float) -> dict[str, np.ndarray]:
        """Ageing paths from a fresh cycle at virtual age ``v``: losses, cumulative exposure
        per end-of-chunk shock loss, interpolation weights, and where they fail."""
        problem, L, nL, n_s = self.problem, self.L, self.nL, self.n_s
        path = L[:, None] + problem.ageing_loss(v, np.zeros((1, 1)), self.m_h[None, :])
        # cumulative exposure of m hours from a fresh cycle, per end-of-chunk shock loss
        per_h_cm = problem.exposure_per_h(path[:, 1:], self.d_cm)
        cum_cm = np.concatenate([np.zeros((nL, 1)), np.cumsum(per_h_cm, axis=1)], axis=1)
        per_h_s = problem.exposure_per_h(
            np.repeat(path[:, None, 1:], n_s, axis=1), self.shock_end[None, :, None]
        )
        cum_s = np.concatenate([np.zeros((nL, n_s, 1)), np.cumsum(per_h_s, axis=2)], axis=2)
        i_pre, w_pre = interp_weights(L, path)
        return {
            "path": path,
            "cum_cm": self.e_cost * cum_cm,
            "cum_s": self.e_cost * cum_s,
            "i_pre": i_pre,
            "w_pre": w_pre,
            "fail_cm": performance_index(path, self.d_cm) < problem.pi_floor,
            "fail_s": performance_index(path[:, None, :], self.shock_end[None, :, None])
            < problem.pi_floor,
        }

    def end_values(
        self, v_te: np.ndarray | None, path_r: np.ndarray, at_horizon: bool
    ) -> np.ndarray:
        """End of an interval at losses ``path_r`` (any shape) per pending index: rebuild rule,
        SM, then the next epoch's value. Returns (..., n_s)."""
        x = path_r[..., None]
        rb = performance_index(x, self.shock_end) < self.rebuild_pi
        if at_horizon or v_te is None:
            return np.where(rb, self.c_rb, 0.0) * np.ones_like(x)
        i, w = interp_weights(self.L, np.maximum(x - self.csm, 0.0) + 0 * self.shock_end)
        pending = np.arange(self.n_s)
        cont = (1 - w) * v_te[i, pending] + w * v_te[i + 1, pending]
        return np.where(rb, self.c_rb + self.c_sm + v_te[0, 0], self.c_sm + cont)

    def post_cm(self, gr: np.ndarray) -> np.ndarray:
        """The cost to go just before a CM, from ``gr`` on the loss nodes (CCM's quadrature,
        then the rebuild rule)."""
        cont = (1 - self.w_cmq) * gr[self.i_cmq] + self.w_cmq * gr[self.i_cmq + 1]
        return np.einsum("lq,q->l", np.where(self.rb_cmq, self.c_rb + gr[0], cont), self.ccm_w)

    def fresh_cycles(self, te: int, v_te: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """G[r] (cost to go from a fresh cycle r hours before the interval's end at ``te``)
        and Gq[r] (the same just before a CM), r = 0..R, on the loss nodes."""
        bl = self.block(te)
        r_max = min(self.R, te)
        G = np.zeros((self.R + 1, self.nL))
        Gq = np.zeros((self.R + 1, self.nL))
        ends = self.end_values(v_te, bl["path"][:, : r_max + 1].T, te >= self.H)  # (r, nL, n_s)
        G[0] = ends[0, :, 0]
        Gq[0] = self.post_cm(G[0])
        for r in range(1, r_max + 1):
            G[r] = self._fresh_cycle(te, r, bl, ends, Gq)
            Gq[r] = self.post_cm(G[r])
        return G, Gq

    def _fresh_cycle(
        self, te: int, r: int, bl: dict[str, np.ndarray], ends: np.ndarray, Gq: np.ndarray
    ) -> np.ndarray:
        """G[r]: a fresh cycle ``r`` hours before the interval's end at ``te``, over where its
        first shock falls."""
        problem, H, cm = self.problem, self.H, self.cm
        t_start = te - r
        total = np.zeros(self.nL)
        # (A) first shock at hour j, its CM at j + cm inside the interval
        n_a = r - cm
        if n_a >= 1:
            j = self.j_all[:n_a]
            m = j + cm
            fail = bl["fail_cm"][:, m]  # (nL, n_a)
            cont = (1 - bl["w_pre"][:, m]) * Gq[r - m, bl["i_pre"][:, m]] + bl["w_pre"][:, m] * Gq[
                r - m, bl["i_pre"][:, m] + 1
            ]
            val = bl["cum_cm"][:, m] + np.where(
                fail, problem.failure_cost(H - (t_start + m)), self.c_cm + cont
            )
            total += val @ self.p_first[:n_a]
        # (B) first shock at hour j, still pending at the end (age r - j < cm)
        j = self.j_all[max(n_a, 0) : r]
        s = r - j
        fail = bl["fail_s"][:, 1 + s, r]
        val = bl["cum_s"][:, 1 + s, r] + np.where(
            fail, problem.failure_cost(H - te), ends[r][:, 1 + s]
        )
        total += val @ self.p_first[j - 1]
        # (C) no shock
        fail0 = bl["fail_s"][:, 0, r]
        val0 = bl["cum_s"][:, 0, r] + np.where(fail0, problem.failure_cost(H - te), ends[r][:, 0])
        total += (1 - self.p) ** r * val0
        return total

    def choice_costs(
        self,
        t: int,
        intervals_h: tuple[int, ...],
        store: dict[int, tuple[np.ndarray, np.ndarray]],
        values: dict[int, np.ndarray],
    ) -> np.ndarray:
        """Expected cost of each interval choice at epoch ``t`` per loss node and pending
        index, ``(intervals, nL, n_s)``, from the fresh-cycle costs ``store`` and the epoch
        values ``values`` already known (later epochs)."""
        qe = np.zeros((len(intervals_h), self.nL, self.n_s))
        for a, iv in enumerate(intervals_h):
            te = min(t + iv, self.H)
            r = te - t
            G, Gq = store[te]
            qe[a, :, 0] = G[r]
            bl = self.block(te)
            for s0 in range(self.cm):
                qe[a, :, 1 + s0] = self._pending_choice(t, te, r, s0, bl, Gq, values)
        return qe

    def _pending_choice(
        self,
        t: int,
        te: int,
        r: int,
        s0: int,
        bl: dict[str, np.ndarray],
        Gq: np.ndarray,
        values: dict[int, np.ndarray],
    ) -> np.ndarray:
        """One interval of ``r`` hours from ``t`` with a shock ``s0`` hours old pending."""
        cm = self.cm
        m0 = cm - s0
        if m0 >= r:  # horizon cut: the shock is still pending at the end
            pr = bl["path"][:, r]
            ev = (
                self.end_values(values.get(te), pr, te >= self.H)[:, 1 + s0 + r]
                if s0 + r < cm
                else 0
            )
            return bl["cum_s"][:, 1 + min(s0 + r, cm - 1), r] + ev
        i_m, w_m = bl["i_pre"][:, m0], bl["w_pre"][:, m0]
        cont = (1 - w_m) * Gq[r - m0, i_m] + w_m * Gq[r - m0, i_m + 1]
        fail = bl["fail_cm"][:, m0]
        return bl["cum_cm"][:, m0] + np.where(
            fail, self.problem.failure_cost(self.H - (t + m0)), self.c_cm + cont
        )


def solve_interval(
    problem: StrutProblem,
    intervals_h: tuple[int, ...],
    cm_delay_h: int,
    rebuild_pi: float,
    grid: DPGrid,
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
    model = IntervalModel(problem, intervals_h, cm, rebuild_pi, grid)
    g = math.gcd(*intervals_h)
    epochs = np.arange(0, H, g)
    qv = np.zeros((len(epochs), len(intervals_h), model.nL, model.n_s), dtype=np.float32)
    store: dict[int, tuple[np.ndarray, np.ndarray]] = {H: model.fresh_cycles(H, None)}
    values: dict[int, np.ndarray] = {}
    for e in range(len(epochs) - 1, -1, -1):
        t = int(epochs[e])
        qe = model.choice_costs(t, intervals_h, store, values)
        qv[e] = qe
        values[t] = qe.min(axis=0)
        store[t] = model.fresh_cycles(t, values[t])
        for k in [k for k in store if k > t + model.R]:
            del store[k]
        for k in [k for k in values if k > t + model.R]:
            del values[k]
    mem = qv.nbytes + sum(a.nbytes + b.nbytes for a, b in store.values())
    return IntervalSolution(
        problem=problem,
        grid=grid,
        intervals_h=tuple(intervals_h),
        cm_delay_h=cm,
        epoch_h=g,
        loss_nodes=model.L,
        q_values=qv,
        value_start=float(values[0][0, 0]),
        wall_s=time.perf_counter() - t0,
        memory_mb=max(mem / 2**20, peak_rss_mb()),
        n_states=model.nL * model.n_s,
    )
