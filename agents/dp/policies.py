"""Policies that act on a DP solution: at the true state, or at the state the observations tell.

:class:`DPPolicy` (the registry's ``dp-policy``) takes the DP's action at the env's TRUE
state (a reference policy, not an agent). An agent sees only the observation (hours since SM,
the pending-shock count, a noisy seat RMS, the age); the *certainty-equivalent* policies
*estimate* the DP's state from the observations seen so far and take the DP's action at the
estimate, as if it were certain. Their cost is therefore achievable with the default
observation. Neither is proven optimal for the
env: the DP solves a discretised model of it (:mod:`.problem`), so neither's cost bounds what
another policy can reach, with or without the true state.

The estimate, per truck, from the observations alone:

- pending shocks: their ages in shifts, counted from the step at which the pending count rose
  (a shock seen at a decision arrived during the shift just worked: age 0 shifts), cleared
  when the count falls to zero (a CM or rebuild);
- ``L`` (PI points lost apart from pending shocks): each RMS reading is inverted through the
  DP's own seat table at the expected damage of the pending shocks; within the cycle since the
  last maintenance action (seen in the hours since SM) ``L`` follows the DP's expected ageing
  path from an unknown start, which the readings estimate together (the sensor noise,
  0.05 m/s², is about 0.03 PI in one reading).

The belief reads only observations, not the policy's own actions, so it can label the states
another policy visits (DAgger, :mod:`hislo.agents.warm_start`). It is stateful (SB3's
recurrent convention): ``predict`` takes and returns ``state`` and reads
``episode_start``; :func:`hislo.agents.evaluate.run_policies` threads both.

The interval env decides once per SM, and its reading is of the interval's last hour:
:class:`IntervalCertaintyEquivalentPolicy` reads the loss from it alone, with no memory.
:func:`certainty_equivalent_policy` builds the one for an env's framing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hislo.agents.dp.interval import IntervalSolution
from hislo.agents.dp.problem import DPGrid, StrutProblem
from hislo.agents.dp.shift import ShiftSolution
from hislo.agents.dp.solver import solve
from hislo.agents.policy import BatchPolicy
from hislo.envs.observation import CM_SCALE_H, RMS_SCALE_M_S2, SM_SCALE_H, Obs, ObservedTrend
from hislo.sims.ageing.process import Maintenance


class DPPolicy(BatchPolicy):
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
        self, solution: ShiftSolution | IntervalSolution, env: Any, name: str = "dp-policy"
    ) -> None:
        super().__init__(name)
        self.solution = solution
        self.env = env

    def act(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, None]:
        """The DP's action at the env's true state (the observation is not used)."""
        sim_state = self.env.unwrapped.sim.state
        if sim_state is None:
            raise RuntimeError("reset the env before asking the DP policy for an action")
        return np.array([self.solution.action(sim_state)]), None


class SeatReading:
    """A seat RMS reading read back as PI points lost, through the DP's own seat table.

    :param problem: the solved env's model (its ``table_rms`` over loss and shock loss).
    :raises ValueError: for a truck whose seat RMS is not monotone in PI.
    """

    def __init__(self, problem: StrutProblem) -> None:
        self._table_loss = problem.table_loss
        self._table_shock = problem.table_shock
        self._table_rms = problem.table_rms
        # The RMS reading names a loss only where it is monotone in the loss: it rises with it
        # for the hydro-pneumatic strut, falls for the linear one (docs/truck.md); flat where
        # PI is clipped to the scored range.
        steps = np.diff(self._table_rms, axis=0)
        if (steps >= 0).all():
            self._order = slice(None)
        elif (steps <= 0).all():
            self._order = slice(None, None, -1)
        else:
            raise ValueError(
                "the seat RMS of this truck is not monotone in PI, so one reading cannot be "
                "read back as PI; the certainty-equivalent policy needs a strut model whose "
                "RMS rises (or falls) with wear"
            )

    def loss(self, rms_m_s2: np.ndarray, shock_loss: np.ndarray) -> np.ndarray:
        """``L`` at which the seat table gives ``rms_m_s2`` with pending shock loss
        ``shock_loss`` (linear in the shock axis, then inverted along the loss axis, which is
        monotone; clamped to the table: a reading beyond the new strut's RMS reads loss 0)."""
        s = np.clip(shock_loss, self._table_shock[0], self._table_shock[-1])
        j = np.clip(
            np.searchsorted(self._table_shock, s, side="right") - 1, 0, len(self._table_shock) - 2
        )
        w = (s - self._table_shock[j]) / (self._table_shock[j + 1] - self._table_shock[j])
        curves = (1 - w)[:, None] * self._table_rms[:, j].T + w[:, None] * self._table_rms[
            :, j + 1
        ].T
        return interp_rows(
            np.asarray(rms_m_s2, dtype=np.float64),
            curves[:, self._order],
            self._table_loss[self._order],
        )


def interp_rows(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp(x[i], xp[i], fp)`` for every row ``i`` of the non-decreasing ``xp``, in one
    pass (the same arithmetic: the segment is the last knot at or below ``x``; ends clamp)."""
    n, m = xp.shape
    if x.shape != (n,):
        raise ValueError(f"one reading per curve: {x.shape[0] if x.ndim else 1} for {n} curves")
    j = np.clip((xp <= x[:, None]).sum(axis=1) - 1, 0, m - 2)
    rows = np.arange(n)
    x0, x1 = xp[rows, j], xp[rows, j + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (fp[j + 1] - fp[j]) / (x1 - x0)
        inside = slope * (x - x0) + fp[j]
    return np.where(x < xp[:, 0], fp[0], np.where(x >= xp[:, -1], fp[-1], inside))


@dataclass
class Belief:
    """The policy's memory of each truck (arrays over the batch)."""

    trend: ObservedTrend
    """Pending shocks' ages (the RMS sums in it are not used: ``offset_sum`` replaces them)."""
    cycle_h: np.ndarray
    """Working hours since the last maintenance action, by the policy's own count (the
    observation shows hours since SM only up to 200 h)."""
    offset_sum: np.ndarray
    """Sum over this cycle's readings of (loss read from the RMS) - (expected ageing since the
    cycle began, at that reading): each an estimate of the loss the cycle began with."""
    readings: np.ndarray
    weighted_offset_sum: np.ndarray
    """With ``carry_over``: ``offset_sum``'s terms, each weighted by its reading's precision
    (1 / PI²: the sensor noise over the seat table's local slope), and ..."""
    weight_sum: np.ndarray
    """... the sum of those precisions."""
    prior_mean: np.ndarray
    """With ``carry_over``: the loss this cycle began with, as the last cycle's estimate and
    the action that closed it tell it (PI), ..."""
    prior_precision: np.ndarray
    """... and its precision (1 / PI², 0: nothing known, a new episode); with ``weight_sum``
    the precision of the last estimate."""
    last_loss: np.ndarray
    """The last estimate of the loss (nan before the first reading)."""

    @classmethod
    def empty(cls, n: int) -> Belief:
        return cls(
            ObservedTrend(n),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n, dtype=np.int64),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),
            np.full(n, np.nan),
        )

    def restart(self, rows: np.ndarray) -> None:
        """Forget trucks ``rows`` (a bool mask): a new episode."""
        self.trend.restart(rows)
        self.cycle_h[rows] = 0.0
        self.offset_sum[rows] = 0.0
        self.readings[rows] = 0
        self.weighted_offset_sum[rows] = 0.0
        self.weight_sum[rows] = 0.0
        self.prior_mean[rows] = 0.0
        self.prior_precision[rows] = 0.0
        self.last_loss[rows] = np.nan


