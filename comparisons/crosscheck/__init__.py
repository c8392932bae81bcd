"""The two-model cross-check: workspace samplers and the comparison harness."""
