# CPP without UMPR (Table 4's "w/o UMPR"): theta_t = theta_base(phi_t), no uncertainty modulation
# (docs/cpp.md item 21, "Ablations").
cpp:
  regulator:
    modulate: false