_SM_VARIANCE = 3e-6
"""PI² a service cycle adds to the carried estimate's variance (the ageing path's and the
SM's spread; chosen on seeds 5000-5029 of production-first among 1e-6 to 1e-3,
docs/dp-policy.md)."""
_CM_VARIANCE = 1e-3
"""PI² after a CM: the repaired shock's residual is not observed (about one reading's worth)."""
_NEW_STRUT_VARIANCE = 1e-8
"""PI² after a rebuild: the strut is new."""


class _ObservationReader(BatchPolicy):
    """What both certainty-equivalent policies hold: their DP's solution, the observation's
    scales, and the DP's seat table read backwards (:class:`SeatReading`).

    :param solution: the solved env (:func:`~hislo.agents.dp.solver.solve`).
    :param max_pending_shocks: the env's pending-shock scale of the observation.
    :param name: label in reports.
    """

    def __init__(
        self,
        solution: ShiftSolution | IntervalSolution,
        max_pending_shocks: float,
        name: str,
        observation_horizon_h: float | None = None,
    ) -> None:
        super().__init__(name)
        self.solution = solution
        # The observation's scale of the age (a fleet truck's is the strut life, not the DP's
        # horizon).
        self.horizon_h = float(
            solution.problem.horizon_h if observation_horizon_h is None else observation_horizon_h
        )
        self.max_pending_shocks = float(max_pending_shocks)
        self.reader = SeatReading(solution.problem)


