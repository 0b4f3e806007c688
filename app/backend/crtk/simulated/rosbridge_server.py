"""A rosbridge v2 protocol server that forwards to the ROS 1 graph (rospy + websockets).

What the tests and ``ddpmi dvrk-sim --rosbridge-port`` need of ``rosbridge_server`` (which does
not install from Debian or PyPI): ops ``advertise``, ``unadvertise``, ``publish``,
``subscribe`` (with ``throttle_rate``), ``unsubscribe``; JSON text frames; ``uint8[]`` as base64;
``status`` replies on errors. A client subscribing to a latched topic receives the last latched
message at once, as rospy gives a new subscriber. Type strings may be ROS 1 (``pkg/Type``) or
ROS 2 (``pkg/msg/Type``); they must be importable here (crtk_msgs is generated on demand).
Binds 127.0.0.1 unless told otherwise: rosbridge has no authentication. A browser page may
not connect unless its Origin is allowed (``allowed_origins``, none by default): a page the
operator happens to open cannot reach the arm through ``ws://127.0.0.1:9090``. Clients that
are not browsers (roslibpy, the bridge) send no Origin and are served.

Run alone: ``python -m app.backend.crtk.simulated.rosbridge_server --port 9090``.
"""

from __future__ import annotations

import asyncio
import json
import sys
import threading
import time
from typing import Any

from app.backend.crtk._rospy import ensure_node
from app.backend.crtk.msgconv import from_dict, json_default, message_class, normalise_type, to_dict


class _Client:
    """One WebSocket connection and its outgoing queue (drops the oldest when full)."""

    def __init__(self, ws: Any, loop: asyncio.AbstractEventLoop, maxsize: int = 200) -> None:
        self.ws, self.loop = ws, loop
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize=maxsize)
        self.subs: dict[
            str, tuple[str, float, list[float]]
        ] = {}  # id -> (topic, throttle s, [last t])
        self.advertised: set[str] = set()
        self.dropped = 0

    def send_threadsafe(self, text: str) -> None:
        self.loop.call_soon_threadsafe(self._put, text)

    def _put(self, text: str) -> None:
        if self.queue.full():
            self.queue.get_nowait()
            self.dropped += 1
        self.queue.put_nowait(text)

    async def pump(self) -> None:
        while True:
            await self.ws.send(await self.queue.get())


class _Topic:
    """A rospy subscriber shared by every client subscribed to one topic."""

    def __init__(self, server: RosbridgeServer, topic: str, cls: type) -> None:
        self.topic, self.cls, self.server = topic, cls, server
        self.clients: dict[tuple[int, str], tuple[_Client, str]] = {}  # (client, sub id) ->
        self.latched: str | None = None
        self.sub = server.rospy.Subscriber(topic, cls, self._on_message, tcp_nodelay=True)

    def _on_message(self, msg: Any) -> None:
        text = json.dumps(
            {"op": "publish", "topic": self.topic, "msg": to_dict(msg)}, default=json_default
        )
        if getattr(msg, "_connection_header", {}).get("latching") == "1":
            self.latched = text
        now = time.monotonic()
        with self.server.lock:
            targets = list(self.clients.values())
        for client, sub_id in targets:
            _topic, throttle, last = client.subs.get(sub_id, (None, 0.0, [0.0]))
            if throttle and now - last[0] < throttle:
                continue
            last[0] = now
            client.send_threadsafe(text)


