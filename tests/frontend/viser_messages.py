"""Reading a Viser server's websocket the way its browser client does, to see which scene messages arrive."""

from __future__ import annotations

import time
from typing import Any

import msgspec
import viser
import zstandard
from websockets.sync.client import ClientConnection

#: The subprotocol a Viser client offers; the server drops a client of another version.
VISER_SUBPROTOCOL = f"viser-v{viser.__version__}"
#: Messages that draw the model and the replay's overlays, by type.
MODEL_MESSAGES = {"BatchedGlbMessage", "GlbMessage"}
OVERLAY_MESSAGES = {"LineSegmentsMessage", "IcosphereMessage"}
#: Sent after the messages a server had when the client connected.
END_OF_BACKLOG = "ReplayDoneMessage"


def decode(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one websocket frame: two little-endian sizes, zstd-compressed msgpack, binary buffers."""
    inner_size = int.from_bytes(frame[:8], "little")
    compressed_size = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + compressed_size], max_output_size=inner_size)
    return list(msgspec.msgpack.decode(inner)["messages"])


def read_backlog(socket: ClientConnection, timeout_s: float) -> tuple[list[dict[str, Any]], float]:
    """The scene as the server held it when ``socket`` connected (up to Viser's `END_OF_BACKLOG`), and seconds
    until the first message drawing the model."""
    messages: list[dict[str, Any]] = []
    start = time.monotonic()
    first_model_s = -1.0
    deadline = start + timeout_s
    while not messages or messages[-1]["type"] != END_OF_BACKLOG:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise AssertionError(f"the backlog did not end within {timeout_s:g} s; got {len(messages)} messages")
        try:
            frame = socket.recv(timeout=remaining)
        except TimeoutError:
            continue
        assert isinstance(frame, bytes)
        for message in decode(frame):
            if message["type"] in MODEL_MESSAGES and first_model_s < 0:
                first_model_s = time.monotonic() - start
            messages.append(message)
            if message["type"] == END_OF_BACKLOG:
                break
    return messages, first_model_s
