"""The Socket.IO server the Udacity simulator connects to (``deepguard serve udacity``).

**Protocol revision.** The simulator's client (the Unity "SocketIO for Unity" asset, 2014,
built on WebSocketSharp) connects straight over a WebSocket to
``ws://127.0.0.1:4567/socket.io/?EIO=4&transport=websocket``, pings the server itself and never
sends a Socket.IO CONNECT packet: that is Engine.IO revision 3 / Socket.IO revision 4 (the
protocol of python-socketio 4.x and python-engineio 3.x), although its URL says ``EIO=4``.
python-socketio 5 / python-engineio 4 speak revision 4 / 5 and do not talk with it (the usual
"``GET /socket.io/?EIO=4&transport=websocket`` 400/404" loop), and python-engineio 3.14 refuses
any URL that says ``EIO=4``: :class:`SimulatorHandshake` rewrites the simulator's ``EIO=4`` to
the ``EIO=3`` it speaks before the request reaches Engine.IO.

**Server.** Eventlet's WSGI server, as SelfOracle's and ThirdEye's ``drive.py`` use: the
simulator only speaks WebSocket, and python-engineio 3.x serves WebSockets only in eventlet or
gevent mode (its threading mode is long-polling only). Eventlet runs without monkey patching,
so the server also runs in a thread of an ordinary process (:meth:`UdacityServer.start`). It
listens on 127.0.0.1 only.

**Sessions.** One simulator at a time: a new connection starts a new run (the bridge resets
the ADS, the monitor and the enforcer) and replaces an older connection, which is closed (a
simulator that crashed without closing its socket does not lock the bridge out; there is no
ping-timeout task). Events are handled one at a time, in order. Every telemetry gets exactly
one reply: the simulator sends its next frame only when it has one. WebSocket messages up to
``max_message_bytes`` (16 MiB) are read, so an oversized image is answered fail-safe; a larger
message is refused by the transport (the connection is closed, the server stays up).

>>> server = UdacityServer(bridge=None, port=0)
>>> server.host, server.max_message_bytes
('127.0.0.1', 16777216)
"""

from __future__ import annotations

import functools
import logging
import re
import threading
import time
import warnings
from collections.abc import Callable
from typing import Any

from .protocol import STEER, TELEMETRY

__all__ = ["HOST", "SimulatorHandshake", "UdacityServer"]

_log = logging.getLogger("deepguard.udacity")

#: The only address the bridge listens on.
HOST = "127.0.0.1"
#: Largest WebSocket message read (a 10 MB image is 13.4 MB of base64).
MAX_MESSAGE_BYTES = 16 * 1024 * 1024

_EIO4 = re.compile(r"(^|&)EIO=4(?=&|$)")


class SimulatorHandshake:
    """WSGI middleware: ``EIO=4`` in a request's query string becomes ``EIO=3`` (module doc).

    >>> seen = {}
    >>> app = SimulatorHandshake(lambda environ, start: seen.update(environ) or [])
    >>> _ = app({"QUERY_STRING": "EIO=4&transport=websocket"}, None)
    >>> seen["QUERY_STRING"]
    'EIO=3&transport=websocket'
    """

    def __init__(self, app: Callable[..., Any]) -> None:
        self.app = app

    def __call__(self, environ: dict[str, Any], start_response: Callable[..., Any]) -> Any:
        query = environ.get("QUERY_STRING", "")
        if "EIO=4" in query:
            environ["QUERY_STRING"] = _EIO4.sub(r"\1EIO=3", query)
        return self.app(environ, start_response)


#: eventlet's multi-line notice on import that it is maintained in bugfix mode only (the
#: simulator's Socket.IO revision needs python-socketio 4.x, whose server runs on eventlet).
EVENTLET_NOTICE = r"\s*Eventlet is deprecated"


def import_quietly(module: str) -> Any:
    """``import module`` without eventlet's deprecation notice (python-socketio 4.x imports
    eventlet too, also for the client ``replay-udacity`` uses); other warnings pass.

    >>> import_quietly("json").__name__
    'json'
    """
    import importlib

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=EVENTLET_NOTICE)
        return importlib.import_module(module)


def _import_eventlet() -> Any:
    eventlet = import_quietly("eventlet")
    import_quietly("eventlet.wsgi")
    return eventlet


