"""Behaviour cloning as a warm start for PPO: imitate a teacher policy, then let PPO train on.

The teacher acts in the training env (random start ages included) and records what the
student will see: the observation, the teacher's action, and the discounted return that
followed (scaled as PPO's rewards are). The student's actor learns the actions by cross-entropy
and its critic the returns by squared error, so PPO's first updates start from a policy that
already keeps the struts alive and a value function that prices it, rather than from failures.

The teacher may read what the student cannot (``dp-policy`` reads the true PI); the student
learns the best imitation its observation allows, and PPO then trains it on its own returns.
Reports show the cloned policy before PPO beside the trained one (``train.py`` saves it as
``bc_model.zip``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Demonstrations:
    """What a teacher said: observations ``(n, obs)``, the teacher's actions ``(n,)`` and the
    discounted, scaled returns that followed each step under the policy that acted ``(n,)``."""

    observations: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    episodes: int
    failures: int
    """Episodes that ended in a strut failure, under the policy that acted."""
    mean_cost: float = float("nan")
    """Mean episode cost (money) of the policy that acted."""
    regrets: np.ndarray | None = None
    """``(n, actions)`` what each action costs more than the teacher's best (money, by the
    teacher's own expected costs; ``nan``: masked or not priced), when the teacher gives it."""

    def merged(self, other: Demonstrations) -> Demonstrations:
        """Both sets of demonstrations (DAgger aggregates every round's)."""
        if (self.regrets is None) != (other.regrets is None):
            raise ValueError(
                "cannot merge demonstrations with regrets and without: collect every round "
                "with the same `regrets` flag"
            )
        return Demonstrations(
            np.concatenate([self.observations, other.observations]),
            np.concatenate([self.actions, other.actions]),
            np.concatenate([self.returns, other.returns]),
            self.episodes + other.episodes,
            self.failures + other.failures,
            float("nan"),
            None
            if self.regrets is None or other.regrets is None
            else np.concatenate([self.regrets, other.regrets]),
        )


def _discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    returns = np.zeros(len(rewards))
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns


def collect_demonstrations(
    teacher: str | Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    episodes: int,
    seed: int,
    gamma: float,
    reward_scale: float,
    student: Any = None,
    regrets: bool = False,
    observer: Any = None,
) -> Demonstrations:
    """Run ``teacher`` (a baseline name of :func:`hislo.agents.evaluate.load_policy`, or the
    policy it loaded) for ``episodes`` episodes from seeds ``seed, seed + 1, ...``.

    Pass the loaded policy when collecting several times (DAgger rounds): loading
    ``dp-policy`` or ``certainty-equivalent`` solves the env's DP, 0.5-1 minute each time.

    A teacher that reads only the observation runs all episodes at once in one batched core
    (the same episodes as single envs, :mod:`hislo.envs.core`); one that reads the true state
    (``dp-policy``) runs them one by one in its own env.

    :param env_kwargs: the training env's kwargs (random start ages widen what is seen).
    :param gamma: PPO's discount, for the returns.
    :param reward_scale: PPO's reward factor (1 without a fixed scale).
    :param student: an SB3 model that acts while the teacher only labels what it sees (DAgger:
        the student meets the states its own mistakes lead to); None: the teacher acts.
    :param regrets: record the teacher's regret of every action (its ``label`` method, e.g.
        :meth:`~hislo.agents.dp.policies.CertaintyEquivalentPolicy.label` on a
        solution kept with action costs) for cost-sensitive cloning.
    :param observer: a :class:`~hislo.agents.belief_observation.BeliefObserver` whose entries
        the student sees (``observe_belief``): the demonstrations' observations carry them,
        and the student acts on them; the teacher reads the env's observation.
    :raises ValueError: for a student with a teacher that reads the true state, or regrets
        from a teacher that cannot price its actions.
    """
    from gymnasium.utils import seeding

    from hislo.agents.evaluate import make_env
    from hislo.agents.policies import load_policy
    from hislo.agents.sb3_policy import SB3Policy
    from hislo.envs.core import StrutMaintenanceCore
    from hislo.envs.ids import framing_of

    policy = load_policy(teacher, env_kwargs, env_id)[1] if isinstance(teacher, str) else teacher
    actor = None if student is None else SB3Policy(student, None)
    if regrets and getattr(getattr(policy, "solution", None), "post_value", None) is None:
        raise ValueError(
            f"teacher {getattr(policy, 'name', teacher)!r} does not price its actions, so it "
            "gives no regrets; use the per-shift certainty-equivalent teacher solved with "
            "keep_action_costs=True for cost-sensitive cloning (warm_start.regret_scale), or "
            "leave regret_scale unset"
        )
    if getattr(policy, "needs_env", False):
        if student is not None or observer is not None:
            raise ValueError(
                f"teacher {getattr(policy, 'name', teacher)!r} reads the true state of its own "
                "env, so it cannot label "
                "the states a student visits; use a teacher that reads the observation "
                "(certainty-equivalent) for DAgger rounds or belief entries"
            )
        env = getattr(policy, "env", None) or make_env(env_kwargs, env_id)
        cost_scale = float(env.unwrapped.config.cost_scale)
        parts = []
        for e in range(episodes):
            obs, _ = env.reset(seed=seed + e)
            parts.append(_rollout(_SingleEnv(env), obs[None], policy, None, regrets))
    else:
        core = StrutMaintenanceCore.from_kwargs(episodes, framing_of(env_id), env_id, **env_kwargs)
        rngs = [seeding.np_random(seed + i)[0] for i in range(episodes)]
        obs, _ = core.reset(np.arange(episodes), rngs)
        cost_scale = float(core.config.cost_scale)
        parts = [_rollout(core, obs, policy, actor, regrets, observer)]
    trucks = [truck for part in parts for truck in part]
    rewards = [t.rewards for t in trucks]
    return Demonstrations(
        np.concatenate([t.observations for t in trucks]).astype(np.float32),
        np.concatenate([t.labels for t in trucks]).astype(np.int64),
        np.concatenate([_discounted(r * reward_scale, gamma) for r in rewards]).astype(np.float32),
        episodes,
        sum(int(t.failed) for t in trucks),
        float(-sum(r.sum() for r in rewards) * cost_scale / episodes),
        np.concatenate([t.regrets for t in trucks]).astype(np.float32) if regrets else None,
    )


