"""Live visualisation (issue 18): a subscribe-only service that draws the running pipeline with rerun.

``python -m services.viz --config deploy/sim.yaml`` (``make viz``, or ``make up VIZ=1``) serves the rerun web viewer;
the address it prints can be opened from any machine. The drawing itself is the ``viz`` library's (shared with the
offline tools, ``python -m tools.viz``). Importing this package does not import rerun; ``run`` does.
"""
