"""Behaviour cloning as a warm start for PPO: imitate a teacher policy, then let PPO train on.

The teacher acts in the training env (random start ages included) and records what the
student will see: the observation, the teacher's action, and the discounted return that
followed (scaled as PPO's rewards are). The student's actor learns the actions by cross-entropy
and its critic the returns by squared error, so PPO's first updates start from a policy that
already keeps the struts alive and a value function that prices it, rather than from failures.

The teacher may read what the student cannot (``optimal`` reads the true PI); the student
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

    def merged(self, other: Demonstrations) -> Demonstrations:
        """Both sets of demonstrations (DAgger aggregates every round's)."""
        return Demonstrations(
            np.concatenate([self.observations, other.observations]),
            np.concatenate([self.actions, other.actions]),
            np.concatenate([self.returns, other.returns]),
            self.episodes + other.episodes,
            self.failures + other.failures,
            float("nan"),
        )


def _discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    returns = np.zeros(len(rewards))
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns


def collect_demonstrations(
    teacher: str,
    env_id: str,
    env_kwargs: dict[str, Any],
    episodes: int,
    seed: int,
    gamma: float,
    reward_scale: float,
    student: Any = None,
) -> Demonstrations:
    """Run ``teacher`` (a baseline name of :func:`hislo.agents.evaluate.load_policy`) for
    ``episodes`` episodes from seeds ``seed, seed + 1, ...``.

    A teacher that reads only the observation runs all episodes at once in one batched core
    (the same episodes as single envs, :mod:`hislo.envs.core`); one that reads the true state
    (``optimal``) runs them one by one in its own env.

    :param env_kwargs: the training env's kwargs (random start ages widen what is seen).
    :param gamma: PPO's discount, for the returns.
    :param reward_scale: PPO's reward factor (1 without a fixed scale).
    :param student: an SB3 model that acts while the teacher only labels what it sees (DAgger:
        the student meets the states its own mistakes lead to); None: the teacher acts.
    :raises ValueError: for a student with a teacher that reads the true state.
    """
    from hislo.agents.evaluate import load_policy, make_env

    _, policy = load_policy(teacher, env_kwargs, env_id)
    if not getattr(policy, "needs_env", False):
        return _collect_batched(
            policy, env_id, env_kwargs, episodes, seed, gamma, reward_scale, student
        )
    if student is not None:
        raise ValueError(
            f"teacher {teacher!r} reads the true state of its own env, so it cannot label the "
            "states a student visits; use a teacher that reads the observation "
            "(certainty-equivalent) for DAgger rounds"
        )
    env = getattr(policy, "env", None) or make_env(env_kwargs, env_id)
    obs_all, act_all, ret_all = [], [], []
    failures, cost = 0, 0.0
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        rewards: list[float] = []
        done = False
        memory, start = None, np.ones(1, dtype=bool)  # SB3's recurrent convention
        while not done:
            action, memory = policy.predict(
                obs, state=memory, episode_start=start, deterministic=True
            )
            start = np.zeros(1, dtype=bool)
            a = int(np.asarray(action).item())
            obs_all.append(obs)
            act_all.append(a)
            obs, reward, term, trunc, _ = env.step(a)
            rewards.append(float(reward))
            done = bool(term or trunc)
            failures += int(term)
        cost -= sum(rewards) * env.unwrapped.cost_scale
        ret_all.append(_discounted(np.asarray(rewards) * reward_scale, gamma))
    return Demonstrations(
        np.asarray(obs_all, dtype=np.float32),
        np.asarray(act_all, dtype=np.int64),
        np.concatenate(ret_all).astype(np.float32),
        episodes,
        failures,
        cost / episodes,
    )


def _collect_batched(
    teacher: Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    episodes: int,
    seed: int,
    gamma: float,
    reward_scale: float,
    student: Any,
) -> Demonstrations:
    from gymnasium.utils import seeding

    from hislo.agents.sb3_policy import SB3Policy
    from hislo.envs.core import StrutMaintenanceCore
    from hislo.envs.vector import framing_of

    n = episodes
    core = StrutMaintenanceCore(n, framing=framing_of(env_id), **env_kwargs)
    obs, _ = core.reset(np.arange(n), [seeding.np_random(seed + i)[0] for i in range(n)])
    actor = None if student is None else SB3Policy(student, None)
    obs_steps, act_steps, reward_steps, live_steps = [], [], [], []
    live = np.ones(n, dtype=bool)
    failed = np.zeros(n, dtype=bool)
    memory, start = None, np.ones(n, dtype=bool)
    while live.any():
        label, memory = teacher.predict(obs, state=memory, episode_start=start)
        start = np.zeros(n, dtype=bool)
        label = np.asarray(label, dtype=np.int64).reshape(n)
        acted = label if actor is None else np.asarray(actor.predict(obs)[0]).reshape(n)
        obs_steps.append(obs)
        act_steps.append(label)
        live_steps.append(live.copy())
        obs, reward, term, trunc, _ = core.step(np.where(live, acted, 0))
        reward_steps.append(np.where(live, reward, 0.0))
        failed |= term & live
        live &= ~(term | trunc)
    alive = np.array(live_steps)  # (steps, n): the steps each truck's episode had
    rewards = np.array(reward_steps)
    obs_all = np.array(obs_steps).transpose(1, 0, 2)[alive.T]  # truck by truck, in time order
    act_all = np.array(act_steps).T[alive.T]
    returns = np.concatenate(
        [_discounted(rewards[alive[:, i], i] * reward_scale, gamma) for i in range(n)]
    )
    return Demonstrations(
        obs_all.astype(np.float32),
        act_all,
        returns.astype(np.float32),
        n,
        int(failed.sum()),
        float(-rewards.sum() * core.cost_scale / n),
    )


def behaviour_clone(
    model: Any,
    demos: Demonstrations,
    epochs: int,
    batch_size: int = 1024,
    learning_rate: float = 1e-3,
    seed: int = 0,
    label_smoothing: float = 0.0,
    class_weighting: float = 0.0,
) -> dict[str, float]:
    """Fit ``model.policy`` (SB3 PPO or MaskablePPO) to the demonstrations in place.

    :param label_smoothing: share of each target spread over all actions: a clone fitted to
        one-hot targets is almost deterministic, so PPO's own samples would rarely leave it.
    :param class_weighting: each demonstration's cross-entropy is weighted by
        ``(share of its action) ** -class_weighting`` (0: unweighted, 1: balanced): the rare
        actions (a rebuild every few thousand shifts) are the ones a clone must not miss.

    :return: the last epoch's mean cross-entropy, value error, and the share of the teacher's
        actions the cloned policy takes (deterministic), overall and per teacher action.
    """
    import torch
    from torch.nn import functional

    policy = model.policy
    policy.set_training_mode(True)
    optimiser = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    obs = torch.as_tensor(demos.observations, device=policy.device)
    actions = torch.as_tensor(demos.actions, device=policy.device)
    returns = torch.as_tensor(demos.returns, device=policy.device)
    counts = np.bincount(demos.actions, minlength=int(demos.actions.max()) + 1)
    share = np.maximum(counts, 1) / counts.sum()
    weight_np = share[demos.actions] ** -class_weighting
    weights = torch.as_tensor(weight_np / weight_np.mean(), dtype=torch.float32)
    # Adam moves a weight by about the learning rate per step: a critic starting at 0 would
    # need thousands of steps to reach returns of tens of units, so start it at their mean.
    with torch.no_grad():
        policy.value_net.bias.fill_(float(returns.mean()))
    gen = torch.Generator().manual_seed(seed)
    n = len(actions)
    ce = value = 0.0
    for _ in range(epochs):
        order = torch.randperm(n, generator=gen)
        ce_sum = value_sum = 0.0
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
            optimiser.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
            optimiser.step()
            ce_sum += loss_ce.item() * len(idx)
            value_sum += loss_v.item() * len(idx)
        ce, value = ce_sum / n, value_sum / n
    policy.set_training_mode(False)
    with torch.no_grad():
        chosen = policy.get_distribution(obs).distribution.probs.argmax(dim=1)
    hit = (chosen == actions).cpu().numpy()
    fit = {"cross_entropy": ce, "value_mse": value, "agreement": float(hit.mean())}
    # Agreement per teacher action: the overall figure hides the rare ones.
    for a in np.unique(demos.actions):
        fit[f"agreement_action_{a}"] = float(hit[demos.actions == a].mean())
    return fit


__all__ = ["Demonstrations", "behaviour_clone", "collect_demonstrations"]
