# Tiny networks and a 2,000-step run: smoke tests and CI (minutes on a CPU).
agent:
  preset: debug
run:
  steps: 2000
  prefill: 200
  eval_every: 1000
  eval_episodes: 2
  checkpoint_every: 500
  log_every: 100
  video_every: 1000