@dataclass
class _TruckEpisode:
    """One truck's episode in a rollout: what it saw, the teacher's labels (and regrets, or
    an empty array), the rewards, and whether it failed."""

    observations: np.ndarray
    labels: np.ndarray
    regrets: np.ndarray
    rewards: np.ndarray
    failed: bool


class _SingleEnv:
    """One gymnasium env behind the batched core's ``step`` (one truck's arrays), for a
    teacher that reads its env's true state."""

    def __init__(self, env: Any) -> None:
        self.env = env

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        obs, reward, term, trunc, info = self.env.step(int(actions[0]))
        return obs[None], np.array([reward]), np.array([term]), np.array([trunc]), info


def _rollout(
    stepper: Any,
    obs: np.ndarray,
    teacher: Any,
    actor: Any,
    regrets: bool = False,
    observer: Any = None,
) -> list[_TruckEpisode]:
    """Episodes of the trucks of ``stepper`` (a batched core, or :class:`_SingleEnv`) from
    their reset observations ``obs`` to their ends. ``actor`` acts when given, else the
    teacher; ``regrets``: the teacher labels with its ``label`` method; ``observer``: what is
    recorded and what the actor sees carry its entries."""
    n = len(obs)
    obs_steps, act_steps, regret_steps, reward_steps, live_steps = [], [], [], [], []
    live = np.ones(n, dtype=bool)
    failed = np.zeros(n, dtype=bool)
    memory, start = None, np.ones(n, dtype=bool)  # SB3's recurrent convention
    seen_memory = None
    while live.any():
        seen = obs
        if observer is not None:
            seen, seen_memory = observer.observe(obs, seen_memory, start)
        if regrets:
            label, regret, memory = teacher.label(obs, state=memory, episode_start=start)
            regret_steps.append(regret)
        else:
            label, memory = teacher.predict(
                obs, state=memory, episode_start=start, deterministic=True
            )
        start = np.zeros(n, dtype=bool)
        label = np.asarray(label, dtype=np.int64).reshape(n)
        acted = label if actor is None else np.asarray(actor.predict(seen)[0]).reshape(n)
        obs_steps.append(seen)
        act_steps.append(label)
        live_steps.append(live.copy())
        obs, reward, term, trunc, _ = stepper.step(np.where(live, acted, 0))
        reward_steps.append(np.where(live, reward, 0.0))
        failed |= term & live
        live &= ~(term | trunc)
    alive = np.array(live_steps)  # (steps, n): the steps each truck's episode had
    observations, labels, rewards = np.array(obs_steps), np.array(act_steps), np.array(reward_steps)
    regret_all = np.array(regret_steps) if regrets else np.zeros((len(alive), n, 0))
    return [
        _TruckEpisode(
            observations[alive[:, i], i],
            labels[alive[:, i], i],
            regret_all[alive[:, i], i],
            rewards[alive[:, i], i],
            bool(failed[i]),
        )
        for i in range(n)
    ]


