"""The cross-check of several models, every pair: workspace samplers and the comparison harness."""
