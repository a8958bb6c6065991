from common.service import main
from services.exec_bridge.config import ExecBridgeConfig
from services.exec_bridge.service import run

if __name__ == "__main__":
    # The liveliness token is declared by run() once it checked that no other bridge drives this robot.
    main("exec_bridge", ExecBridgeConfig, run, live_on_start=False)
