# LS-Imagine's MineDojo sizes and a 1M-step budget (a GPU).
agent:
  preset: paper
run:
  steps: 1000000
  eval_every: 50000
  eval_episodes: 20
  checkpoint_every: 25000
  log_every: 1000
  video_every: 50000
