"""Shared contracts of the HoMMI runtime: messages, codec, keys, clock, geometry, service base.

Importable on the robot computer without torch.
"""
