# The agent sizes and 100k-step budget that fit a 2-core CPU: the defaults of the agent and run
# sections (AgentConfig, RunConfig), written out so that `--configs cpu` after another size recipe
# restores them. Sized by benchmarks/training_profile.py: with deter 512 / 32x16 latents,
# imagination and the critic over B*T*(H+1) states took half of all training time on a 2-core CPU.
# Like every size recipe (debug, small, cpu, paper) it sets the same agent keys, so a later size
# recipe replaces its sizes whole. The heads take the decoder's MLP (HeadConfig.mlp).
agent:
  precision: auto
  world_model:
    encoder_cnn: {depth: 16}
    decoder_cnn: {depth: 16}
    encoder_mlp: {layers: 2, units: 256}
    decoder_mlp: {layers: 2, units: 256}
    rssm: {deter: 256, hidden: 256, stoch: 16, classes: 16}
  behavior:
    actor: {layers: 2, units: 256}
    critic: {layers: 2, units: 256}
  batch_size: 16
  batch_length: 32
