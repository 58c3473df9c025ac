"""Training loops, replay buffers and checkpoints."""
