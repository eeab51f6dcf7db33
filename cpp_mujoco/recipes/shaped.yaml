# The learning settings of the HarvestLog-v0 curriculum (docs/results.md "Learning"): the
# virtual zoom-in affordance net, a potential-based intrinsic reward, PACC on the calibrated score,
# a quarter of each batch around rewarded steps, train ratio 64 and 10x the heads' learning rate.
# Combine with a stage: --configs shaped stage_close, then shaped stage_mid.
run:
  train_ratio: 64
  eval_episodes: 10
  checkpoint_every: 2000
replay:
  capacity: 50000
  rewarded_fraction: 0.25
agent:
  head_lr_scale: 10
ls_imagine:
  affordance_labels: zoom
  intrinsic_reward: potential
  intrinsic_scale: 1.0
cpp:
  pacc: calibrated
