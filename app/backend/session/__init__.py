"""Sessions: building their parts (simulator or dVRK), the presets per ``--method``, and
headless runs (what ``ddpmi run`` and the benchmarks call)."""