class CertaintyEquivalentPolicy(_ObservationReader):
    """The per-shift DP's action at the state estimated from the observation.

    Build it with :func:`certainty_equivalent_policy`, which solves the env's DP (about a
    minute).

    :param solution: the solved ``hislo/StrutMaintenance-v0`` (:func:`.solver.solve`).
    :param max_pending_shocks: the env's pending-shock scale of the observation.
    :param name: label in reports.
    """

    solution: ShiftSolution

    def __init__(
        self,
        solution: ShiftSolution,
        max_pending_shocks: float,
        name: str = "certainty-equivalent",
        carry_over: bool = False,
        rms_noise_m_s2: float = 0.05,
        observation_horizon_h: float | None = None,
    ) -> None:
        if isinstance(solution, IntervalSolution):
            raise ValueError(
                "CertaintyEquivalentPolicy is built on the per-shift solution "
                "(hislo/StrutMaintenance-v0); for the interval env use "
                "IntervalCertaintyEquivalentPolicy, or certainty_equivalent_policy(env)"
            )
        if not rms_noise_m_s2 > 0:
            raise ValueError(f"`rms_noise_m_s2` must be positive, got {rms_noise_m_s2}")
        solution.problem.check_effects(
            "the certainty-equivalent policy (its estimate follows the source's ageing path)"
        )
        super().__init__(solution, max_pending_shocks, name, observation_horizon_h)
        self._q = float(solution.problem.ageing.virtual_age_factor)
        self.carry_over = carry_over
        # A reading's precision in PI at each loss: (local slope of the seat table / noise)²
        # (new struts, no pending shock); 0 where the table is flat (PI clipped): such a
        # reading tells nothing.
        problem = solution.problem
        slope = np.abs(np.diff(problem.table_rms[:, 0]) / np.diff(problem.table_loss))
        self._precision_loss = 0.5 * (problem.table_loss[1:] + problem.table_loss[:-1])
        self._precision = (slope / rms_noise_m_s2) ** 2
        self._csm = solution.problem.mean_restoration(Maintenance.SM)

    def _observe(self, belief: Belief, obs: np.ndarray) -> np.ndarray:
        """Update the belief with this step's observations; the loss estimate per truck."""
        n = len(obs)
        sol = self.solution
        pending = np.rint(obs[:, Obs.PENDING_SHOCKS] * self.max_pending_shocks).astype(np.int64)
        rms = obs[:, Obs.MEASURED_RMS] * RMS_SCALE_M_S2
        since_sm_h = obs[:, Obs.HOURS_SINCE_SM] * SM_SCALE_H
        serviced = belief.trend.update(np.arange(n), since_sm_h, pending, rms, sol.decision_hours)
        # The pending shocks' expected damage, as the DP prices it.
        k_max = sol.grid.max_pending_shifts
        oldest, second = (
            sol.problem.shock_damage_after(np.minimum(ages, k_max), sol.decision_hours)
            for ages in (belief.trend.oldest, belief.trend.second)
        )
        shock = oldest + second
        # A maintenance action restarted the ageing cycle: its readings start afresh.
        fresh = serviced | (belief.readings == 0)
        if self.carry_over:
            self._carry_into(belief, obs, fresh)
        belief.cycle_h = np.where(fresh, since_sm_h, belief.cycle_h + sol.decision_hours)
        belief.offset_sum[fresh] = 0.0
        belief.readings[fresh] = 0
        belief.weighted_offset_sum[fresh] = 0.0
        belief.weight_sum[fresh] = 0.0
        # Within a cycle the loss grows along the expected ageing path (the DP's, with its
        # virtual age q * (age - hours in the cycle)): each reading, less the growth since the
        # cycle began, estimates the loss it began with; their mean plus the growth to now is
        # the estimate (a plain mean of the readings would lag a fast-ageing cycle).
        age_h = obs[:, Obs.AGE] * self.horizon_h
        virtual_h = self._q * np.maximum(age_h - belief.cycle_h, 0.0)
        growth = self.solution.problem.ageing_loss(virtual_h, np.zeros(n), belief.cycle_h)
        read = self.reader.loss(rms, shock)
        belief.offset_sum += read - growth
        belief.readings += 1
        if not self.carry_over:
            return np.maximum(belief.offset_sum / belief.readings + growth, 0.0)
        # The cycle's start from its readings and its prior together, each by its precision.
        weight = np.interp(read, self._precision_loss, self._precision)
        belief.weighted_offset_sum += weight * (read - growth)
        belief.weight_sum += weight
        precision = belief.prior_precision + belief.weight_sum
        start = belief.prior_mean * belief.prior_precision + belief.weighted_offset_sum
        with np.errstate(divide="ignore", invalid="ignore"):
            start = np.where(precision > 0, start / precision, belief.offset_sum / belief.readings)
        belief.last_loss = np.maximum(start + growth, 0.0)
        return belief.last_loss

    def _carry_into(self, belief: Belief, obs: np.ndarray, fresh: np.ndarray) -> None:
        """The prior of the cycles that begin now (``fresh``), from how the last one ended:
        after an SM the last estimate less the SM's mean restoration (it restores about
        0.0014 PI, with little spread: restarting from nothing threw away the whole cycle's
        readings), after a CM the last estimate (the shock's residual unknown, a wide prior),
        after a rebuild a new strut; at an episode's start, nothing."""
        h = self.solution.decision_hours + 0.5
        rebuilt = obs[:, Obs.HOURS_SINCE_REBUILD] * self.horizon_h < h
        repaired = obs[:, Obs.HOURS_SINCE_CM] * CM_SCALE_H < h
        mean = np.where(
            rebuilt, 0.0, np.maximum(belief.last_loss - np.where(repaired, 0.0, self._csm), 0.0)
        )
        with np.errstate(divide="ignore"):  # nothing read yet: infinite, and not known below
            last_variance = 1.0 / (belief.prior_precision + belief.weight_sum)
        variance = np.where(
            rebuilt,
            _NEW_STRUT_VARIANCE,
            last_variance + np.where(repaired, _CM_VARIANCE, _SM_VARIANCE),
        )
        known = fresh & (np.isfinite(belief.last_loss) | rebuilt)
        belief.prior_mean = np.where(fresh, np.where(known, mean, 0.0), belief.prior_mean)
        belief.prior_precision = np.where(
            fresh, np.where(known, 1.0 / variance, 0.0), belief.prior_precision
        )

    def act(
        self,
        observations: np.ndarray,
        state: Belief | None = None,
        episode_start: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Belief]:
        """Actions for observations ``(n, size)`` and the updated belief (SB3's recurrent
        convention: ``state=None`` or ``episode_start`` true starts a truck afresh)."""
        estimate, belief = self.estimate(observations, state, episode_start)
        return self._allowed(self.solution.actions(*estimate), belief), belief

    def label(
        self,
        observation: np.ndarray,
        state: Belief | None = None,
        episode_start: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, Belief]:
        """:meth:`predict`'s actions for observations ``(n, size)``, and what each action
        would cost more than the best (money, ``(n, 4)``) at the estimated state, by the DP's
        expected costs: the teacher's regret of every action, for cost-sensitive cloning.

        An action the env masks (CM with nothing pending) is ``nan``; one the env allows but
        the DP does not price there (operate or SM on a shock as old as the DP's pending
        axis) is ``inf``. The label's regret is 0 (within float32 rounding) unless the DP
        chose CM with nothing pending, which :meth:`predict` takes as SM. Needs a solution
        solved with ``keep_action_costs``.
        """
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float64))
        estimate, belief = self.estimate(obs, state, episode_start)
        actions = self._allowed(self.solution.actions(*estimate), belief)
        costs = self.solution.action_costs(*estimate)
        costs[belief.trend.pending == 0, int(Maintenance.CM)] = np.nan
        return actions, costs - np.nanmin(costs, axis=1, keepdims=True), belief

    @staticmethod
    def _allowed(actions: np.ndarray, belief: Belief) -> np.ndarray:
        """The DP's actions as the env allows them: CM with nothing pending is an SM at ten
        times the price, and the env's mask forbids it."""
        actions = actions.astype(np.int64)
        actions[(actions == int(Maintenance.CM)) & (belief.trend.pending == 0)] = int(
            Maintenance.SM
        )
        return actions

    def estimate(
        self,
        observation: np.ndarray,
        state: Belief | None = None,
        episode_start: np.ndarray | None = None,
    ) -> tuple[tuple[np.ndarray, ...], Belief]:
        """The DP's state each truck is estimated in after observations ``(n, size)`` (the
        arguments of :meth:`~hislo.agents.dp.shift.ShiftSolution.actions`: whole hours of age
        and since SM, ``L``, the pending shocks' ages in shifts), and the updated belief;
        ``state`` and ``episode_start`` as in :meth:`predict`."""
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float64))
        n = len(obs)
        belief = state if state is not None and len(state.readings) == n else Belief.empty(n)
        if episode_start is not None:
            belief.restart(np.asarray(episode_start, dtype=bool).reshape(n))
        loss = self._observe(belief, obs)
        # Whole working hours, as the sim counts them (the observation is float32).
        age_h = (obs[:, Obs.AGE] * self.horizon_h + 0.5).astype(np.int64)
        since_sm_h = (obs[:, Obs.HOURS_SINCE_SM] * SM_SCALE_H + 0.5).astype(np.int64)
        return (age_h, loss, since_sm_h, belief.trend.oldest, belief.trend.second), belief


