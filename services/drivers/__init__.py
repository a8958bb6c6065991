"""Robot drivers: the real-robot side of the robot interface.

A driver offers exactly what ``services.sim`` offers (``common.keys``): it publishes ``RobotState`` on
``state/robot`` (>= 100 Hz, capture time on the robot clock) and ``CameraFrame`` streams on
``sensors/camera/<cam>/{rgb,depth,pointmap}``, and consumes ``RobotCommand`` on ``robot/command`` with the same
validation, clamping and command watchdog, so the WBC and the bridge cannot tell the two apart.

The RB-Y1 driver (rby1-sdk command stream + Dynamixel grippers + FLIR GigE cameras, tested through the SDK's
interfaces with named fakes) is not built yet; until it is, the robot interface is served by the sim.
Cameras: ``services.drivers.cameras`` (``python -m services.drivers.cameras``; see its README).
"""
