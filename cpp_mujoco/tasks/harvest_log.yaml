# MineDojo harvest_log_in_plains: plains with hills and scattered trees; attack a trunk.
id: cpp_mujoco/HarvestLog-v0
minedojo_task: harvest_log_in_plains
prompt: Cut a tree
max_episode_steps: 1000
world:
  generator: surface
  hill_height: 5.0
  trees: [14, 22]
  rocks: [10, 20]
  bushes: [20, 35]
  flowers: [30, 50]
  dirt_paths: [2, 4]
target: {item: log, action: attack, block: log}
spawn: {min_target_distance: 20.0, max_target_distance: 45.0}
levels:  # easier variants (docs/decisions.md "Levels: easy, medium, hard"); hard is the task above
  # easy has medium's limit: 7 % of the oracle's episodes take more than 250 steps
  easy: {spawn: {min_target_distance: 2.0, max_target_distance: 4.4}, max_episode_steps: 500}
  medium: {spawn: {min_target_distance: 4.4, max_target_distance: 10.0}, max_episode_steps: 500}
