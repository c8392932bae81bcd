"""The two models side by side: samplers, the comparison harness, the paper reproduction report,
simulation checks, model-based control, benchmarks and the meshcat viewer."""
