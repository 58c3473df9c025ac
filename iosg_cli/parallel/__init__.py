"""Parallel execution: one executor interface, local processes or Ray (``iosg[ray]``)."""
