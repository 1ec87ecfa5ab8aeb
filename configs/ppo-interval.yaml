# PPO choosing SM intervals on hislo/StrutMaintenanceInterval-v0 (CM 12 h after each shock and
# rebuild below PI 0.55 by rule), cloned from the certainty-equivalent policy with DAgger, then
# trained by PPO. rl-baselines3-zoo conventions; validated at load, unknown keys fail.
# python train.py --config configs/ppo-interval.yaml [--env-config SCENARIO.yaml]
# Each choice below was measured (docs/results.md, "What made PPO learn"). The main job,
# configs/ppo.yaml, decides SM, CM and rebuild every shift instead.
name: ppo-interval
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
normalize: false             # observations already lie in [0, 1]; rewards take a fixed scale
reward_scale: 0.001          # fixed: an SM interval's ~12 reward units reach PPO as ~0.012
warm_start:                  # behaviour cloning before PPO (agents/warm_start.py)
  teacher: certainty-equivalent  # the interval DP policy's choice at the state it reads from
                             # the last RMS reading (0.2-0.3 % above the DP policy on the true
                             # state); PPO from scratch stayed 1-14 % above the DP policy
  episodes: 64               # per round, all at once in one batched core
  epochs: 60
  class_weighting: 0.5       # the rarer intervals are the ones a clone must not miss
  dagger_rounds: 6           # the clone acts, the teacher labels where it went: 3 rounds of
                             # 20 epochs cloned to 0.970x (default), 6 of 60 to 0.964x
  learning_rate: 1.0e-3
  critic_warmup_steps: 300000  # PPO first fits the critic to the clone's own returns, the
                             # actor frozen (per shift, the clone degraded without it)
seed: 0
learning_rate: 3.0e-5        # small steps from the cloned policy
n_steps: 256                 # x 64 trucks = 16,384 steps a rollout
batch_size: 4096
n_epochs: 5
gamma: 1.0                   # undiscounted, as the cost is: steps last 20-80 h, and a discount
                             # per step would favour short intervals (more steps, costs pushed
                             # later); the truck's age is observed, so the value is learnable
gae_lambda: 0.99
clip_range: 0.1
ent_coef: 0.0                # no push away from the cloned schedule
vf_coef: 0.5
max_grad_norm: 0.5
eval_freq: 200000
eval_episodes: 16            # side by side, the same 16 at every evaluation and before PPO's
                             # first step: best_model.zip is the best of these
checkpoint_freq: 1000000
compare_episodes: 30
compare_seed: 1000