class RosbridgeServer:
    """Serve rosbridge v2 on ``host:port`` (0 = a free port) in a background thread.

    Args:
        host: Interface to bind; 127.0.0.1 by default (a warning is printed otherwise).
        port: TCP port, 0 for any free one (see :attr:`port` after :meth:`start`).
        master: ROS master URI (None: ``$ROS_MASTER_URI``).
        allowed_origins: browser origins (``http://host:port``) allowed to connect; a
            handshake with any other ``Origin`` header is refused (HTTP 403).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 9090,
        *,
        master: str | None = None,
        allowed_origins: tuple[str, ...] = (),
    ) -> None:
        self.host, self.port = host, port
        self.allowed_origins = tuple(allowed_origins)
        self.rospy = ensure_node("rosbridge", master)
        self.lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._pubs: dict[
            str, tuple[Any, type, set[int]]
        ] = {}  # topic -> (publisher, cls, client ids)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stopped: asyncio.Future[None] | None = None
        self._thread: threading.Thread | None = None
        if host not in ("127.0.0.1", "localhost", "::1"):
            print(
                f"rosbridge: WARNING binding {host}: anyone who reaches it can move the arm",
                file=sys.stderr,
            )

    # --- lifecycle -----------------------------------------------------------------------------
    def start(self, timeout_s: float = 5.0) -> RosbridgeServer:
        """Start serving; returns once the port is bound."""
        ready = threading.Event()
        errors: list[BaseException] = []
        self._thread = threading.Thread(
            target=self._run, args=(ready, errors), name="rosbridge", daemon=True
        )
        self._thread.start()
        if not ready.wait(timeout_s) or errors:
            raise RuntimeError(
                f"rosbridge server did not start on {self.host}:{self.port}: {errors}"
            )
        return self

    def _run(self, ready: threading.Event, errors: list[BaseException]) -> None:
        from websockets.asyncio.server import serve

        async def main() -> None:
            self._loop = asyncio.get_running_loop()
            self._stopped = self._loop.create_future()
            origins = [None, *self.allowed_origins]  # None: no Origin header (not a browser)
            async with serve(
                self._handle, self.host, self.port, max_size=2**25, origins=origins
            ) as server:
                self.port = server.sockets[0].getsockname()[1]
                ready.set()
                await self._stopped

        try:
            asyncio.run(main())
        except BaseException as exc:  # reported to start()
            errors.append(exc)
            ready.set()

    @property
    def url(self) -> str:
        """``ws://host:port`` of this server."""
        return f"ws://{self.host}:{self.port}"

    def close(self) -> None:
        """Stop serving, drop every rospy subscriber and publisher; idempotent."""
        if self._loop is not None and self._stopped is not None:
            self._loop.call_soon_threadsafe(
                lambda: self._stopped.done() or self._stopped.set_result(None)
            )
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self.lock:
            topics, self._topics = list(self._topics.values()), {}
            pubs, self._pubs = list(self._pubs.values()), {}
        for t in topics:
            t.sub.unregister()
        for pub, _cls, _ids in pubs:
            pub.unregister()

    # --- protocol ------------------------------------------------------------------------------
    async def _handle(self, ws: Any) -> None:
        client = _Client(ws, asyncio.get_running_loop())
        pump = asyncio.create_task(client.pump())
        try:
            async for raw in ws:
                self._dispatch(client, raw)
        except Exception:  # a dropped connection ends the session like a close
            pass
        finally:
            pump.cancel()
            self._forget(client)

    def _status(self, client: _Client, msg_id: Any, text: str, level: str = "error") -> None:
        client._put(json.dumps({"op": "status", "level": level, "msg": text, "id": msg_id}))

    def _dispatch(self, client: _Client, raw: str | bytes) -> None:
        try:
            msg = json.loads(raw)
            op = msg["op"]
        except (ValueError, KeyError, TypeError):
            self._status(client, None, f"not a rosbridge message: {str(raw)[:80]!r}")
            return
        handler = {
            "subscribe": self._subscribe,
            "unsubscribe": self._unsubscribe,
            "advertise": self._advertise,
            "unadvertise": self._unadvertise,
            "publish": self._publish,
        }.get(op)
        if handler is None:
            self._status(client, msg.get("id"), f"op {op!r} is not supported by this server")
            return
        try:
            handler(client, msg)
        except (ValueError, KeyError, TypeError) as exc:
            self._status(client, msg.get("id"), f"{op} {msg.get('topic')}: {exc}")

    def _resolve_type(self, topic: str, given: str | None) -> type:
        if given:
            return message_class(normalise_type(given))
        import rosgraph

        types = dict(rosgraph.Master("/rosbridge").getTopicTypes())
        if topic not in types:
            raise ValueError("no type given and the topic is unknown to the master")
        return message_class(types[topic])

    def _subscribe(self, client: _Client, msg: dict[str, Any]) -> None:
        topic = msg["topic"]
        sub_id = str(msg.get("id") or f"subscribe:{topic}")
        with self.lock:
            shared = self._topics.get(topic)
        if shared is None:
            cls = self._resolve_type(topic, msg.get("type"))
            shared = _Topic(self, topic, cls)
            with self.lock:
                self._topics[topic] = shared
        elif msg.get("type") and normalise_type(msg["type"]) != shared.cls._type:
            raise ValueError(f"topic has type {shared.cls._type}, not {msg['type']}")
        client.subs[sub_id] = (topic, float(msg.get("throttle_rate") or 0) / 1000.0, [0.0])
        with self.lock:
            shared.clients[(id(client), sub_id)] = (client, sub_id)
        if shared.latched is not None:
            client._put(shared.latched)

    def _unsubscribe(self, client: _Client, msg: dict[str, Any]) -> None:
        ids = (
            [msg["id"]]
            if msg.get("id") in client.subs
            else [i for i, (t, _, _) in client.subs.items() if t == msg.get("topic")]
        )
        for sub_id in ids:
            topic, _, _ = client.subs.pop(sub_id)
            self._drop_subscriber(topic, (id(client), sub_id))

    def _drop_subscriber(self, topic: str, key: tuple[int, str]) -> None:
        with self.lock:
            shared = self._topics.get(topic)
            if shared is None:
                return
            shared.clients.pop(key, None)
            if shared.clients:
                return
            del self._topics[topic]
        shared.sub.unregister()

    def _advertise(self, client: _Client, msg: dict[str, Any]) -> None:
        topic = msg["topic"]
        cls = self._resolve_type(topic, msg.get("type"))
        with self.lock:
            entry = self._pubs.get(topic)
            if entry is not None and entry[1] is not cls:
                raise ValueError(f"already advertised with type {entry[1]._type}")
            if entry is None:
                pub = self.rospy.Publisher(
                    topic,
                    cls,
                    queue_size=int(msg.get("queue_size") or 10),
                    latch=bool(msg.get("latch")),
                )
                entry = self._pubs[topic] = (pub, cls, set())
            entry[2].add(id(client))
        client.advertised.add(topic)

    def _unadvertise(self, client: _Client, msg: dict[str, Any]) -> None:
        topic = msg["topic"]
        client.advertised.discard(topic)
        with self.lock:
            entry = self._pubs.get(topic)
            if entry is None:
                return
            entry[2].discard(id(client))
            if entry[2]:
                return
            del self._pubs[topic]
        entry[0].unregister()

    def _publish(self, client: _Client, msg: dict[str, Any]) -> None:
        topic = msg["topic"]
        if topic not in client.advertised:
            self._advertise(
                client, {"topic": topic, "type": msg.get("type"), "latch": msg.get("latch")}
            )
        with self.lock:
            pub, cls, _ids = self._pubs[topic]
        pub.publish(from_dict(cls, msg.get("msg", {})))

    def _forget(self, client: _Client) -> None:
        for sub_id, (topic, _, _) in list(client.subs.items()):
            self._drop_subscriber(topic, (id(client), sub_id))
        client.subs.clear()
        for topic in list(client.advertised):
            self._unadvertise(client, {"topic": topic})


def main(argv: list[str] | None = None) -> int:
    """``python -m app.backend.crtk.simulated.rosbridge_server [--host H] [--port P] [--ros-master-uri U]``."""
    import dataclasses

    from app.backend.cli.args import parse
    from app.backend.crtk._rospy import RosUnavailable

    @dataclasses.dataclass(frozen=True)
    class Args:
        """A rosbridge v2 server forwarding to a ROS 1 master."""

        host: str = "127.0.0.1"
        """Interface to bind (rosbridge has no authentication: keep it on loopback)."""
        port: int = 9090
        """TCP port."""
        ros_master_uri: str | None = None
        """ROS 1 master; None uses $ROS_MASTER_URI."""

    args = parse(Args, argv, "python -m app.backend.crtk.simulated.rosbridge_server")
    try:
        server = RosbridgeServer(args.host, args.port, master=args.ros_master_uri).start()
    except RosUnavailable as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"rosbridge: serving {server.url}", flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
