"""train.py smoke test (TensorBoard events, a model that loads and acts, resume keeps the step
counter, a mistyped key fails with its name) and the evaluation's determinism."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import REPO

SMOKE = """name: smoke
env_id: {env_id}
env_kwargs: {{horizon_h: 400}}
n_envs: 2
n_timesteps: 2048
n_steps: 256
batch_size: 128
n_epochs: 1
eval_freq: 1024
eval_episodes: 1
checkpoint_freq: 1024
compare_episodes: 2
"""


def train(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(REPO / "train.py"), *args],
        capture_output=True,
        text=True,
        check=check,
        timeout=600,
        cwd=REPO,
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    "env_id",
    ["hislo.envs:hislo/StrutMaintenanceInterval-v0", "hislo.envs:hislo/StrutMaintenance-v0"],
)
def test_training_smoke_and_resume(tmp_path, env_id) -> None:
    """The main job end to end on each framing; resumed on the per-shift one (a resume reads
    the run directory the same way whatever the env)."""
    from stable_baselines3 import PPO

    cfg = tmp_path / "smoke.yaml"
    cfg.write_text(SMOKE.format(env_id=env_id))
    run_dir = tmp_path / "run"
    res = train("--config", str(cfg), "--run-dir", str(run_dir))
    assert "paired episodes" in res.stdout
    events = list(run_dir.glob("ppo_*/events.out.tfevents.*"))
    assert events
    # The resolved hyperparameters reach TensorBoard's HParams plugin.
    assert any(b"_hparams_/session_start_info" in e.read_bytes() for e in events)
    for name in ("best_model.zip", "vecnormalize.pkl", "config.yaml", "command.txt"):
        assert (run_dir / name).exists(), name
    page = (run_dir / "report.html").read_text()  # the run's page: its curve and comparison
    assert 'id="fig-training"' in page and 'id="fig-headline"' in page
    report = json.loads((run_dir / "comparison" / "report.json").read_text())
    assert "fixed-sm-40" in report["policies"] and "paired_vs_fixed_sm_40" in report
    model = PPO.load(run_dir / "best_model.zip", device="cpu")
    action, _ = model.predict(model.observation_space.sample(), deterministic=True)
    assert model.action_space.contains(int(action))
    if "Interval" not in env_id:
        train("--config", str(cfg), "--resume", str(run_dir), "--total-timesteps", "3072")
        steps = [int(p.stem.split("_")[1]) for p in (run_dir / "checkpoints").glob("ppo_*.zip")]
        assert max(steps) == 3072 and 2048 in steps
    check_model_travels_with_its_statistics(run_dir)
    check_evaluate_reads_the_run(tmp_path, run_dir, env_id)


def check_model_travels_with_its_statistics(run_dir) -> None:  # type: ignore[no-untyped-def]
    import pickle

    from hislo.agents.sb3_policy import load_sb3_policy, stats_for

    assert stats_for(run_dir / "best_model.zip").name == "best_vecnormalize.pkl"
    with open(run_dir / "best_vecnormalize.pkl", "rb") as fh:
        best_stats = pickle.load(fh)
    _, policy = load_sb3_policy(run_dir)
    assert (policy.obs_rms.mean == best_stats.obs_rms.mean).all()  # type: ignore[attr-defined]


def check_evaluate_reads_the_run(tmp_path, run_dir, env_id) -> None:  # type: ignore[no-untyped-def]
    from tests.test_cli import run

    report = json.loads(
        run(
            "evaluate",
            "--policy",
            str(run_dir),
            "--episodes",
            "2",
            "--out",
            str(tmp_path / "eval-run"),
            "--json",
        ).stdout
    )
    assert report["env_id"] == env_id and report["env_kwargs"] == {"horizon_h": 400}
    other = next(
        i
        for i in ("hislo/StrutMaintenance-v0", "hislo/StrutMaintenanceInterval-v0")
        if not env_id.endswith(i)
    )
    bad = run(
        "evaluate",
        "--policy",
        str(run_dir),
        "--env-id",
        other,
        "--episodes",
        "2",
        "--out",
        str(tmp_path / "eval-bad"),
        check=False,
    )
    assert bad.returncode == 2 and "was trained on" in bad.stderr and other in bad.stderr
    short = env_id.split(":", 1)[1]  # the id the README names, without the prefix
    ok = run(
        "evaluate",
        "--policy",
        str(run_dir),
        "--env-id",
        short,
        "--episodes",
        "2",
        "--out",
        str(tmp_path / "eval-short"),
        check=False,
    )
    assert ok.returncode == 0, ok.stderr


def test_mistyped_config_key_fails_naming_it(tmp_path) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("n_timestep: 100\n")
    res = train("--config", str(cfg), check=False)
    assert res.returncode == 2 and "`n_timestep`" in res.stderr


def test_shipped_configs_validate() -> None:
    from hislo.agents.ppo_config import load_ppo_config

    for name in ("ppo.yaml", "ppo-shift.yaml", "ppo-shift-masked.yaml"):
        cfg = load_ppo_config(REPO / "configs" / name)
        assert cfg.n_timesteps > 0 and cfg.compare_episodes == 30


def test_evaluation_is_deterministic_under_a_seed() -> None:
    from hislo.agents.baselines import do_nothing, fixed_sm_40
    from hislo.agents.evaluate import evaluate

    policies = {"fixed-sm-40": fixed_sm_40(), "do-nothing": do_nothing()}
    one, _ = evaluate(policies, 3, 5, {"horizon_h": 400})
    two, _ = evaluate(policies, 3, 5, {"horizon_h": 400})
    assert one == two
    paired = one["paired_vs_fixed_sm_40"]["do-nothing"]["total_cost"]
    assert paired["mean_difference"] > 0  # letting struts fail costs more


def test_hislo_evaluate_json_and_files(tmp_path) -> None:
    from tests.test_cli import run

    env = tmp_path / "env.yaml"
    env.write_text("horizon_h: 400\n")
    out = tmp_path / "eval"
    report = json.loads(
        run(
            "evaluate",
            "--baseline",
            "fixed-sm-40",
            "do-nothing",
            "--episodes",
            "3",
            "--env-config",
            str(env),
            "--out",
            str(out),
            "--json",
        ).stdout
    )
    cost = report["policies"]["do-nothing"]["total_cost"]
    assert set(cost) == {"mean", "ci95"} and len(cost["ci95"]) == 2
    assert set(report["policies"]["fixed-sm-40"]) >= {
        "mean_rms",
        "mean_aw",
        "mean_a8",
        "mean_vdv",
        "days_vdv_above_action",
        "n_sm",
        "n_cm",
        "n_rebuild",
        "downtime_h",
    }
    assert "do-nothing" in report["paired_vs_fixed_sm_40"]
    for name in ("report.json", "report.md", "distributions.png", "episode.png"):
        assert (out / name).exists(), name
    bad = run(
        "evaluate",
        "--policy",
        str(tmp_path / "nothing.zip"),
        "--episodes",
        "2",
        "--out",
        str(tmp_path / "x"),
        check=False,
    )
    assert bad.returncode == 2 and "no trained model here" in bad.stderr


def test_evaluate_on_the_untouched_test_episodes(tmp_path) -> None:
    """--episode-set test: seeds 900000-900099 whatever --seed says, and the report says so."""
    from hislo.agents.paired import DEVELOPMENT_EPISODES, DEVELOPMENT_SEED, TEST_EPISODES, TEST_SEED
    from tests.test_cli import run

    env = tmp_path / "env.yaml"
    env.write_text("horizon_h: 200\n")
    report = json.loads(
        run(
            "evaluate", "--baseline", "fixed-sm-40", "--episode-set", "test", "--seed", "5",
            "--env-config", str(env), "--out", str(tmp_path / "test"), "--json",
        ).stdout
    )  # fmt: skip
    assert (report["seed"], report["episodes"]) == (TEST_SEED, TEST_EPISODES)
    assert report["episode_set"] == "test"
    development = range(DEVELOPMENT_SEED, DEVELOPMENT_SEED + DEVELOPMENT_EPISODES)
    assert not set(development) & set(range(TEST_SEED, TEST_SEED + TEST_EPISODES))


def test_tuned_fixed_reads_the_env_horizon() -> None:
    from hislo.agents.baselines import tune_fixed

    policy, table = tune_fixed(
        {"horizon_h": 400}, episodes=2, sm_grid_h=(40,), rebuild_grid_y=(None,)
    )
    assert policy.horizon_h == 400 and len(table) == 1  # type: ignore[attr-defined]


def test_every_evaluation_runs_the_same_episodes_from_the_start(tmp_path) -> None:
    """A policy that does not change scores the same at every evaluation (the episodes are
    reseeded each time), and the first evaluation comes before PPO's first step."""
    import numpy as np
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from hislo.agents.callbacks import PairedEvalCallback
    from hislo.envs import make_sb3_vec_env

    env_id = "hislo.envs:hislo/StrutMaintenance-v0"
    env = VecMonitor(make_sb3_vec_env(env_id, 2, 0, horizon_h=400))
    eval_env = VecMonitor(make_sb3_vec_env(env_id, 2, 10_000, horizon_h=400))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, learning_rate=0.0)
    callback = PairedEvalCallback(
        eval_env, 10_000, eval_freq=64, n_eval_episodes=2, log_path=str(tmp_path), verbose=0
    )
    model.learn(total_timesteps=256, callback=callback)
    log = np.load(tmp_path / "evaluations.npz")
    assert log["timesteps"][0] == 0 and len(log["timesteps"]) >= 3
    assert np.all(log["results"] == log["results"][0])


