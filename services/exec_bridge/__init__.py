"""Execution bridge: aligns sensors into observation windows, schedules action chunks by time, streams WBC targets."""