class UdacityServer:
    """The bridge (:class:`~.bridge.UdacityBridge`) behind a Socket.IO server on 127.0.0.1.

    ``serve()`` runs in the calling thread until ``stop`` is set, ``duration`` seconds have
    passed or Ctrl-C; ``start()`` runs it in a thread of its own and returns once the port is
    bound (``port=0`` picks a free one; :attr:`port` is then the bound one); ``stop()`` ends
    it, closing the connections.
    """

    def __init__(
        self, bridge: Any, port: int = 4567, max_message_bytes: int = MAX_MESSAGE_BYTES
    ) -> None:
        self.bridge = bridge
        self.host = HOST
        self.port = port
        self.max_message_bytes = max_message_bytes
        self.active_sid: str | None = None
        self.replaced = 0
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None
        self.sio: Any = None

    # ------------------------------------------------------------------ the Socket.IO app
    def build_app(self) -> Any:
        """The WSGI application: the handshake fix around python-socketio's app."""
        socketio = import_quietly("socketio")
        WebSocketWSGI = import_quietly("engineio.async_drivers.eventlet").WebSocketWSGI  # noqa: N806

        sio = socketio.Server(
            async_mode="eventlet",
            async_handlers=False,  # one event at a time, in order
            always_connect=True,  # Socket.IO's CONNECT before our first steer
            max_http_buffer_size=self.max_message_bytes,
            monitor_clients=False,  # no endless background task (a newer connection replaces)
            logger=False,
            engineio_logger=False,
        )
        # read WebSocket messages up to max_message_bytes (eventlet's default stops at 8 MiB)
        sio.eio._async = dict(
            sio.eio._async,
            websocket=functools.partial(WebSocketWSGI, max_frame_length=self.max_message_bytes),
        )
        sio.on("connect", self._on_connect)
        sio.on("disconnect", self._on_disconnect)
        sio.on(TELEMETRY, self._on_telemetry)
        self.sio = sio
        return SimulatorHandshake(socketio.WSGIApp(sio))

    def _emit(self, event: str, data: dict[str, str], sid: str) -> None:
        try:
            self.sio.emit(event, data, room=sid)
        except Exception as exc:  # noqa: BLE001 - a client that went away meanwhile
            _log.warning("could not send %s to %s: %s", event, sid, exc)

    def _on_connect(self, sid: str, environ: dict[str, Any]) -> None:
        old, self.active_sid = self.active_sid, sid
        if old is not None:
            self.replaced += 1
            _log.warning("a new simulator connection replaces %s", old)
            try:
                self.sio.disconnect(old)
            except Exception as exc:  # noqa: BLE001
                _log.warning("closing %s failed: %s", old, exc)
        _log.info("simulator connected (%s): a new run", sid)
        self._emit(STEER, self.bridge.connect(), sid)

    def _on_disconnect(self, sid: str) -> None:
        if sid == self.active_sid:
            self.active_sid = None
            _log.info("simulator disconnected (%s)", sid)

    def _on_telemetry(self, sid: str, *data: Any) -> None:
        if sid != self.active_sid:
            return  # a replaced connection, being closed
        # one argument from the simulator; none or several is a malformed telemetry, answered
        event, reply = self.bridge.handle(data[0] if len(data) == 1 else list(data) or None)
        self._emit(event, reply, sid)

    # ------------------------------------------------------------------ running
    def serve(
        self,
        duration: float | None = None,
        ready: Callable[[int], object] | None = None,
    ) -> None:
        """Serve until :meth:`stop`, ``duration`` seconds, or ``KeyboardInterrupt`` (re-raised
        after the connections are closed)."""
        eventlet = _import_eventlet()
        app = self.build_app()
        sock = eventlet.listen((self.host, self.port))
        self.port = sock.getsockname()[1]
        pool = eventlet.GreenPool()
        server = eventlet.spawn(
            eventlet.wsgi.server, sock, app, log=_log, log_output=False, custom_pool=pool
        )
        _log.info("listening on %s:%d", self.host, self.port)
        self._ready.set()
        if ready is not None:
            ready(self.port)
        deadline = None if duration is None else time.monotonic() + duration
        try:
            while not self._stop.is_set() and not server.dead:
                if deadline is not None and time.monotonic() >= deadline:
                    break
                eventlet.sleep(0.02)
        finally:
            self._shutdown(eventlet, server, pool, sock)

    def _shutdown(self, eventlet: Any, server: Any, pool: Any, sock: Any) -> None:
        sid, self.active_sid = self.active_sid, None
        if sid is not None:
            try:
                self.sio.disconnect(sid)
            except Exception:  # noqa: BLE001, S110 - closing anyway
                pass
        eventlet.sleep(0)
        for green in list(pool.coroutines_running):
            green.kill()
        server.kill()
        try:
            sock.close()
        except OSError:
            pass

    def start(self, timeout: float = 10.0) -> UdacityServer:
        """Run :meth:`serve` in a daemon thread; returns once listening."""

        def run() -> None:
            try:
                self.serve()
            except BaseException as exc:  # noqa: BLE001 - reported by start()
                self._failure = exc
                self._ready.set()

        _import_eventlet()  # here: a first import inside the thread delays its exit by seconds
        self._stop.clear()
        self._ready.clear()
        self._thread = threading.Thread(target=run, name="deepguard-udacity", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout) or self._failure is not None:
            raise RuntimeError(f"the Udacity bridge did not start: {self._failure!r}")
        return self

    def request_stop(self) -> None:
        """Ask :meth:`serve` to end after the frame in progress (safe in a signal handler)."""
        self._stop.set()

    def stop(self, timeout: float = 10.0) -> None:
        """End :meth:`serve` (from another thread) and wait for it."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def __enter__(self) -> UdacityServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
