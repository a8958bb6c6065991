"""The WBC's IK-model fixture, for the hostile-target tests at the WBC's edge."""

from tests.wbc.conftest import ik

__all__ = ["ik"]
