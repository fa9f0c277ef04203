"""Command-line tools around flights: benchmarks, and later data generation and evaluation."""
