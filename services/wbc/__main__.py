"""``python -m services.wbc --config FILE [--set key=value ...]``: the whole-body controller service."""

from common.service import main
from services.wbc.config import WbcConfig
from services.wbc.service import run

if __name__ == "__main__":
    main("wbc", WbcConfig, run)
