"""Dataset statistics, annotator agreement and figures (paper Table 1 and plots), and qualitative figures of images."""
