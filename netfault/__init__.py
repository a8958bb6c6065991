"""A fault-injecting TCP proxy for links the kernel cannot impair here (no netem): latency with jitter, a
bandwidth cap, stalls, partitions and connection resets, set live or scripted in time.

    from netfault import FaultProxy, LinkFaults
    with FaultProxy(("127.0.0.1", router_port)) as fp:          # listens on fp.port
        fp.set(LinkFaults(latency_ms=50, jitter_ms=20))
        fp.partition(2.0)
        fp.reset(after_bytes=2000, direction="down")

``python -m netfault --help`` runs one as a process with a timeline (``netfault.script``).
"""

from netfault.proxy import FaultProxy, LinkFaults
from netfault.script import FaultScript, Step

__all__ = ["FaultProxy", "FaultScript", "LinkFaults", "Step"]
