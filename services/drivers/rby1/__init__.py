"""The RB-Y1M driver: the real robot on the robot interface (``python -m services.drivers.rby1``).

| module | what |
|---|---|
| ``config.py`` | ``Rby1DriverConfig``: address, bring-up options, ramp, rates, watchdog, grippers |
| ``sdk.py`` | lazy ``import rby1_sdk`` (extra ``robot``) and the SDK joint layout mapped onto ``COMMAND_JOINTS`` |
| ``commands.py`` | one checked command -> one SDK ``RobotCommandBuilder`` (body, head, SE(2) base) |
| ``grippers.py`` | Dynamixel grippers: homing, width calibration, current-limited position control |
| ``kinematics.py`` | TCP and head poses of the measured robot (MuJoCo FK on the shared model) |
| ``driver.py`` | ``Rby1Driver``: bring-up, ramp to the nominal pose, state mapping, command path, faults, reset, stop |
| ``service.py`` | the zenoh service (answers ``reset/rby1``: the explicit reset after a fault) |
| ``reset.py`` | ``python -m services.drivers.rby1.reset``: the operator's reset CLI (the ``operator`` certificate) |

Nothing here imports ``rby1_sdk`` at import time: the SDK module is passed in (``sdk.import_sdk()`` or, in
tests, ``tests/drivers/fake_rby1_sdk.py``).
"""
