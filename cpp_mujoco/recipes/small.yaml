# The `cpu` budget at half width (CNN depth 8, deter 128, 2x128 MLPs; docs/design.md "Agents and
# presets"), for many more updates per hour: 0.92 s per update against 2.07 s on one EPYC core.
# The peer check on dm_control (benchmarks/peer_check.py; docs/results.md) and the pilot on the
# levels train at it. Like every size recipe (debug, small, cpu, paper) it sets the same agent
# keys, so a later size recipe replaces its sizes whole. The heads take the decoder's MLP.
agent:
  precision: auto
  world_model:
    encoder_cnn: {depth: 8}
    decoder_cnn: {depth: 8}
    encoder_mlp: {layers: 2, units: 128}
    decoder_mlp: {layers: 2, units: 128}
    rssm: {deter: 128, hidden: 128, stoch: 16, classes: 16}
  behavior:
    actor: {layers: 2, units: 128}
    critic: {layers: 2, units: 128}
  batch_size: 16
  batch_length: 32
