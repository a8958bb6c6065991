"""Camera calibration for the HoMMI robot: ChArUco detection, intrinsics (pinhole and fisheye), stereo extrinsics,
camera-to-link mounts (hand-eye with the robot model's forward kinematics), and the tool that writes the per-robot
calibration file (``common.calibration``). ``python -m calibration --help`` lists the commands.

A library: it imports ``common`` and never a service.
"""
