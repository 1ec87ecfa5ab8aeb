# The main job in the production-first scenario, taught by the certainty-equivalent policy
# whose estimate of L is carried across services (an SM restores about 0.0014 PI, so the
# last cycle's readings still say most of what the new cycle starts with):
#   python train.py --config configs/ppo-production-first.yaml
# On the 30 paired production-first episodes that teacher costs $53k a life less than the
# one that restarts its estimate at every service (0.3 % above the DP policy instead of 0.9 %);
# in health-first it costs more, so the other scenarios keep configs/ppo.yaml's teacher
# (docs/dp-policy.md, docs/results.md).
base: ppo.yaml
name: ppo-production-first
env_config: configs/scenarios/production-first.yaml
warm_start:
  teacher: certainty-equivalent-carried