def test_evaluations_of_a_maskable_model_use_its_masks(tmp_path) -> None:
    """A MaskablePPO model that would take CM with nothing pending if asked unmasked never does
    in the training's evaluations (it never does in training or in the comparison)."""
    import numpy as np
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

    from hislo.agents.callbacks import PairedEvalCallback
    from hislo.envs import make_sb3_vec_env
    from hislo.envs.observation import maintenance_action_masks
    from hislo.sims.ageing.process import Maintenance

    class RecordActions(VecEnvWrapper):  # type: ignore[misc]
        def __init__(self, venv) -> None:  # type: ignore[no-untyped-def]
            super().__init__(venv)
            self.masked_taken = 0
            self.taken = 0

        def reset(self):  # type: ignore[no-untyped-def]
            self.obs = self.venv.reset()
            return self.obs

        def step_async(self, actions) -> None:  # type: ignore[no-untyped-def]
            masks = maintenance_action_masks(self.obs)
            self.masked_taken += int((~masks[np.arange(len(actions)), actions]).sum())
            self.taken += len(actions)
            self.venv.step_async(actions)

        def step_wait(self):  # type: ignore[no-untyped-def]
            self.obs, *rest = self.venv.step_wait()
            return (self.obs, *rest)

    env_id = "hislo.envs:hislo/StrutMaintenance-v0"
    env = RecordActions(VecMonitor(make_sb3_vec_env(env_id, 2, 0, horizon_h=400)))
    eval_env = RecordActions(VecMonitor(make_sb3_vec_env(env_id, 2, 10_000, horizon_h=400)))
    model = MaskablePPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, learning_rate=0.0)
    with torch.no_grad():  # CM's logit far above the others: unmasked, always CM
        model.policy.action_net.bias[int(Maintenance.CM)] = 100.0
    callback = PairedEvalCallback(
        eval_env, 10_000, eval_freq=64, n_eval_episodes=2, log_path=str(tmp_path), verbose=0
    )
    model.learn(total_timesteps=128, callback=callback)
    assert eval_env.taken >= 100 and eval_env.masked_taken == 0


