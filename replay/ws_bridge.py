"""Both generations of Foxglove WebSocket clients on one port: a thin relay in front of the SDK server.

The Foxglove SDK's server (``foxglove-sdk``) accepts only the WebSocket subprotocol
``foxglove.sdk.v1``; the npm client ``@foxglove/ws-protocol`` and the viewers built on it offer
``foxglove.websocket.v1``, the same protocol under its former name, and are refused at the
handshake. :class:`SubprotocolBridge` listens where the user asked, accepts either name, and relays
every frame of each connection, unchanged and in order, to the SDK server listening on a private
localhost port (as ``foxglove.sdk.v1``), and every frame back — except, to a client of the former
name, the server messages that protocol never had (the SDK's playback state, binary opcode 5 and
up, and text operations beyond the ten it defines), which such a client reports as errors.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
from typing import Any

from .errors import ReplayError

__all__ = ["SUBPROTOCOLS", "SubprotocolBridge"]

#: The subprotocols a client may offer, the SDK's own first.
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
#: What a ``foxglove.websocket.v1`` server sends: binary opcodes (message data, time, service call
#: response, fetch asset response) and text operations.
_V1_BINARY = frozenset({1, 2, 3, 4})
_V1_TEXT = frozenset(
    {
        "serverInfo",
        "status",
        "removeStatus",
        "advertise",
        "unadvertise",
        "parameterValues",
        "advertiseServices",
        "unadvertiseServices",
        "connectionGraphUpdate",
        "serviceCallFailure",
    }
)


def known_to_v1(frame: str | bytes) -> bool:
    """Whether a server frame is one a ``foxglove.websocket.v1`` client understands."""
    if isinstance(frame, bytes):
        return bool(frame) and frame[0] in _V1_BINARY
    try:
        op = json.loads(frame).get("op")
    except (ValueError, AttributeError):
        return True  # not ours to judge: the client reports it
    return op in _V1_TEXT


class SubprotocolBridge:
    """Relay ``host:port`` (either subprotocol) to the SDK server on ``127.0.0.1:upstream``.

    Args:
        host, port: where clients connect (port 0: a free one; :attr:`port` is the one bound).
        upstream: the SDK server's port on 127.0.0.1.
    """

    def __init__(self, host: str, port: int, upstream: int) -> None:
        self.host, self.port, self.upstream = host, port, upstream
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._stopped: asyncio.Event | None = None
        self._started = threading.Event()
        self._error: BaseException | None = None

    def start(self) -> int:
        """Listen (on a thread of its own); the port bound.

        Raises:
            ReplayError: the port cannot be bound.
        """
        self._thread = threading.Thread(target=self._run, name="groundhog-foxglove-bridge", daemon=True)
        self._thread.start()
        self._started.wait(30)
        if self._error is not None:
            raise ReplayError(f"cannot listen on {self.host}:{self.port}: {self._error}") from None
        return self.port

    def stop(self) -> None:
        loop, stopped = self._loop, self._stopped
        if loop is not None and stopped is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop ended meanwhile
                loop.call_soon_threadsafe(stopped.set)
        if self._thread is not None:
            self._thread.join(10)

    # -- the relay ---------------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # reported by start()
            self._error = exc
            self._started.set()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stopped = asyncio.Event()
        async with serve(
            self._relay,
            self.host,
            self.port,
            subprotocols=list(SUBPROTOCOLS),  # type: ignore[arg-type]
            max_size=None,
            compression=None,
        ) as server:
            self.port = next(iter(server.sockets)).getsockname()[1]
            self._started.set()
            await self._stopped.wait()

    async def _relay(self, client: Any) -> None:
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        async with connect(
            f"ws://127.0.0.1:{self.upstream}",
            subprotocols=[SUBPROTOCOLS[0]],  # type: ignore[list-item]
            max_size=None,
            compression=None,
        ) as server:

            async def pipe(source: Any, sink: Any, keep: Any = None) -> None:
                with contextlib.suppress(ConnectionClosed):
                    async for frame in source:
                        if keep is None or keep(frame):
                            await sink.send(frame)

            former = client.subprotocol == SUBPROTOCOLS[1]
            tasks = [
                asyncio.create_task(pipe(client, server)),
                asyncio.create_task(pipe(server, client, known_to_v1 if former else None)),
            ]
            _done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for task in pending:
                task.cancel()
