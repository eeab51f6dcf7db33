# LS-Imagine's MineDojo sizes (DreamerV3 2023 recipe) and a 1M-step budget (a GPU).
# Like every size recipe (debug, small, cpu, paper) it sets the same agent keys, so a later size
# recipe replaces its sizes whole. The heads take the decoder's MLP (HeadConfig.mlp).
agent:
  precision: auto
  world_model:
    encoder_cnn: {depth: 96}
    decoder_cnn: {depth: 96}
    encoder_mlp: {layers: 5, units: 1024}
    decoder_mlp: {layers: 5, units: 1024}
    rssm: {deter: 4096, hidden: 1024, stoch: 32, classes: 32}
  behavior:
    actor: {layers: 5, units: 1024}
    critic: {layers: 5, units: 1024}
  batch_size: 16
  batch_length: 32
run:
  steps: 1000000
  eval_every: 50000
  eval_episodes: 20
  checkpoint_every: 25000
  log_every: 1000
  video_every: 50000
