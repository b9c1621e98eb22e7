"""matplotlib figures, drawn from the files a run leaves behind."""
