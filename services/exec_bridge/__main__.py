from common.service import main
from services.exec_bridge.config import ExecBridgeConfig
from services.exec_bridge.service import run

if __name__ == "__main__":
    main("exec_bridge", ExecBridgeConfig, run)