def test_a_resumed_evaluation_keeps_the_history_and_the_best(tmp_path) -> None:
    """After a resume the evaluations go on in the same file, and ``best_model.zip`` is
    replaced only by a model better than every earlier evaluation (SB3's EvalCallback alone
    would crown the first evaluation after the resume)."""
    import numpy as np
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from hislo.agents.callbacks import PairedEvalCallback
    from hislo.envs import make_sb3_vec_env

    env_id = "hislo.envs:hislo/StrutMaintenance-v0"
    env = VecMonitor(make_sb3_vec_env(env_id, 2, 0, horizon_h=400))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, learning_rate=0.0)

    def evaluations(steps: int) -> None:
        eval_env = VecMonitor(make_sb3_vec_env(env_id, 2, 10_000, horizon_h=400))
        callback = PairedEvalCallback(
            eval_env,
            10_000,
            eval_freq=32,  # calls of 2 envs: every 64 steps
            n_eval_episodes=2,
            log_path=str(tmp_path),
            best_model_save_path=str(tmp_path),
            verbose=0,
        )
        model.learn(total_timesteps=steps, callback=callback, reset_num_timesteps=False)

    evaluations(128)
    first = np.load(tmp_path / "evaluations.npz")
    assert (tmp_path / "best_model.zip").exists()
    # A forged history: the kept evaluations far worse than this policy, and one past the
    # checkpoint (a crash before the next one) better than it; that row goes, its score stays
    # the best, so no evaluation after the resume may replace best_model.zip.
    np.savez(
        tmp_path / "evaluations.npz",
        timesteps=[*first["timesteps"], 160],
        results=np.vstack([np.full_like(first["results"], -1e9), np.zeros((1, 2))]),
        ep_lengths=np.vstack([first["ep_lengths"], first["ep_lengths"][-1:]]),
    )
    (tmp_path / "best_model.zip").unlink()
    evaluations(128)  # resumed: the step counter goes on from 128
    log = np.load(tmp_path / "evaluations.npz")
    assert list(log["timesteps"]) == [*first["timesteps"], 192, 256]
    assert not (tmp_path / "best_model.zip").exists()  # none beat the earlier best


