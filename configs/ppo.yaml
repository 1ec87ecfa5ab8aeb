# The README's main job: python train.py --config configs/ppo.yaml [--env-config SCENARIO.yaml]
# MaskablePPO deciding every shift on hislo/StrutMaintenance-v0: operate, SM, CM or rebuild
# (CM is masked without a pending shock: it would be an SM at ten times the price), cloned
# from the certainty-equivalent policy with DAgger, then trained by PPO.
# rl-baselines3-zoo conventions; validated at load, unknown keys fail. Each choice below was
# measured (docs/results.md, "What made PPO learn"); configs/ppo-interval.yaml chooses SM
# intervals with CM and rebuild by rule.
name: ppo
algo: maskable_ppo
env_id: hislo.envs:hislo/StrutMaintenance-v0
env_kwargs:                  # configs/env.yaml lists the defaults (costs are assumptions)
  observe_trend: true        # + the oldest pending shock's age and the mean RMS since service,
                             # kept from the observations: the memory the teacher's belief has
# env_config: configs/scenarios/production-first.yaml   # a cost scenario instead of defaults
train_env_kwargs:
  start_age_max_h: 30000     # training episodes start at random ages: late life seen early
vec_env: batched             # 64 trucks in one numpy core (docs/benchmarks.md)
n_envs: 64
n_timesteps: 2000000
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
observe_belief: true         # + the teacher's estimate of L and of the pending shocks' ages
                             # (agents/belief_observation.py): the student sees what the
                             # teacher acts on; production-first clones moved closer to it
normalize: false             # observations already lie in [0, 1]; rewards take a fixed scale
reward_scale: 0.01           # a shift's ~1.9 reward units reach PPO as ~0.02, a failure as
                             # 2.5-175: VecNormalize's statistics never forget early failures
warm_start:                  # behaviour cloning before PPO (agents/warm_start.py)
  teacher: certainty-equivalent  # the DP policy's action at the state it estimates from the
                             # observations (0.943x fixed-sm-40; the DP policy on the true
                             # state: 0.939x); fixed-sm-40's clone never left fixed-sm-40
  episodes: 64               # per round, all at once in one batched core
  epochs: 20
  class_weighting: 0.5       # rebuilds are 1 in 1,000 shifts: a plain clone missed 26 % of them
  regret_scale: 1000.0       # cost-sensitive cloning: + the clone's expected regret by the
                             # teacher's DP costs, $1,000 weighing as one nat (a cross-entropy
                             # clone's 61 disagreements a life cost $39.7k, half under $12)
  regret_cap: 10000.0        # the teacher prices states it believes at the floor at $millions:
                             # uncapped, or capped at $30k, the clone got worse
  dagger_rounds: 6           # the clone acts, the teacher labels where it went: a plain clone
                             # failed in every episode (its misses compound), after 3 rounds
                             # none (0.954x), after 6 0.949x
  learning_rate: 1.0e-3
  critic_warmup_steps: 500000  # PPO first fits the critic to the clone's own returns, the
                             # actor frozen: without it the clone degraded within 500k steps
seed: 0
learning_rate: 3.0e-5        # small steps from the cloned policy (1e-4: it degraded after 750k)
n_steps: 256                 # x 64 trucks = 16,384 steps a rollout
batch_size: 4096
n_epochs: 5
gamma: 1.0                   # undiscounted, as the cost is; the truck's age is observed
gae_lambda: 0.99             # failures come hundreds of shifts after the skipped service
clip_range: 0.1
ent_coef: 0.0                # no push away from the cloned schedule
vf_coef: 0.5
max_grad_norm: 0.5
eval_freq: 250000
eval_episodes: 16            # side by side, the same 16 at every evaluation and before PPO's
                             # first step: best_model.zip is the best of these (2 let PPO's
                             # worse late policies replace the clone)
checkpoint_freq: 1000000
compare_episodes: 30
compare_seed: 1000
