"""One thin typer module per command; the logic lives in the library."""
