"""Design-choice sweeps on Dask: content-addressed, resumable."""
