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
    """What a teacher did: observations ``(n, obs)``, actions ``(n,)`` and the discounted,
    scaled returns that followed each step ``(n,)``."""

    observations: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    episodes: int
    failures: int


def collect_demonstrations(
    teacher: str,
    env_id: str,
    env_kwargs: dict[str, Any],
    episodes: int,
    seed: int,
    gamma: float,
    reward_scale: float,
) -> Demonstrations:
    """Run ``teacher`` (a baseline name of :func:`hislo.agents.evaluate.load_policy`) for
    ``episodes`` episodes from seeds ``seed, seed + 1, ...``.

    :param env_kwargs: the training env's kwargs (random start ages widen what is seen).
    :param gamma: PPO's discount, for the returns.
    :param reward_scale: PPO's reward factor (1 without a fixed scale).
    """
    from hislo.agents.evaluate import load_policy, make_env

    _, policy = load_policy(teacher, env_kwargs, env_id)
    env = getattr(policy, "env", None) or make_env(env_kwargs, env_id)
    obs_all, act_all, ret_all = [], [], []
    failures = 0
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
            rewards.append(float(reward) * reward_scale)
            done = bool(term or trunc)
            failures += int(term)
        returns = np.zeros(len(rewards))
        running = 0.0
        for t in range(len(rewards) - 1, -1, -1):
            running = rewards[t] + gamma * running
            returns[t] = running
        ret_all.append(returns)
    return Demonstrations(
        np.asarray(obs_all, dtype=np.float32),
        np.asarray(act_all, dtype=np.int64),
        np.concatenate(ret_all).astype(np.float32),
        episodes,
        failures,
    )


def behaviour_clone(
    model: Any,
    demos: Demonstrations,
    epochs: int,
    batch_size: int = 1024,
    learning_rate: float = 1e-3,
    seed: int = 0,
    label_smoothing: float = 0.0,
) -> dict[str, float]:
    """Fit ``model.policy`` (SB3 PPO or MaskablePPO) to the demonstrations in place.

    :param label_smoothing: share of each target spread over all actions: a clone fitted to
        one-hot targets is almost deterministic, so PPO's own samples would rarely leave it.

    :return: the last epoch's mean cross-entropy, value error, and the share of the teacher's
        actions the cloned policy takes (deterministic), for the log.
    """
    import torch
    from torch.nn import functional

    policy = model.policy
    policy.set_training_mode(True)
    optimiser = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    obs = torch.as_tensor(demos.observations, device=policy.device)
    actions = torch.as_tensor(demos.actions, device=policy.device)
    returns = torch.as_tensor(demos.returns, device=policy.device)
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
            loss_ce = -((1.0 - label_smoothing) * chosen + label_smoothing * log_p.mean(1)).mean()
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
    agreement = float((chosen == actions).float().mean())
    return {"cross_entropy": ce, "value_mse": value, "agreement": agreement}


__all__ = ["Demonstrations", "behaviour_clone", "collect_demonstrations"]