def behaviour_clone(
    model: Any,
    demos: Demonstrations,
    epochs: int,
    batch_size: int = 1024,
    learning_rate: float = 1e-3,
    seed: int = 0,
    label_smoothing: float = 0.0,
    class_weighting: float = 0.0,
    regret_scale: float | None = None,
    regret_cap: float = 10_000.0,
) -> dict[str, float]:
    """Fit ``model.policy`` (SB3 PPO or MaskablePPO) to the demonstrations in place.

    :param label_smoothing: share of each target spread over all actions: a clone fitted to
        one-hot targets is almost deterministic, so PPO's own samples would rarely leave it.
    :param class_weighting: each demonstration's cross-entropy is weighted by
        ``(share of its action) ** -class_weighting`` (0: unweighted, 1: balanced): the rare
        actions (a rebuild every few thousand shifts) are the ones a clone must not miss.
    :param regret_scale: cost-sensitive cloning (money): the loss adds the student's expected
        regret, ``sum_a p(a) * min(regret(a), regret_cap) / regret_scale`` over the actions
        the env allows (``nan`` regrets are masked; MaskablePPO's odds among the rest), so a
        regret of ``regret_scale`` weighs like one nat of cross-entropy. Agreement alone
        counts every mistake alike; most of the clone's disagreements with the teacher cost it
        dollars, a few cost thousands (docs/results.md). Needs demonstrations with regrets.
    :param regret_cap: regrets above it count as it (money; an action the DP does not price
        too): the teacher prices a state it believes at the failure floor at millions, and a
        few such samples would own every clipped gradient step.

    :return: the last epoch's mean cross-entropy, value error, expected capped regret and
        the capped regret of the clone's own choices (money per step, with
        ``regret_scale``), and the share of the teacher's actions the cloned policy
        takes (deterministic), overall and per teacher action.
    :raises ValueError: for ``regret_scale`` without regrets in the demonstrations, or a
        scale or cap that is not positive and finite.
    """
    import torch

    policy = model.policy
    policy.set_training_mode(True)
    optimiser = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    obs = torch.as_tensor(demos.observations, device=policy.device)
    actions = torch.as_tensor(demos.actions, device=policy.device)
    returns = torch.as_tensor(demos.returns, device=policy.device)
    weights = _class_weights(demos.actions, class_weighting, policy.device)
    costed = (
        None
        if regret_scale is None
        else _RegretTargets(demos, regret_scale, regret_cap, policy.device)
    )
    # Adam moves a weight by about the learning rate per step: a critic starting at 0 would
    # need thousands of steps to reach returns of tens of units, so start it at their mean.
    with torch.no_grad():
        policy.value_net.bias.fill_(float(returns.mean()))
    gen = torch.Generator().manual_seed(seed)
    losses = (0.0, 0.0, 0.0)
    for _ in range(epochs):
        batches = (obs, actions, returns, weights)
        losses = _clone_epoch(policy, optimiser, batches, costed, gen, batch_size, label_smoothing)
    policy.set_training_mode(False)
    return _clone_fit(policy, obs, actions, demos.actions, losses, costed)


def _class_weights(actions: np.ndarray, class_weighting: float, device: Any) -> Any:
    """Each demonstration's cross-entropy weight, ``(share of its action) ** -weighting``,
    normalised to mean 1 (a torch tensor)."""
    import torch

    counts = np.bincount(actions, minlength=int(actions.max()) + 1)
    share = np.maximum(counts, 1) / counts.sum()
    weight_np = share[actions] ** -class_weighting
    return torch.as_tensor(weight_np / weight_np.mean(), dtype=torch.float32, device=device)


