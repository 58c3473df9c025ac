"""A loopback tcp-json controller for tests: answers iosg's commands well or badly, and records them."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time

BEHAVIOURS = ("normal", "silent", "malformed", "refuses", "closes", "slow")


class Controller:
    """A threaded server on 127.0.0.1 (a free port) speaking the tcp-json protocol; use it with ``with``.

    ``behaviour`` says how it answers commands (the hello is always accepted unless ``hello`` is given):
    normal: ``ok`` with ``held`` taken in turn from ``held`` per grasp (False once used up), False for
    pushes; silent: never answers commands nor stop; malformed: answers each command with the line
    ``garbage``; refuses: ``ok: false, error: "outside joint limits"``; closes: answers ``close_after``
    commands normally, then closes the connection on the next one (with a TCP reset when ``reset``);
    slow: each motion takes ``delay`` seconds before its normal answer, and a stop read meanwhile halts it
    (the motion then gets no answer; it is counted in ``halted``).
    ``received`` lists every message read, parsed (a line that is not JSON is kept as text).
    """

    def __init__(self, behaviour: str = "normal", held: list[bool] | tuple = (), garbage: str = "this is not json",
                 close_after: int = 0, reset: bool = False, hello: dict | None = None,
                 extra: dict | None = None, delay: float = 30.0):
        if behaviour not in BEHAVIOURS:
            raise ValueError(f"unknown behaviour {behaviour!r}")
        self.behaviour = behaviour
        self.held = list(held)
        self.garbage = garbage
        self.close_after = close_after
        self.reset = reset
        self.hello = hello if hello is not None else {"ok": True, "robot": "loopback"}
        self.extra = dict(extra or {})
        self.delay = delay
        self.received: list = []
        self.commands_seen = 0
        self.halted = 0
        self._moving: dict = {}             # connection -> (time the motion ends, its message), for slow
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind(("127.0.0.1", 0))
        self._listener.listen(4)
        self._listener.settimeout(0.05)
        self.port = self._listener.getsockname()[1]
        self._connections: list[socket.socket] = []
        self._threads: list[threading.Thread] = []
        self._accept_thread = threading.Thread(target=self._accept_loop, daemon=True)

    # -- life -------------------------------------------------------------------------------------

    def __enter__(self) -> "Controller":
        self._accept_thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop accepting, close every connection and join the threads."""
        self._stopping.set()
        if self._accept_thread.is_alive():
            self._accept_thread.join(2.0)
        self._listener.close()
        with self._lock:
            connections, threads = list(self._connections), list(self._threads)
        for conn in connections:
            _close_quietly(conn)
        for thread in threads:
            thread.join(2.0)

    # -- what tests look at -----------------------------------------------------------------------

    def messages(self, kind: str | None = None) -> list:
        """The received messages (of one ``type`` when ``kind`` is given)."""
        with self._lock:
            items = list(self.received)
        return [m for m in items if kind is None or (isinstance(m, dict) and m.get("type") == kind)]

    def wait_for(self, kind: str, count: int = 1, timeout: float = 2.0) -> list:
        """Wait until ``count`` messages of ``kind`` arrived (they may lag behind the client); returns them."""
        deadline = time.monotonic() + timeout
        while len(self.messages(kind)) < count and time.monotonic() < deadline:
            time.sleep(0.01)
        return self.messages(kind)

    # -- serving ----------------------------------------------------------------------------------

    def _accept_loop(self) -> None:
        while not self._stopping.is_set():
            try:
                conn, _ = self._listener.accept()
            except socket.timeout:
                continue
            except OSError:
                return
            conn.settimeout(0.05)
            thread = threading.Thread(target=self._serve, args=(conn,), daemon=True)
            with self._lock:
                self._connections.append(conn)
                self._threads.append(thread)
            thread.start()

    def _serve(self, conn: socket.socket) -> None:
        buffer = b""
        try:
            while not self._stopping.is_set():
                self._finish_motion(conn)
                try:
                    chunk = conn.recv(65536)
                except socket.timeout:
                    continue
                if not chunk:
                    return
                buffer += chunk
                while b"\n" in buffer:
                    line, buffer = buffer.split(b"\n", 1)
                    if not self._handle(conn, line):
                        return
        except OSError:
            return
        finally:
            _close_quietly(conn)

    def _handle(self, conn: socket.socket, line: bytes) -> bool:
        """Record and answer one line; False once the connection is to be closed."""
        message = _parse(line)
        with self._lock:
            self.received.append(message)
        kind = message.get("type") if isinstance(message, dict) else None
        if kind == "hello":
            _send(conn, self.hello)
        elif kind in ("push", "grasp"):
            return self._answer_command(conn, message)
        elif kind == "stop" and self.behaviour != "silent":
            if self._moving.pop(conn, None) is not None:
                self.halted += 1
            _send(conn, {"id": message.get("id"), "ok": True})
        return kind != "bye"

    def _answer_command(self, conn: socket.socket, message: dict) -> bool:
        self.commands_seen += 1
        if self.behaviour == "closes" and self.commands_seen > self.close_after:
            if self.reset:
                conn.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            return False
        if self.behaviour == "silent":
            return True
        if self.behaviour == "slow":
            self._moving[conn] = (time.monotonic() + self.delay, message)
            return True
        if self.behaviour == "malformed":
            conn.sendall(self.garbage.encode("utf-8") + b"\n")
        elif self.behaviour == "refuses":
            _send(conn, {"id": message["id"], "ok": False, "error": "outside joint limits"})
        else:
            held = bool(self.held.pop(0)) if message["type"] == "grasp" and self.held else False
            _send(conn, {"id": message["id"], "ok": True, "held": held, **self.extra})
        return True

    def _finish_motion(self, conn: socket.socket) -> None:
        """Answer a slow motion whose time is up."""
        ends, message = self._moving.get(conn, (None, None))
        if ends is not None and time.monotonic() >= ends:
            del self._moving[conn]
            _send(conn, {"id": message["id"], "ok": True, "held": False, **self.extra})


def _parse(line: bytes):
    try:
        return json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return line.decode("utf-8", "replace")


def _send(conn: socket.socket, message: dict) -> None:
    conn.sendall(json.dumps(message).encode("utf-8") + b"\n")


def _close_quietly(conn: socket.socket) -> None:
    try:
        conn.close()
    except OSError:
        pass


def free_port() -> int:
    """A loopback port with nothing listening on it (bound, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]
