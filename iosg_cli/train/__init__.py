"""Training loops with checkpoints/<step>/ folders and a ``last`` pointer, resumable exactly."""