class IntervalCertaintyEquivalentPolicy(_ObservationReader):
    """The interval DP's choice at the state estimated from the observation.

    At each SM the interval env shows the RMS measured in the interval's last working hour,
    before the closing SM; the DP's state is the loss ``L`` after that SM, the age of a shock
    still pending, and the age. The estimate, per truck, from the observation alone:

    - the loss before the SM: the reading inverted through the DP's seat table (the pending
      shock, whose age the observation does not show, at its mean damage over the
      ``cm_delay_h`` hours it can have been pending);
    - then the rules that closed the interval, as the observation tells them: a rebuild in the
      last hour (hours since rebuild 0: ``L`` = 0); a CM in the last hour (hours since SM or CM
      0: the reading had the repaired shock at its full damage, and the CM restores the mean
      CCM); then the SM's mean CSM;
    - a pending shock's age uniform over those hours: the DP's expected costs are averaged over
      them.

    At an episode's first decision the reading is of the state the truck starts in, with no SM
    after it. Build it with :func:`certainty_equivalent_policy` (solves the env's DP, about a
    minute).

    :param solution: the solved ``hislo/StrutMaintenanceInterval-v0``.
    :param max_pending_shocks: the env's pending-shock scale of the observation.
    :param name: label in reports.
    """

    solution: IntervalSolution

    def __init__(
        self,
        solution: IntervalSolution,
        max_pending_shocks: float,
        name: str = "certainty-equivalent",
    ) -> None:
        super().__init__(solution, max_pending_shocks, name)
        problem = solution.problem
        self._csm = problem.mean_restoration(Maintenance.SM)
        self._ccm = problem.mean_restoration(Maintenance.CM)
        self._pending_damage = float(problem.shock_damage(np.arange(solution.cm_delay_h)).mean())
        self._cm_damage = float(problem.shock_damage(np.array(float(solution.cm_delay_h))))

    def estimate(
        self, obs: np.ndarray, episode_start: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The DP's state read from observations ``(n, size)``: the loss ``L`` after the SM
        that closed the interval, and whether a shock is pending (bool), per truck.

        :param episode_start: trucks whose observation is their episode's first (the reading
            is of the state they start in, with no SM after it).
        """
        n = len(obs)
        pending = obs[:, Obs.PENDING_SHOCKS] * self.max_pending_shocks > 0.5
        shock = np.where(pending, self._pending_damage, 0.0)
        rms = obs[:, Obs.MEASURED_RMS] * RMS_SCALE_M_S2
        read = self.reader.loss(rms, shock)
        # Hours are whole in the sim: an entry below half an hour is 0.
        rebuilt = obs[:, Obs.HOURS_SINCE_REBUILD] * self.horizon_h < 0.5
        repaired = ~rebuilt & (obs[:, Obs.HOURS_SINCE_SM] * SM_SCALE_H < 0.5)
        # A CM in the last hour: the reading is of the hour before it, with the repaired shock
        # still pending at its full damage D(cm_delay_h) (the count shown is already 0); the
        # CM leaves L + D - CCM, as the DP has it.
        before_sm = read.copy()
        d_cm = np.full(int(repaired.sum()), self._cm_damage)
        before_sm[repaired] = np.maximum(
            self.reader.loss(rms[repaired], d_cm) + d_cm - self._ccm, 0.0
        )
        loss = np.where(rebuilt, 0.0, np.maximum(before_sm - self._csm, 0.0))
        if episode_start is not None:
            loss = np.where(np.asarray(episode_start, dtype=bool).reshape(n), read, loss)
        return loss, pending

    def act(
        self, observations: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None
    ) -> tuple[np.ndarray, None]:
        """Interval indices for observations ``(n, size)`` (no memory)."""
        obs = np.asarray(observations, dtype=np.float64)
        loss, pending = self.estimate(obs, episode_start)
        age_h = (obs[:, Obs.AGE] * self.horizon_h + 0.5).astype(np.int64)
        q = self.solution.expected_costs(age_h, loss)
        q = np.where(pending[:, None], q[:, :, 1:].mean(axis=2), q[:, :, 0])
        return np.argmin(q, axis=1).astype(np.int64), None


CARRIED = "certainty-equivalent-carried"
"""The baseline name of the per-shift policy whose estimate is carried across services."""
NAMES = ("certainty-equivalent", CARRIED)
"""The baseline names of the certainty-equivalent policies (teachers that price actions)."""


def certainty_equivalent_policy(
    env: Any,
    grid: DPGrid | None = None,
    name: str = "certainty-equivalent",
    keep_action_costs: bool = False,
    carry_over: bool = False,
) -> CertaintyEquivalentPolicy | IntervalCertaintyEquivalentPolicy:
    """Solve ``env``'s DP (:func:`~hislo.agents.dp.solver.solve`, either framing) and return the
    certainty-equivalent policy on its solution (``keep_action_costs``: per shift, one whose
    :meth:`CertaintyEquivalentPolicy.label` gives regrets; ``carry_over``: per shift, its
    estimate of ``L`` carried across services, each reading weighed by the env's sensor noise
    read through the seat table).

    :raises ValueError: ``carry_over`` for the interval env (it reads one reading, no memory).
    """
    solution = solve(env, grid, keep_action_costs=keep_action_costs)
    max_pending = env.unwrapped.sim.ageing.max_pending_shocks
    if isinstance(solution, IntervalSolution):
        if carry_over:
            raise ValueError(
                f"{CARRIED} is per shift: the interval policy reads the interval's last "
                "reading alone, with no estimate to carry; use certainty-equivalent"
            )
        return IntervalCertaintyEquivalentPolicy(solution, max_pending, name)
    if not carry_over:
        return CertaintyEquivalentPolicy(solution, max_pending, name)
    noise = float(env.unwrapped.config.rms_noise_m_s2)
    return CertaintyEquivalentPolicy(solution, max_pending, name, True, max(noise, 1e-9))


def dp_true_state_for(env_id: str, env_kwargs: dict[str, Any]) -> DPPolicy:
    """The DP's policy at the true state of its own env of ``env_id`` (solves its DP)."""
    import gymnasium as gym

    env = gym.make(env_id, **env_kwargs)
    return DPPolicy(solve(env.unwrapped), env, "dp-policy")


def certainty_equivalent_for(
    env_id: str, env_kwargs: dict[str, Any]
) -> CertaintyEquivalentPolicy | IntervalCertaintyEquivalentPolicy:
    """The certainty-equivalent policy of ``env_id`` (solves its DP)."""
    import gymnasium as gym

    return certainty_equivalent_policy(gym.make(env_id, **env_kwargs))


def carried_certainty_equivalent_for(
    env_id: str, env_kwargs: dict[str, Any]
) -> CertaintyEquivalentPolicy | IntervalCertaintyEquivalentPolicy:
    """The per-shift certainty-equivalent policy whose estimate is carried across services."""
    import gymnasium as gym

    return certainty_equivalent_policy(
        gym.make(env_id, **env_kwargs), name=CARRIED, carry_over=True
    )


__all__ = [
    "CARRIED",
    "NAMES",
    "Belief",
    "CertaintyEquivalentPolicy",
    "DPPolicy",
    "IntervalCertaintyEquivalentPolicy",
    "SeatReading",
    "certainty_equivalent_policy",
]
