"""The HoMMI services; each runs as ``python -m services.<name> --config FILE``."""
