"""Closed-loop evaluation (issue 10): see evaluation/closed_loop.py."""
