# The `cpu` budget at half width (CNN depth 8, deter 128, 2x128 MLPs; docs/design.md "Agents and
# presets"): the peer check on dm_control and the pilot on the levels.
agent:
  preset: small
