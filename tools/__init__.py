"""Command-line tools that are not services (offline viewing, ...): ``python -m tools.<name>``."""
