# CPP without DMIS (Table 4's "w/o DMIS"): nothing is written to memory, the context c is zero and
# Progress has no memory term (docs/cpp.md item 21, "Ablations").
cpp:
  memory:
    enabled: false
  phase:
    use_memory_term: false
