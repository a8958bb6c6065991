"""``python -m services.drivers.rby1 --config deploy/robot.yaml``: the RB-Y1 driver service."""

from common.service import main
from services.drivers.rby1.config import Rby1DriverConfig
from services.drivers.rby1.service import run

if __name__ == "__main__":
    main("rby1", Rby1DriverConfig, run)
