"""Deployment: the single-host router, the process launcher behind ``make up``, and deployment configs."""
