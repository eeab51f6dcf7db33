# MineDojo mine_iron_ore: underground caves in dim light; attack iron ore in the walls with a pickaxe.
id: cpp_mujoco/MineIronOre-v0
minedojo_task: mine_iron_ore
prompt: Mine iron ore
max_episode_steps: 2000
world:
  generator: cave
  maze_size: 25
  max_rooms: 7
  iron_ore: [2, 4]
  coal_ore: [12, 20]
inventory: {stone_pickaxe: 1}
target: {item: iron_ore, action: attack, block: iron_ore, requires: stone_pickaxe}
spawn: {min_target_distance: 16.0, max_target_distance: 80.0}
# Cave distances are between cell centres, half a cell (1 m) more than to the ore's face:
# the surface levels' 2-4.4 m and 4.4-10 m to a face.
levels:  # easier variants (docs/decisions.md "Levels: easy, medium, hard"); hard is the task above
  easy: {spawn: {min_target_distance: 3.0, max_target_distance: 5.4}, max_episode_steps: 250}
  medium: {spawn: {min_target_distance: 5.4, max_target_distance: 11.0}, max_episode_steps: 500}
