"""Optimisation and robustness sweeps: the ``[optimization]`` spec, the pymoo Problem, the
loop, the crash-safe store and the parallel runners."""
