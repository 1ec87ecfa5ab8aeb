"""The teacher's belief as observation entries (``observe_belief``): the same estimate the
certainty-equivalent policy acts on, in the SB3 vec env wrapper, the evaluation policy, the
warm start and a train.py run."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import numpy as np
import pytest

from hislo.agents.evaluate import ENV_ID, INTERVAL_ENV_ID, make_env, run_episodes
from hislo.envs.observation import SHOCK_SCALE_H
from tests.conftest import REPO

KWARGS = {"horizon_h": 2000}


@pytest.fixture(scope="module")
def observer():  # type: ignore[no-untyped-def]
    from hislo.agents.belief_observation import BeliefObserver
    from hislo.agents.dp import DPGrid, certainty_equivalent_policy

    return BeliefObserver(certainty_equivalent_policy(make_env(KWARGS, ENV_ID), DPGrid(n_loss=21)))


def _raw_and_wrapped(observer, n: int, horizon_h: int):  # type: ignore[no-untyped-def]
    from hislo.agents.belief_observation import BeliefObservationVecEnv
    from hislo.envs import make_sb3_vec_env

    kwargs = {"horizon_h": horizon_h, "start_age_max_h": 100}
    raw = make_sb3_vec_env(ENV_ID, n, 7, **kwargs)
    wrapped = BeliefObservationVecEnv(make_sb3_vec_env(ENV_ID, n, 7, **kwargs), observer)
    return raw, wrapped


def test_entries_are_the_teachers_estimate(observer) -> None:  # type: ignore[no-untyped-def]
    from gymnasium.utils import seeding

    from hislo.envs.core import StrutMaintenanceCore

    n = 6
    core = StrutMaintenanceCore.from_kwargs(n, framing="shift", **KWARGS)
    obs, _ = core.reset(np.arange(n), [seeding.np_random(s)[0] for s in range(n)])
    rng = np.random.default_rng(0)
    ce = observer.estimator
    memory = ce_memory = None
    start = np.ones(n, dtype=bool)
    loss_max = ce.solution.problem.loss_max
    shift_h = ce.solution.decision_hours
    seen_second = False
    for _ in range(150):
        out, memory = observer.observe(obs, memory, start)
        (_, loss, _, oldest, second), ce_memory = ce.estimate(obs, ce_memory, start)
        start[:] = False
        assert out.dtype == np.float32 and out.shape == (n, obs.shape[1] + observer.size)
        assert (out >= 0).all() and (out <= 1).all()
        np.testing.assert_array_equal(out[:, : obs.shape[1]], obs)
        np.testing.assert_allclose(out[:, -3], np.clip(loss / loss_max, 0, 1), rtol=1e-6)
        for col, ages in ((-2, oldest), (-1, second)):
            expect = np.clip(np.where(ages >= 0, (ages + 1) * shift_h / SHOCK_SCALE_H, 0), 0, 1)
            np.testing.assert_allclose(out[:, col], expect, rtol=1e-6)
        seen_second |= bool((second >= 0).any())
        # Mostly operate, so shocks stay pending for a while; now and then SM or CM.
        actions = rng.choice(3, size=n, p=[0.9, 0.05, 0.05])
        actions[(actions == 2) & (core.action_masks()[:, 2] == 0)] = 0
        obs, *_ = core.step(actions)
    assert seen_second, "no second pending shock in the stream: the test saw too little"


def test_vec_env_wrapper_keeps_one_memory_per_episode(observer) -> None:  # type: ignore[no-untyped-def]
    n, horizon = 3, 120  # 15 shifts an episode: several auto-resets
    raw, wrapped = _raw_and_wrapped(observer, n, horizon)
    size = raw.observation_space.shape[0] + observer.size
    assert wrapped.observation_space.shape == (size,)
    obs_raw = raw.reset()
    obs = wrapped.reset()
    # Reference: one observer per truck, restarted at each of its episodes.
    memories = [None] * n
    starts = np.ones(n, dtype=bool)
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(60):
        for i in range(n):
            ref, memories[i] = observer.observe(obs_raw[i : i + 1], memories[i], starts[i : i + 1])
            np.testing.assert_array_equal(obs[i], ref[0])
        starts[:] = False
        actions = rng.integers(0, 2, size=n)
        raw.step_async(actions)
        wrapped.step_async(actions)
        obs_raw, r_raw, d_raw, info_raw = raw.step_wait()
        obs, r, d, info = wrapped.step_wait()
        np.testing.assert_array_equal(r, r_raw)
        np.testing.assert_array_equal(d, d_raw)
        for i in np.flatnonzero(d):
            ends += 1
            last, _ = observer.observe(
                info_raw[i]["terminal_observation"][None], copy.deepcopy(memories[i])
            )
            np.testing.assert_array_equal(info[i]["terminal_observation"], last[0])
            memories[i], starts[i] = None, True
    assert ends >= n * 2


class _RecordingModel:
    """A stand-in for an SB3 model: records what it is shown, operates unless told by a rule
    (SM every fifth call), so episodes carry services and shocks."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def predict(self, obs, deterministic=True):  # type: ignore[no-untyped-def]
        obs = np.atleast_2d(obs)
        self.seen.append(obs.copy())
        action = np.full(len(obs), 1 if len(self.seen) % 5 == 0 else 0)
        return action, None


