name: ppo
env_id: hislo.envs:hislo/StrutMaintenance-v0
env_config: null
env_kwargs:
  observe_trend: true
train_env_kwargs:
  start_age_max_h: 30000
n_envs: 64
algo: maskable_ppo
vec_env: batched
n_timesteps: 2000000
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 64
  - 64
observe_belief: true
normalize: false
warm_start:
  teacher: certainty-equivalent
  episodes: 64
  epochs: 20
  learning_rate: 0.001
  label_smoothing: 0.0
  class_weighting: 0.5
  regret_scale: 1000.0
  regret_cap: 10000.0
  dagger_rounds: 6
  critic_warmup_steps: 500000
  seed: 50000
reward_scale: 0.01
seed: 0
learning_rate: 3.0e-05
n_steps: 256
batch_size: 4096
n_epochs: 5
gamma: 1.0
gae_lambda: 0.99
clip_range: 0.1
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
target_kl: null
eval_freq: 250000
eval_episodes: 16
checkpoint_freq: 1000000
compare_episodes: 30
compare_seed: 1000
