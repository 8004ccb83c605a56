"""User-facing layer: runner, CLI, benchmarks and example clients."""