def test_sb3_policy_sees_what_training_saw_over_whole_episodes(observer) -> None:  # type: ignore[no-untyped-def]
    """What an evaluation shows the model (SB3Policy threading its memory through
    run_episodes) equals what the training wrapper shows it, step by step."""
    from hislo.agents.sb3_policy import SB3Policy

    kwargs = {"horizon_h": 400}
    evaluated = _RecordingModel()
    run_episodes(ENV_ID, kwargs, SB3Policy(evaluated, None, observer=observer), [11])
    trained = _RecordingModel()
    from hislo.agents.belief_observation import BeliefObservationVecEnv
    from hislo.envs import make_sb3_vec_env

    venv = BeliefObservationVecEnv(make_sb3_vec_env(ENV_ID, 1, 11, **kwargs), observer)
    obs = venv.reset()
    for _ in range(len(evaluated.seen)):
        action, _ = trained.predict(obs)
        venv.step_async(action)
        obs, _, done, _ = venv.step_wait()
    assert done[0], "the recorded episode should end where the evaluated one did"
    assert len(evaluated.seen) == 50  # 400 h in 8-hour shifts
    np.testing.assert_array_equal(np.concatenate(evaluated.seen), np.concatenate(trained.seen))
    # The memory mattered: an estimate from each reading alone would differ somewhere.
    alone = np.concatenate(
        [observer.observe(o[:, :-3], None, np.ones(1, dtype=bool))[0] for o in trained.seen]
    )
    assert not np.array_equal(alone, np.concatenate(trained.seen))


def test_belief_entries_refuse_what_they_cannot_read() -> None:
    from pydantic import ValidationError

    from hislo.agents.belief_observation import BeliefObserver, belief_observer
    from hislo.agents.ppo_config import PPOConfig

    with pytest.raises(ValidationError, match="observe_belief"):
        PPOConfig(env_id=INTERVAL_ENV_ID, observe_belief=True)
    with pytest.raises(ValidationError, match="teacher 'optimal'"):
        PPOConfig(observe_belief=True, normalize=False, warm_start={"teacher": "optimal"})
    with pytest.raises(ValidationError, match=r"move \['horizon_h'\] to env_kwargs"):
        PPOConfig(observe_belief=True, train_env_kwargs={"horizon_h": 800})
    PPOConfig(observe_belief=True, train_env_kwargs={"start_age_max_h": 800})
    with pytest.raises(ValueError, match="per-shift"):
        belief_observer(INTERVAL_ENV_ID, {"horizon_h": 2000})
    with pytest.raises(ValueError, match="per-shift"):
        BeliefObserver(object())  # type: ignore[arg-type]


BELIEF_SMOKE = """name: belief-smoke
env_id: hislo.envs:hislo/StrutMaintenance-v0
env_kwargs: {horizon_h: 400, observe_trend: true}
algo: maskable_ppo
observe_belief: true
normalize: false
reward_scale: 0.01
warm_start: {teacher: certainty-equivalent, episodes: 2, epochs: 2, dagger_rounds: 1,
             regret_scale: 1000.0}
n_envs: 2
n_timesteps: 512
n_steps: 128
batch_size: 128
n_epochs: 1
eval_freq: 256
eval_episodes: 1
checkpoint_freq: 512
compare_episodes: 2
"""


