"""Benchmarks of wmm's dynamics and control loop: ``python -m benchmarks --help``."""
