"""Detached policy server: observation windows in, timestamped action chunks out (``server.run``)."""
