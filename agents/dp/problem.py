"""The discretised problem the DP solves: the env's ageing, costs and seat table on a grid.

Both framings of :class:`~hislo.sims.maintenance.MaintenanceSim` are solved by backward
induction over a discretised *full-information* state (:mod:`.shift`, :mod:`.interval`), with
the env's own cost model (``Costs``, ``w_wbv``, ``cost_scale``, ``pi_floor``, the failure cost
with its per-remaining-hour part, downtime) and the env's own seat metric (a table of exposure
per working hour built once from the truck's strut model and seat surrogate).

Approximations (also in docs/dp-policy.md), so the DP's policy is a heuristic for the env, and
its value an estimate, not a bound:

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
   be clairvoyance); the true-state policy reads every other field of the true state.
7. The per-shift policy table is looked up at the ``L`` node at or above the true ``L`` (the
   safe side of the failure floor); the interval policy interpolates its Q-values in ``L``.
8. The effects a fitted log may add (per-shift DP only; :meth:`StrutProblem.check_effects`):
   a drifting SM quality is taken at each step's mean count of SMs since
   the rebuild under the DP's own policy (solved again with the counts its policy gives,
   :data:`~hislo.agents.dp.shift.SM_COUNT_ROUNDS` times, from the age over
   :data:`SM_REFERENCE_INTERVAL_H`): the DP does not see that an SM lowers every later SM's
   quality (the count is not in its state); the season's factor on
   the ageing rate is held over a step (at its middle hour), and every factor, the shift's
   shock probability too, is rounded to :data:`EFFECT_QUANTUM` in log so that steps alike
   share one operator (memory: one work operator per distinct value, about 4 MB each).
9. A power-law shock rate reads the hours since the rebuild, rounded: the DP is solved once
   per *life*, a truck rebuilt at a multiple of ``rebuild_block_h`` (and the new truck), and a
   rebuild continues in the life whose start is nearest (:class:`~hislo.agents.dp.shift.
   RebuildLives`), so a rebuilt truck's hours since the rebuild are off by at most half of
   ``rebuild_block_h``; the virtual age still reads the truck's age (approximation 2). Time
   and the policy table's memory grow with the lives, about half their number times the
   single life's (the lives' tables at two bits an action; the operators' costly part, all
   but the shock probability, shared by the steps alike but for it).
"""

from __future__ import annotations

import hashlib
import math
import pickle
import resource
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hislo.sims.ageing.config import AgeingConfig, ParamDist
from hislo.sims.ageing.pi import performance_index
from hislo.sims.ageing.process import AgeingState, Maintenance
from hislo.sims.maintenance import PI_SCORED_RANGE, Costs


@dataclass(frozen=True)
class DPGrid:
    """Resolution of the DP; each field is refined in docs/dp-policy.md.

    :param n_loss: nodes of the loss ``L`` over ``[0, 1 - pi_floor]``.
    :param max_hours_since_sm_h: cap of the hours-since-SM axis (per-shift env).
    :param max_pending_shifts: cap of a pending shock's age in shifts (per-shift env).
    :param n_ccm_nodes: Gauss-Hermite nodes for the CM restoration CCM.
    :param block_h: hours over which the virtual age (and the operators) are held fixed.
    :param rebuild_block_h: hours between the rebuild times the DP tells apart under a shock
        rate rising with the hours since the rebuild (one backward induction per such time,
        approximation 9).
    """

    n_loss: int = 41
    max_hours_since_sm_h: int = 200
    max_pending_shifts: int = 8
    n_ccm_nodes: int = 3
    block_h: int = 400
    rebuild_block_h: int = 800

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
        if self.rebuild_block_h < 1:
            raise ValueError(f"`rebuild_block_h` must be >= 1, got {self.rebuild_block_h}")

    @classmethod
    def parse(cls, text: str) -> DPGrid:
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
SM_REFERENCE_INTERVAL_H = 40
"""Hours per SM that the DP takes to count the SMs since the rebuild (a drifting SM quality)."""
EFFECT_QUANTUM = 0.02
"""Factors of the effects (and the shock probability under a power law) are rounded to this
step in log (2 %), so that steps with about the same values share one DP operator."""


def quantized(x: float) -> float:
    """``x > 0`` rounded to :data:`EFFECT_QUANTUM` in log (0 stays 0)."""
    if x <= 0:
        return 0.0
    return math.exp(round(math.log(x) / EFFECT_QUANTUM) * EFFECT_QUANTUM)


def mean_power(x: np.ndarray, p: ParamDist) -> np.ndarray:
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


def mean_draw(p: ParamDist) -> float:
    """Mean of one parameter draw."""
    if p.dist == "lognormal" and p.spread > 0:
        return p.value * math.exp(0.5 * p.spread**2)
    return p.value


