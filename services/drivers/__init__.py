"""Robot drivers: the real-robot side of the robot interface.

A driver offers exactly what ``services.sim`` offers (``common.keys``): it publishes ``RobotState`` on
``state/robot`` (>= 100 Hz, capture time on the robot clock) and ``CameraFrame`` streams on
``sensors/camera/<cam>/{rgb,depth,pointmap}``, and consumes ``RobotCommand`` on ``robot/command`` with the same
validation, clamping and command watchdog, so the WBC and the bridge cannot tell the two apart.

The validation, clamping, slew limit and watchdog are ``common.robot_interface.CommandGate``, shared with the
sim. ``services.drivers.rby1``: the RB-Y1M through rby1-sdk (command stream, state stream, Dynamixel grippers),
tested through the SDK's interfaces with named fakes (``tests/drivers``).
Cameras: ``services.drivers.cameras`` (``python -m services.drivers.cameras``; see its README).
"""
