"""Biased per-task image sampling and reproducible train/test image lists (paper §3)."""
