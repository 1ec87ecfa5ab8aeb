# PPO choosing SM intervals on hislo/StrutMaintenanceInterval-v0 (CM 12 h after each shock and
# rebuild below PI 0.55 by rule), rl-baselines3-zoo conventions; validated at load, unknown keys
# fail. The README's main job: python train.py --config configs/ppo.yaml
# Budget: measured 13 minutes on 2 CPU cores for training and the comparison with the baselines
# (vec_env: batched, the default; n_envs: 64 trains about 18x faster per step, see
# docs/benchmarks.md, but has not been tuned).
# On hislo/StrutMaintenance-v0 (every action per shift) PPO with this budget did not get past
# letting the struts fail (docs/results.md); configs/ppo-shift.yaml keeps that setting.
name: ppo
env_id: hislo.envs:hislo/StrutMaintenanceInterval-v0
env_kwargs: {}               # configs/env.yaml lists the defaults (costs are assumptions)
n_envs: 4
n_timesteps: 1000000
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
normalize: true              # VecNormalize: observations and rewards
seed: 0
learning_rate: lin_3.0e-4
n_steps: 512
batch_size: 256
n_epochs: 5
gamma: 0.999                 # decisions act over months of shifts
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.005
vf_coef: 0.5
max_grad_norm: 0.5
eval_freq: 50000
eval_episodes: 2
checkpoint_freq: 100000
compare_episodes: 30
compare_seed: 1000
