"""The live stream between the robot's master and its viewers (paper section IV-A).

The master publishes, every 10 ms over TCP, the joint readings and, whenever the modules are
reconnected, the connection codes; a client rebuilds the model from the codes and follows the
readings. The wire format is documented in :mod:`modman.stream.wire`.

Example::

    from modman.stream import ScriptedSource, StreamClient, StreamServer

    with StreamServer(ScriptedSource(modman.PAPER_6DOF), port=0) as server:
        with StreamClient(server.address) as client:
            state = client.wait_for_state(timeout=2.0)
"""

from modman.stream.client import ClientStats, StreamClient, StreamState, WorldState, parse_address
from modman.stream.server import DEFAULT_PORT, ServerStats, StreamServer
from modman.stream.source import (
    ManualSource,
    OverlaySource,
    ScriptedSource,
    Snapshot,
    StreamSource,
    WorldChannel,
    WorldSnapshot,
)
from modman.stream.ticker import Ticker
from modman.stream.wire import MAX_FRAME_BYTES, PROTOCOL_VERSION, WireError

__all__ = [
    "DEFAULT_PORT",
    "MAX_FRAME_BYTES",
    "PROTOCOL_VERSION",
    "ClientStats",
    "ManualSource",
    "OverlaySource",
    "ScriptedSource",
    "ServerStats",
    "Snapshot",
    "StreamClient",
    "StreamServer",
    "StreamSource",
    "StreamState",
    "Ticker",
    "WireError",
    "WorldChannel",
    "WorldSnapshot",
    "WorldState",
    "parse_address",
]
