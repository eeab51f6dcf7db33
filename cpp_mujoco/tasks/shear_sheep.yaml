# MineDojo shear_sheep: plains with wandering sheep of several colours nearby; use shears on one.
id: cpp_mujoco/ShearSheep-v0
minedojo_task: shear_sheep
prompt: Obtain wool
max_episode_steps: 1000
world:
  generator: surface
  hill_height: 4.0
  trees: [8, 14]
  rocks: [10, 20]
  bushes: [20, 35]
  flowers: [30, 50]
  ponds: [0, 2]
  dirt_paths: [2, 4]
  sheep: [3, 6]
  sheep_radius: 15.0
inventory: {shears: 1}
target: {item: wool, action: use, block: sheep, requires: shears}
spawn: {min_target_distance: 8.0, max_target_distance: 15.0}
levels:  # easier variants (docs/decisions.md "Levels: easy, medium, hard"); hard is the task above
  easy: {spawn: {min_target_distance: 2.0, max_target_distance: 4.4}, max_episode_steps: 250}
  medium: {spawn: {min_target_distance: 4.4, max_target_distance: 10.0}, max_episode_steps: 500}
