"""The comparison harness: runs with common random numbers, metrics."""
