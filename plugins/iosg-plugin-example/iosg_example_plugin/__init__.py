"""Example iosg plugin: backends registered through entry points, no change to iosg needed."""
