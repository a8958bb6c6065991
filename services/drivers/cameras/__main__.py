"""``python -m services.drivers.cameras --config deploy/robot.yaml``: the real cameras on the camera keys."""

from common.service import main
from services.drivers.cameras.config import CamerasConfig
from services.drivers.cameras.service import run

if __name__ == "__main__":
    main("cameras", CamerasConfig, run)
