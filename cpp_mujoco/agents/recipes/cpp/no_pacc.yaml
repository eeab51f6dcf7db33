# CPP without PACC (Table 4's "w/o PACC"): the phase is held at approach, with no transitions and no
# stagnation reset (docs/cpp.md item 21, "Ablations").
cpp:
  phase:
    fixed_phase: approach
