# PPO on hislo/StrutMaintenance-v0 (rl-baselines3-zoo conventions; validated at load, unknown
# keys fail). The README's main job: python train.py --config configs/ppo.yaml
# Budget: about 30 minutes on 2 CPU cores, then the comparison with the baselines.
name: ppo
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
n_steps: 1024
batch_size: 512
n_epochs: 5
gamma: 0.999                 # decisions act over months of shifts
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.005
vf_coef: 0.5
max_grad_norm: 0.5
eval_freq: 100000
eval_episodes: 2
checkpoint_freq: 250000
compare_episodes: 30
compare_seed: 1000
