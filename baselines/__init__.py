"""Baselines, ablations and the benchmark that prints the paper's Tables 2 and 3.

Every row is an estimator of core's contract (:mod:`cocotasks.estimator`) built by ``rows``:
the learned rows from the names ``cocotasks.model`` exports, ``pick_best_class`` (class priors of
core) and ``detector`` (one Faster R-CNN per task). ``benchmark`` trains and evaluates them on core's
splits, resumably; ``tables`` writes the tables and chart; ``benchmark_cli`` is ``cocotasks benchmark``.
"""
