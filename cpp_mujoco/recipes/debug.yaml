# Tiny networks and a 2,000-step run: smoke tests and CI (minutes on a CPU).
# Like every size recipe (debug, small, cpu, paper) it sets the same agent keys, so a later size
# recipe replaces its sizes whole. The heads take the decoder's MLP (HeadConfig.mlp).
agent:
  precision: float32      # tiny matmuls gain nothing from bfloat16, and tests compare numbers
  world_model:
    encoder_cnn: {depth: 8}
    decoder_cnn: {depth: 8}
    encoder_mlp: {layers: 1, units: 64}
    decoder_mlp: {layers: 1, units: 64}
    rssm: {deter: 64, hidden: 64, stoch: 8, classes: 8}
  behavior:
    actor: {layers: 1, units: 64}
    critic: {layers: 1, units: 64}
  batch_size: 4
  batch_length: 16
run:
  steps: 2000
  prefill: 200
  eval_every: 1000
  eval_episodes: 2
  checkpoint_every: 500
  log_every: 100
  video_every: 1000