def quadrature(p: ParamDist, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of a draw from ``p`` (Gauss-Hermite; lognormal in log space)."""
    if p.dist == "fixed" or p.spread == 0.0 or n == 1:
        return np.array([mean_draw(p)]), np.ones(1)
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
            non-absolute restorations, the effects beyond the source's model).
        """
        u = env.unwrapped
        return cls.from_sim(u.sim, u.config)

    @classmethod
    def from_sim(cls, sim: Any, config: Any, horizon_h: int | None = None) -> StrutProblem:
        """:meth:`from_env` from a simulation and its env's config (``horizon_h``: another
        horizon than the config's, e.g. a fleet's episode)."""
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
        pi = np.clip(performance_index(mesh_l, mesh_s), *PI_SCORED_RANGE).reshape(-1)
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
            horizon_h=int(config.horizon_h if horizon_h is None else horizon_h),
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
        a = mean_draw(self.ageing.a)
        x0 = virtual_age_h + np.asarray(start_h, dtype=np.float64)
        x1 = x0 + np.asarray(hours, dtype=np.float64)
        return a * (mean_power(x1, self.ageing.b) - mean_power(x0, self.ageing.b))

    def shock_damage(self, age_h: np.ndarray) -> np.ndarray:
        """Expected damage of one shock ``age_h`` hours after it opened."""
        return mean_draw(self.ageing.c) * mean_power(np.asarray(age_h, float), self.ageing.d)

    def shock_damage_after(self, shifts: np.ndarray, decision_hours: int) -> np.ndarray:
        """Expected damage of a shock ``shifts`` decisions old (0 where ``shifts`` < 0: none):
        its arrival hour within its first shift is uniform, so its age is h*k + u, u < h."""
        k = np.asarray(shifts)
        u = np.arange(decision_hours)
        d = self.shock_damage(decision_hours * np.maximum(k, 0)[..., None] + u).mean(axis=-1)
        return np.where(k >= 0, d, 0.0)

    def check_effects(self, solver: str) -> None:
        """Refuse a process with effects beyond the source's model where ``solver`` (named in
        the message) does not model them: only the per-shift DP does (approximation 8)."""
        if self.ageing.effects:
            names = ", ".join(f"`{k}`" for k in self.ageing.effects)
            raise ValueError(
                f"{solver} models the source's ageing process; this config sets {names} "
                "(effects a fitted log admitted): the per-shift DP "
                "(hislo/StrutMaintenance-v0, dp-policy) takes them"
            )

    def ageing_rate_factor(self, t_h: float) -> float:
        """The season's factor on the type I ageing rate at working hour ``t_h`` (1 without)."""
        cov = self.ageing.covariate
        if cov is None or cov.ageing_rate_per_sd == 0.0:
            return 1.0
        return float(np.exp(cov.ageing_rate_per_sd * cov.z(np.array(t_h))))

    def sm_quality_factor(self, age_h: float, sm_count: float | None = None) -> float:
        """The factor on what an SM gives back at age ``age_h`` (1 in the source's model): the
        drift at ``sm_count`` SMs since the rebuild (default ``age_h /
        SM_REFERENCE_INTERVAL_H``), the season."""
        cfg = self.ageing
        k = age_h / SM_REFERENCE_INTERVAL_H if sm_count is None else sm_count
        factor = max(1.0 + cfg.sm_quality_drift_per_sm * k, 0.0)
        if cfg.covariate is not None and cfg.covariate.sm_quality_per_sd != 0.0:
            z = float(cfg.covariate.z(np.array(age_h)))
            factor *= math.exp(cfg.covariate.sm_quality_per_sd * z)
        return factor

    def shock_probability(self, age_h: float, hours: float) -> float:
        """Probability of at least one shock in ``hours`` working hours from age ``age_h``."""
        cfg = self.ageing
        rate = cfg.shock_rate_per_h
        if cfg.shock_rate_age_exponent == 1.0:
            return 1.0 - math.exp(-rate * hours)
        beta, big_t = cfg.shock_rate_age_exponent, cfg.shock_rate_reference_h
        expected = rate * big_t * (((age_h + hours) / big_t) ** beta - (age_h / big_t) ** beta)
        return 1.0 - math.exp(-expected)

    def mean_restoration(self, action: Maintenance) -> float:
        """PI points an SM or a CM restores on average (the DP's CSM; CCM's mean)."""
        restoration = {Maintenance.SM: self.ageing.sm, Maintenance.CM: self.ageing.cm}[action]
        return mean_draw(restoration.amount)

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
            self.ageing.source_dump(),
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


FORBIDDEN = 1e15  # cost of an action the DP may not take in a state


def interp_weights(grid: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower node index and weight of the upper node, for linear interpolation (clamped)."""
    x = np.clip(x, grid[0], grid[-1])
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2)
    w = (x - grid[i]) / (grid[i + 1] - grid[i])
    return i, w


def dp_loss_per_truck(state: AgeingState, trucks: np.ndarray) -> np.ndarray:
    """:func:`dp_loss` of each truck ``trucks`` of a state."""
    residual = state.loss_shock[trucks] - state.cycle_loss_shock[trucks]
    return (state.loss_ageing[trucks] + residual).max(axis=1)


def dp_loss(state: AgeingState) -> float:
    """The DP's ``L``: type I loss plus shock loss left from earlier CMs (worst strut)."""
    residual = state.loss_shock - state.cycle_loss_shock
    return float((state.loss_ageing + residual).max())


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
