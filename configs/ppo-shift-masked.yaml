# MaskablePPO deciding every shift on hislo/StrutMaintenance-v0 (SM, CM and rebuild), on the
# batched env: 64 trucks stepped together (docs/benchmarks.md: about 18x the throughput of
# 4 DummyVecEnv envs), so a few million steps fit in minutes. An experiment beside the default
# (configs/ppo.yaml); its results and the DP policy it is measured against: docs/results.md.
name: ppo-shift-masked
algo: maskable_ppo           # CM with no pending shock is masked (it would be a 10x-price SM)
env_id: hislo.envs:hislo/StrutMaintenance-v0
env_kwargs: {}               # configs/env.yaml lists the defaults (costs are assumptions)
vec_env: batched
n_envs: 64
n_timesteps: 3000000
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
normalize: true              # VecNormalize: observations and rewards
seed: 0
learning_rate: lin_3.0e-4
n_steps: 64                  # x 64 trucks = 4,096 steps a rollout
batch_size: 1024
n_epochs: 5
gamma: 0.9995                # a 4,331-step horizon: 1 / (1 - gamma) = 2,000 shifts
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.005
vf_coef: 0.5
max_grad_norm: 0.5
eval_freq: 500000
eval_episodes: 2
checkpoint_freq: 1000000
compare_episodes: 30
compare_seed: 1000
