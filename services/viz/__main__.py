"""``python -m services.viz --config FILE [--set key=value ...]``: the live viewer service."""

from common.service import main
from services.viz.config import VizConfig
from services.viz.service import run

if __name__ == "__main__":
    main("viz", VizConfig, run)
