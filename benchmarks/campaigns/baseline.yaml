# The baseline grid of issue 37: the paper's Tables 2-4 (success %, steps to first success,
# ablations; mean ± std over 3 seeds, 100 held-out episodes per seed) on the easy level.
#   python benchmarks/campaign.py run benchmarks/campaigns/baseline.yaml --max-cells 2
#   python benchmarks/campaign.py report benchmarks/campaigns/baseline.yaml
# One cell: 20k env steps of the cpu recipe (5-9 env steps/s on one core, benchmarks/results/
# training_speed.md: about 40-70 min) and the final checkpoint's evaluation.
agents: [dreamerv3, ls_imagine, cpp, cpp_no_pacc, cpp_no_dmis, cpp_no_umpr]
tasks: [HarvestLog-v0, HarvestWater-v0, HarvestSand-v0, ShearSheep-v0, MineIronOre-v0]
levels: [easy]
seeds: [0, 1, 2]
recipe:
  preset: cpu
  steps: 20000
  set:
    run.eval_every: 5000       # the learning curve: 4 points per cell
    run.eval_episodes: 10
    run.video_every: 0         # no open-loop PNGs: the runs do not outlive the sitting
evaluation:
  episodes: 100
  seeds: test
