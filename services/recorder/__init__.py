"""Record the project's zenoh traffic to MCAP and replay it (timed, scaled or in lockstep); see README.md."""
