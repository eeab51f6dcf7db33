# MineDojo harvest_sand: near a beach (sea, sand shore, dirt and grass); attack sand.
id: cpp_mujoco/HarvestSand-v0
minedojo_task: harvest_sand
prompt: Obtain sand
max_episode_steps: 1000
world:
  generator: surface
  hill_height: 4.0
  trees: [6, 12]
  rocks: [10, 20]
  bushes: [15, 30]
  flowers: [20, 40]
  ponds: [0, 1]
  dirt_paths: [4, 7]
  beach: true
target: {item: sand, action: attack, block: sand}
spawn: {min_target_distance: 20.0, max_target_distance: 40.0}
levels:  # easier variants (docs/decisions.md "Levels: easy, medium, hard"); hard is the task above
  easy: {spawn: {min_target_distance: 2.0, max_target_distance: 4.4}, max_episode_steps: 250}
  medium: {spawn: {min_target_distance: 4.4, max_target_distance: 10.0}, max_episode_steps: 500}
