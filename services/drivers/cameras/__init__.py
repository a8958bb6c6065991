"""Camera driver: the RB-Y1's real cameras on the sim's camera keys (``python -m services.drivers.cameras``).

Head: a FLIR GigE stereo pair through GenICam (``harvesters``), hardware- or software-synchronised, rectified
from the calibration file, depth by a configurable matcher (``common.stereo``), pointmap in the rectified left
optical frame. Wrists: UVC (OpenCV) or GenICam cameras, fisheye or pinhole, undistorted. Outputs are the
training views (``common.calibration.TRAINING_VIEWS``). Capture times are on the robot clock, latency-corrected
(``latency.py`` measures it). See README.md.
"""
