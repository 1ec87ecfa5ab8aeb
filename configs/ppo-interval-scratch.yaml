# PPO from scratch choosing SM intervals on hislo/StrutMaintenanceInterval-v0 (CM 12 h after each
# shock and rebuild below PI 0.55 by rule): configs/ppo-interval.yaml before its warm start, kept
# to reproduce docs/results.md's "interval, from scratch" rows. rl-baselines3-zoo conventions;
# validated at load, unknown keys fail.
# python train.py --config configs/ppo-interval-scratch.yaml [--env-config SCENARIO.yaml]
# Each choice below was measured (docs/results.md, "What made PPO learn"). The main job,
# configs/ppo.yaml, decides SM, CM and rebuild every shift instead.
name: ppo-interval-scratch
env_id: hislo.envs:hislo/StrutMaintenanceInterval-v0
env_kwargs: {}               # configs/env.yaml lists the defaults (costs are assumptions)
# env_config: configs/scenarios/production-first.yaml   # a cost scenario instead of defaults
train_env_kwargs:
  start_age_max_h: 30000     # training episodes start at random ages: late life seen early
vec_env: batched             # one numpy core for all trucks (docs/benchmarks.md)
n_envs: 64
n_timesteps: 2000000
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
normalize:                   # observations only: VecNormalize's reward statistics never
  norm_obs: true             # forget, so early failures would set the reward scale for good
  norm_reward: false
reward_scale: 0.001          # fixed: an SM interval's ~12 reward units reach PPO as ~0.012
seed: 0
learning_rate: lin_3.0e-4
n_steps: 64                  # x 64 trucks = 4,096 steps a rollout
batch_size: 1024
n_epochs: 5
gamma: 1.0                   # undiscounted, as the cost is: steps last 20-80 h, and a discount
                             # per step would favour short intervals (more steps, costs pushed
                             # later); the truck's age is observed, so the value is learnable
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.005
vf_coef: 0.5
max_grad_norm: 0.5
eval_freq: 200000
eval_episodes: 16            # side by side, the same 16 at every evaluation (and before the
                             # first step): best_model.zip is the best of these
checkpoint_freq: 1000000
compare_episodes: 30
compare_seed: 1000
