# Curriculum stage 1: spawn 2-4.4 m from a target, 250-step episodes, 20k env steps.
run:
  steps: 20000
  prefill: 1000
  eval_every: 4000
env:
  spawn_distance: [2.0, 4.4]
  max_episode_steps: 250