@pytest.mark.slow
def test_a_run_with_belief_entries_trains_clones_and_evaluates(tmp_path) -> None:
    from sb3_contrib import MaskablePPO

    from hislo.agents.belief_observation import BeliefObserver
    from hislo.agents.sb3_policy import load_sb3_policy
    from hislo.sims.errors import HisloInputError

    cfg = tmp_path / "belief.yaml"
    cfg.write_text(BELIEF_SMOKE)
    run_dir = tmp_path / "run"
    res = subprocess.run(
        [sys.executable, str(REPO / "train.py"), "--config", str(cfg), "--run-dir", str(run_dir)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    # The env's 8 entries (6 + the trend's 2) and the belief's 3, in both saved models.
    for name in ("bc_model.zip", "best_model.zip"):
        assert MaskablePPO.load(run_dir / name, device="cpu").observation_space.shape == (11,)
    _, policy = load_sb3_policy(run_dir)
    assert isinstance(policy.observer, BeliefObserver)
    # A checkpoint finds its run's config above checkpoints/.
    checkpoint = next((run_dir / "checkpoints").glob("*.zip"))
    assert isinstance(load_sb3_policy(checkpoint)[1].observer, BeliefObserver)
    # A model whose belief came from another DP model is refused, naming both digests.
    record = run_dir / "belief.json"
    assert json.loads(record.read_text())["dp_fingerprint"] == policy.observer.fingerprint
    record.write_text(json.dumps({"dp_fingerprint": "0" * 64}))
    with pytest.raises(HisloInputError, match="another DP model"):
        load_sb3_policy(run_dir)
    report = json.loads((run_dir / "comparison" / "report.json").read_text())
    assert "behaviour clone (before PPO)" in report["policies"]
    warm = json.loads((run_dir / "warm_start.json").read_text())
    assert warm["rounds"][1]["acted"] == "clone"


def test_the_belief_is_the_teachers_estimate_kind() -> None:
    from hislo.agents.belief_observation import belief_teacher
    from hislo.agents.dp import CARRIED
    from hislo.agents.ppo_config import PPOConfig

    assert belief_teacher({"warm_start": {"teacher": CARRIED}}) == CARRIED
    assert belief_teacher({"warm_start": None}) == "certainty-equivalent"
    assert belief_teacher({}) == "certainty-equivalent"
    cfg = PPOConfig(normalize=False, warm_start={"teacher": CARRIED})
    assert belief_teacher(cfg) == CARRIED
    assert belief_teacher(PPOConfig(normalize=False)) == "certainty-equivalent"


def test_entries_ignore_the_hidden_state_under_the_same_observations(observer) -> None:  # type: ignore[no-untyped-def]
    """The wrapper's entries are a function of the observations alone: a vec env whose
    observations are the real env's but whose infos carry other hidden numbers (true PI, age,
    shocks, every cost term) gives the same entries, step for step."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from hislo.agents.belief_observation import BeliefObservationVecEnv

    class Scrambled(VecEnvWrapper):  # type: ignore[misc]
        """The same observations and ends; every info number but the terminal observation
        replaced by noise."""

        def __init__(self, venv) -> None:  # type: ignore[no-untyped-def]
            super().__init__(venv)
            self.rng = np.random.default_rng(99)

        def reset(self):  # type: ignore[no-untyped-def]
            return self.venv.reset()

        def step_wait(self):  # type: ignore[no-untyped-def]
            obs, rewards, dones, infos = self.venv.step_wait()
            for info in infos:
                for key, value in list(info.items()):
                    if key != "terminal_observation" and isinstance(value, float | int):
                        info[key] = type(value)(self.rng.uniform(0, 10))
            return obs, rewards, dones, infos

    _, honest = _raw_and_wrapped(observer, 4, 600)
    raw_b, _ = _raw_and_wrapped(observer, 4, 600)
    scrambled = BeliefObservationVecEnv(Scrambled(raw_b), observer)
    a, b = honest.reset(), scrambled.reset()
    rng = np.random.default_rng(3)
    ended = 0
    for _ in range(120):
        assert np.array_equal(a, b)
        actions = rng.integers(0, 4, size=4)
        a, _, done_a, info_a = honest.step(actions)
        b, _, done_b, info_b = scrambled.step(actions)
        assert np.array_equal(done_a, done_b)
        for i in np.flatnonzero(done_a):
            ended += 1
            assert np.array_equal(
                info_a[i]["terminal_observation"], info_b[i]["terminal_observation"]
            )
    assert ended > 0