class _RegretTargets:
    """The teacher's regrets as cost-sensitive cloning reads them: capped, scaled, with the
    actions the env allows (``nan`` regrets are masked; ``inf``: allowed but not priced by the
    DP, so at the cap like any other regret above it).

    :raises ValueError: demonstrations without regrets, or a scale or cap that is not positive
        and finite.
    """

    def __init__(
        self, demos: Demonstrations, regret_scale: float, regret_cap: float, device: Any
    ) -> None:
        import torch

        if demos.regrets is None:
            raise ValueError(
                "regret_scale needs demonstrations with regrets: collect them with "
                "collect_demonstrations(..., regrets=True)"
            )
        if not 0 < regret_scale < np.inf or not 0 < regret_cap < np.inf:
            raise ValueError(
                f"`regret_scale` and `regret_cap` must be positive and finite, got "
                f"{regret_scale} and {regret_cap}"
            )
        masked = np.isnan(demos.regrets)
        self.scale = regret_scale
        self.unpriced = float(np.isinf(demos.regrets).any(axis=1).mean())
        regret_np = np.minimum(np.nan_to_num(demos.regrets, nan=0.0), regret_cap) / regret_scale
        self.allowed = torch.as_tensor(~masked, device=device)
        self.regret = torch.as_tensor(regret_np, dtype=torch.float32, device=device)


def _clone_epoch(
    policy: Any,
    optimiser: Any,
    batches: tuple[Any, Any, Any, Any],
    costed: _RegretTargets | None,
    gen: Any,
    batch_size: int,
    label_smoothing: float,
) -> tuple[float, float, float]:
    """One epoch over the demonstrations in shuffled minibatches; its mean cross-entropy,
    value error and (scaled, capped) expected regret."""
    import torch
    from torch.nn import functional

    obs, actions, returns, weights = batches
    n = len(actions)
    order = torch.randperm(n, generator=gen)
    ce_sum = value_sum = regret_sum = 0.0
    for start in range(0, n, batch_size):
        idx = order[start : start + batch_size]
        # Categorical logits are normalised log-probabilities, one column per action.
        log_p = policy.get_distribution(obs[idx]).distribution.logits
        chosen = log_p.gather(1, actions[idx, None]).squeeze(1)
        target = (1.0 - label_smoothing) * chosen + label_smoothing * log_p.mean(1)
        loss_ce = -(weights[idx] * target).mean()
        values = policy.predict_values(obs[idx])
        loss_v = functional.mse_loss(values.flatten(), returns[idx])
        loss = loss_ce + 0.5 * loss_v
        if costed is not None:
            # MaskablePPO masks what the env does not allow: the odds among the rest.
            p = torch.softmax(log_p.masked_fill(~costed.allowed[idx], -torch.inf), dim=1)
            loss_r = (p * costed.regret[idx]).sum(1).mean()
            loss = loss + loss_r
            regret_sum += loss_r.item() * len(idx)
        optimiser.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
        optimiser.step()
        ce_sum += loss_ce.item() * len(idx)
        value_sum += loss_v.item() * len(idx)
    return ce_sum / n, value_sum / n, regret_sum / n


def _clone_fit(
    policy: Any,
    obs: Any,
    actions: Any,
    teacher_actions: np.ndarray,
    losses: tuple[float, float, float],
    costed: _RegretTargets | None,
) -> dict[str, float]:
    """:func:`behaviour_clone`'s summary of the fitted policy (see its ``:return:``)."""
    import torch

    ce, value, regret_mean = losses
    with torch.no_grad():
        logits = policy.get_distribution(obs).distribution.logits
        chosen = logits.argmax(dim=1)
    hit = (chosen == actions).cpu().numpy()
    fit = {"cross_entropy": ce, "value_mse": value, "agreement": float(hit.mean())}
    if costed is not None:
        # Per step, in money, capped: the loss's term, and the regret of the clone's own
        # choices among the actions the env allows (as MaskablePPO takes them).
        fit["expected_regret"] = regret_mean * costed.scale
        own = logits.masked_fill(~costed.allowed, -torch.inf).argmax(dim=1)
        taken = costed.regret.gather(1, own[:, None]).squeeze(1).cpu().numpy()
        fit["regret_of_choice"] = float(taken.mean()) * costed.scale
        # States where the DP does not price an allowed action (at the cap above).
        fit["unpriced_share"] = costed.unpriced
    # Agreement per teacher action: the overall figure hides the rare ones.
    for a in np.unique(teacher_actions):
        fit[f"agreement_action_{a}"] = float(hit[teacher_actions == a].mean())
    return fit


__all__ = ["Demonstrations", "behaviour_clone", "collect_demonstrations"]
