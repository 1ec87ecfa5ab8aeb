# The README's main job: python train.py --config configs/ppo.yaml [--env-config SCENARIO.yaml]
# MaskablePPO deciding every shift on hislo/StrutMaintenance-v0: operate, SM, CM or rebuild
# (CM is masked without a pending shock: it would be an SM at ten times the price).
# rl-baselines3-zoo conventions; validated at load, unknown keys fail. Each choice below was
# measured (docs/results.md, "What made PPO learn"); configs/ppo-interval.yaml chooses SM
# intervals with CM and rebuild by rule.
name: ppo
algo: maskable_ppo
env_id: hislo.envs:hislo/StrutMaintenance-v0
env_kwargs: {}               # configs/env.yaml lists the defaults (costs are assumptions)
# env_config: configs/scenarios/production-first.yaml   # a cost scenario instead of defaults
train_env_kwargs:
  start_age_max_h: 30000     # training episodes start at random ages: late life seen early
vec_env: batched             # 64 trucks in one numpy core (docs/benchmarks.md)
n_envs: 64
n_timesteps: 2000000
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
normalize: false             # observations already lie in [0, 1]; rewards take a fixed scale
reward_scale: 0.01           # a shift's ~1.9 reward units reach PPO as ~0.02, a failure as
                             # 2.5-175: VecNormalize's statistics never forget early failures
warm_start:                  # behaviour cloning before PPO (agents/warm_start.py): the actor
  teacher: fixed-sm-40       # learns the schedule (a function of what it observes), the critic
  episodes: 24               # its returns; PPO then trains from a truck that survives. A teacher
  epochs: 60                 # reading the true PI (optimal) cannot be imitated from the
  learning_rate: 1.0e-3      # observation: its clone let every strut fail
seed: 0
learning_rate: 1.0e-4        # small steps from the cloned policy
n_steps: 64                  # x 64 trucks = 4,096 steps a rollout
batch_size: 1024
n_epochs: 5
gamma: 1.0                   # undiscounted, as the cost is; the truck's age is observed
gae_lambda: 0.95
clip_range: 0.1
ent_coef: 0.0                # no push away from the cloned schedule
vf_coef: 0.5
max_grad_norm: 0.5
eval_freq: 250000
eval_episodes: 2
checkpoint_freq: 1000000
compare_episodes: 30
compare_seed: 1000
