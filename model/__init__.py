"""The GGNN model: crop features, batched training, inference and checkpoints (paper §4)."""
