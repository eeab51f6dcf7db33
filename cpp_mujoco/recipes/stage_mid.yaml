# Curriculum stage 2: spawn 2-20 m, 500-step episodes, starting from a stage-1 checkpoint with its
# replay (set run.init_from); 4k env steps, checkpointed every 2k, evaluated on the task itself
# with `cpp-mujoco eval RUN --task-defaults`.
run:
  steps: 4000
  prefill: 500
  eval_every: 0
  init_replay: true
env:
  spawn_distance: [2.0, 20.0]
  max_episode_steps: 500
