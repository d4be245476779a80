"""Baselines and ablations of the paper, and the benchmark that prints Tables 2 and 3."""