def test_critic_warmup_moves_the_critic_and_not_the_actor() -> None:
    """Within the warm-up only the value function learns; after it the actor does too."""
    import torch
    from stable_baselines3 import PPO

    from hislo.agents.callbacks import CriticWarmup
    from hislo.envs import make_sb3_vec_env

    env = make_sb3_vec_env("hislo.envs:hislo/StrutMaintenance-v0", 2, 0, horizon_h=400)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=2, learning_rate=1e-3)

    def snapshot() -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        p = model.policy
        actor = [*p.mlp_extractor.policy_net.parameters(), *p.action_net.parameters()]
        critic = [*p.mlp_extractor.value_net.parameters(), *p.value_net.parameters()]
        return [a.detach().clone() for a in actor], [c.detach().clone() for c in critic]

    def moved(before: list[torch.Tensor], after: list[torch.Tensor]) -> bool:
        return any(not torch.equal(b, a) for b, a in zip(before, after, strict=True))

    warmup = CriticWarmup(256)
    actor0, critic0 = snapshot()
    model.learn(total_timesteps=256, callback=warmup)
    actor1, critic1 = snapshot()
    assert not moved(actor0, actor1) and moved(critic0, critic1)
    model.learn(total_timesteps=256, callback=warmup, reset_num_timesteps=False)
    actor2, _ = snapshot()
    assert moved(actor1, actor2) and not warmup.frozen


def test_vec_env_switch_picks_the_batched_core_with_the_same_numbers(train_script) -> None:
    import numpy as np
    from stable_baselines3.common.vec_env import DummyVecEnv

    from hislo.agents.ppo_config import PPOConfig
    from hislo.envs.sb3_vec_env import StrutMaintenanceSB3VecEnv

    script = train_script
    made = {}
    for vec_env in ("batched", "dummy"):
        cfg = PPOConfig(
            vec_env=vec_env,
            n_envs=3,
            eval_episodes=2,
            normalize=False,
            env_kwargs={"horizon_h": 400},
            train_env_kwargs={"start_age_max_h": 200},
        )
        env, eval_env = script.make_envs(cfg, None)
        made[vec_env] = (env, eval_env)
    batched, dummy = made["batched"][0], made["dummy"][0]
    assert isinstance(batched.unwrapped, StrutMaintenanceSB3VecEnv)
    assert isinstance(dummy.unwrapped, DummyVecEnv)
    assert isinstance(made["batched"][1].unwrapped, StrutMaintenanceSB3VecEnv)
    # The same trucks either way: training (random start ages) and evaluation envs.
    for i in (0, 1):
        np.testing.assert_array_equal(made["batched"][i].reset(), made["dummy"][i].reset())
    actions = np.array([1, 0, 2])
    np.testing.assert_array_equal(batched.step(actions)[1], dummy.step(actions)[1])


def test_the_architecture_docs_list_every_registered_policy() -> None:
    """docs/architecture.md's table of policies is the registry's own (regenerate it from
    ``hislo.agents.policies.markdown_table()``)."""
    from hislo.agents.policies import markdown_table

    text = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
    start = text.index("<!-- policies table")
    block = text[text.index("\n", start) + 1 : text.index("<!-- end of policies table")]
    assert block == markdown_table()
