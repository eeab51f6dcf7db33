# DreamerV3 with LS-Imagine's affordance intrinsic reward (a head of its own, summed with the task
# reward in imagination), no affordance channel and no jumps: `--agent dreamerv3 --configs intrinsic`.
# The LS-Imagine and CPP agents always have it.
ls_imagine:
  intrinsic_head: true
