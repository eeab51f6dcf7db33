# MineDojo harvest_water_with_bucket: plains with ponds; use the bucket on water.
id: cpp_mujoco/HarvestWater-v0
minedojo_task: harvest_water_with_bucket
prompt: Obtain water
max_episode_steps: 1000
world:
  generator: surface
  hill_height: 4.0
  trees: [6, 12]
  rocks: [10, 20]
  bushes: [20, 35]
  flowers: [30, 50]
  ponds: [2, 4]
  dirt_paths: [2, 4]
inventory: {bucket: 1}
target: {item: water_bucket, action: use, block: water, requires: bucket, consumes: bucket}
spawn: {min_target_distance: 20.0, max_target_distance: 50.0}
levels:  # easier variants (docs/decisions.md "Levels: easy, medium, hard"); hard is the task above
  # easy has medium's limit: 4.5 % of the oracle's episodes take more than 250 steps
  easy: {spawn: {min_target_distance: 2.0, max_target_distance: 4.4}, max_episode_steps: 500}
  medium: {spawn: {min_target_distance: 4.4, max_target_distance: 10.0}, max_episode_steps: 500}
