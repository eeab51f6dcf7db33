# The agent sizes and 100k-step budget that fit a 2-core CPU (the run section's defaults).
agent:
  preset: cpu
