# A sweep smoke test: 4 short trials (2 seeds x 2 cost scenarios) of the main job's PPO on
# 2,000-hour episodes, each trial train.py (one CPU) and its paired comparison with fixed-sm-40
# and tuned-fixed. Far too short to learn anything; it shows the machinery:
#   hislo sweep configs/sweep-smoke.yaml --num-cpus 2 --out runs/sweep-smoke
# Keys: base (a PPO config, relative to this file), overrides (PPO keys for every trial),
# scenarios (named env_kwargs, one grid axis), grid (PPO keys -> values, every combination),
# search (PPO keys -> {uniform|loguniform|randint: [low, high]} or {choice: [...]}),
# search_alg (grid | optuna), num_samples, max_concurrent_trials, seed (Optuna's sampler).
base: ppo.yaml
overrides:
  env_kwargs:
    horizon_h: 2000          # short episodes: the comparison and tuned-fixed's search too
  train_env_kwargs:
    start_age_max_h: 1000    # within the short horizon
  warm_start:                # a token clone, by cross-entropy alone (fixed-sm-40 prices nothing)
    {teacher: fixed-sm-40, episodes: 2, epochs: 2, dagger_rounds: 0, regret_scale: null}
  n_envs: 4
  n_timesteps: 512
  n_steps: 128
  batch_size: 128
  n_epochs: 1
  eval_freq: 512
  eval_episodes: 1
  checkpoint_freq: 256
  compare_episodes: 2
  observe_belief: false      # no DP solve per trial (16 s of the smoke); tests/test_belief_observation.py
                             # covers the belief entries
grid:
  seed: [0, 1]
scenarios:
  default: {}
  dear-service:              # SM costs twice as much (the other costs as in configs/env.yaml)
    costs: {cost_sm: 3000.0}
