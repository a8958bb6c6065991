"""The one error type for bad ingest input: it names the file and what is wrong with it."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """A source file that cannot be ingested. ``str()`` is ``"<path>: <problem>"``."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self):  # picklable across the process pool
        return (InputError, (self.path, self.problem))


__all__ = ["InputError"]
