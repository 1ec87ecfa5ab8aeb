# PPO deciding every shift on hislo/StrutMaintenance-v0 (see configs/ppo.yaml for why it is not
# the default).
name: ppo-shift
env_id: hislo.envs:hislo/StrutMaintenance-v0
env_kwargs: {}               # configs/env.yaml lists the defaults (costs are assumptions)
n_envs: 4
n_timesteps: 2000000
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
