from common.service import main
from services.policy_server.config import PolicyServerConfig
from services.policy_server.server import run

if __name__ == "__main__":
    # The liveliness token is declared by the server itself once the backend has warmed up.
    main("policy_server", PolicyServerConfig, run, live_on_start=False)
