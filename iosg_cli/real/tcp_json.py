"""The ``tcp-json`` robot: iosg sends each primitive to a controller over TCP, one JSON object per line.

Protocol (version 1). The controller (a ROS node, a vendor SDK script, anything) listens on a TCP port;
iosg connects as the client. Both sides send UTF-8 JSON objects, one per line, each ending in ``"\\n"``;
a line is at most 1 MiB.

1. On connecting, iosg sends ``{"type": "hello", "protocol": "iosg-tcp-json", "version": 1}``;
   the controller answers ``{"ok": true}`` (it may add fields, e.g. ``"robot": "ur5e"``), or
   ``{"ok": false, "error": "text"}`` to refuse (e.g. an unsupported version).
2. For each primitive iosg sends ``{"type": "push" | "grasp", "id": N, ...}`` where ``...`` are the fields
   of ``RobotCommand.to_dict()``: ``kind``, ``index``, ``position`` [x, y, z], ``yaw``, ``direction``
   [dx, dy], ``length``, ``depth``, ``free_height``, ``end`` [x, y, z] and ``waypoints``, a list of
   ``{"position": [x, y, z], "yaw": r, "gripper": "open" | "closed" | "close", "speed": "normal" | "slow"}``
   (robot frame, metres, radians; ``close``: close the fingers after reaching that point).
   The controller executes the motion and answers ``{"id": N, "ok": true, "held": bool}``, optionally
   with ``"held_target": bool | null`` (null or absent: it cannot tell) and ``"detail": {...}``
   (recorded with the step). To refuse or report a failed motion: ``{"id": N, "ok": false, "error": "text"}``;
   the run then stops.
3. ``{"type": "stop", "id": N}``: halt any motion and keep what is held; any answer will do (iosg waits
   at most 2 s). It is sent after a fault, an interruption or the end of the run, possibly while a
   motion is still running: a controller that can should read it while it moves.
4. ``{"type": "bye"}``: iosg is closing the connection; no answer.

``id`` starts at 1 and grows by one per command or stop. iosg waits ``connect_timeout`` seconds for the hello's
answer and ``timeout`` seconds for each other reply; a late, malformed or mismatched reply (a number that is not
finite, NaN or Infinity, counts as malformed), or a closed connection, stops the run with a ``RobotError``
(after a late or malformed reply iosg sends a stop without waiting for its answer, then closes).
"""

from __future__ import annotations

import json
import math
import socket
import time

from iosg_cli.real.drivers import DriverContext, RobotCommand, RobotError, RobotReply

PROTOCOL = "iosg-tcp-json"
VERSION = 1
MAX_LINE = 1 << 20          # bytes in one reply line
STOP_WAIT = 2.0             # seconds stop() waits for an answer
EXCERPT = 200               # characters of a bad reply quoted in an error

FIX_CONTROLLER = "check the controller's log; it must answer as described in the tcp-json protocol"


def _excerpt(data: bytes | str) -> str:
    """At most ``EXCERPT`` characters of a reply, quoted."""
    text = data.decode("utf-8", "replace") if isinstance(data, bytes) else data
    text = text.rstrip("\r\n")
    return repr(text[:EXCERPT]) + (" ..." if len(text) > EXCERPT else "")


class _NotFinite(ValueError):
    """A reply holds NaN, Infinity or a number too large for a float."""


def _refuse_constant(name: str):
    raise _NotFinite(name)


def _finite_float(text: str) -> float:
    number = float(text)
    if not math.isfinite(number):
        raise _NotFinite(text)
    return number


def loads_finite(text: str):
    """``json.loads`` that refuses non-finite numbers (``_NotFinite``) instead of reading them as NaN or inf."""
    return json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)


def _option(value, kind, name: str, what: str, lo: float, hi: float):
    """A numeric option, checked: ``kind(value)`` within [lo, hi]."""
    from iosg_cli.errors import IosgError

    try:
        number = kind(value)
    except (TypeError, ValueError):
        number = None
    if number is None or isinstance(value, bool) or not lo <= number <= hi:
        raise IosgError(f"{name}={value!r} is not {what}", source="--robot-opt", fix=f"give {name}= {what}")
    return number


class TcpJsonRobot:
    """A robot behind a controller that speaks the tcp-json protocol (see the module docstring)."""

    name = "tcp-json"

    def __init__(self, context: DriverContext, host: str = "127.0.0.1", port: int = 5555, timeout: float = 60.0,
                 connect_timeout: float = 5.0):
        self.context = context
        self.host = str(host)
        self.port = _option(port, int, "port", "a port number from 1 to 65535", 1, 65535)
        self.timeout = _option(timeout, float, "timeout", "seconds, more than 0", 1e-3, 1e6)
        self.connect_timeout = _option(connect_timeout, float, "connect_timeout", "seconds, more than 0", 1e-3, 1e6)
        self.source = f"robot tcp-json {self.host}:{self.port}"
        self.controller: dict = {}          # the controller's hello answer
        self._sock: socket.socket | None = None
        self._buffer = bytearray()
        self._next_id = 1
        self._closed = False
        self._connect()

    # -- the Robot protocol -------------------------------------------------------------------------

    def execute(self, command: RobotCommand) -> RobotReply:
        """Send one primitive and wait for the controller's reply."""
        if command.kind not in ("push", "grasp", "place"):
            raise RobotError(f"unknown primitive kind {command.kind!r}", source=self.source,
                             fix="this is a bug in iosg: only push, grasp and place are sent")
        what = f"{command.kind} #{command.index}"
        self._require_connection(what)
        message_id = self._take_id()
        self._send({"type": command.kind, "id": message_id, **command.to_dict()}, what)
        raw, reply = self._read_reply(self.timeout, what)
        return self._parse_reply(raw, reply, message_id, what)

    def stop(self) -> None:
        """Best effort: ask the controller to stop and wait up to 2 s for an answer; never raises."""
        if self._sock is None:
            return
        try:
            self._send({"type": "stop", "id": self._take_id()}, "stop")
            self._read_reply(STOP_WAIT, "stop")
        except Exception:       # the run is already stopping: nothing here may hide its cause
            self._drop()

    def close(self) -> None:
        """Say bye and close the socket; idempotent."""
        self._closed = True
        if self._sock is None:
            return
        try:
            self._sock.sendall(b'{"type":"bye"}\n')
        except OSError:
            pass
        self._drop()

    # -- connection ---------------------------------------------------------------------------------

    def _connect(self) -> None:
        """Open the connection and exchange the hello."""
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout)
        except socket.timeout:
            raise self._cannot_connect(f"no answer within {self.connect_timeout:g} s") from None
        except OSError as exc:
            raise self._cannot_connect(exc.strerror or str(exc)) from None
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock
        self._send({"type": "hello", "protocol": PROTOCOL, "version": VERSION}, "hello")
        raw, reply = self._read_reply(self.connect_timeout, "hello", "connect_timeout")
        if not isinstance(reply.get("ok"), bool):
            self._abandon()
            raise self._malformed(raw, "hello", "no boolean \"ok\"")
        if not reply["ok"]:
            self._drop()
            raise RobotError(f"the controller refused the hello: {reply.get('error', 'no reason given')}",
                             source=self.source, fix=f"run a controller that speaks {PROTOCOL} version {VERSION}")
        self.controller = reply

    def _cannot_connect(self, reason: str) -> RobotError:
        return RobotError(f"cannot connect to the controller at {self.host}:{self.port}: {reason}",
                          source=self.source, fix="start the controller before iosg, or check the robot's host and "
                          "port options")

    def _require_connection(self, what: str) -> None:
        if self._sock is None:
            state = "was closed" if self._closed else "was lost after an earlier error"
            raise RobotError(f"cannot send {what}: the connection to the controller {state}",
                             source=self.source, fix="restart the run once the controller is ready")

    def _drop(self) -> None:
        """Close an unusable socket and forget any buffered bytes."""
        sock, self._sock = self._sock, None
        self._buffer.clear()
        if sock is not None:
            try:
                sock.close()
            except OSError:
                pass

    def _abandon(self) -> None:
        """Give up on a connection that still stands but cannot be trusted (no reply in time, a malformed one):
        tell the controller to stop, without waiting, then close it."""
        if self._sock is not None:
            try:
                self._sock.settimeout(0.5)
                self._sock.sendall(json.dumps({"type": "stop", "id": self._take_id()}).encode("utf-8") + b"\n")
            except OSError:
                pass
        self._drop()

    def _take_id(self) -> int:
        message_id = self._next_id
        self._next_id += 1
        return message_id

    # -- lines --------------------------------------------------------------------------------------

    def _send(self, message: dict, what: str) -> None:
        try:
            line = json.dumps(message, separators=(",", ":"), allow_nan=False) + "\n"
        except ValueError:
            raise RobotError(f"{what} has a value that is not finite; it was not sent", source=self.source,
                             fix="this is a bug in the policy or the calibration") from None
        try:
            self._sock.sendall(line.encode("utf-8"))
        except OSError as exc:
            self._drop()
            raise self._closed_by_controller(what, exc) from None

    def _read_reply(self, timeout: float, what: str, option: str = "timeout") -> tuple[bytes, dict]:
        """The next line as (raw bytes, JSON object); closes the socket on any failure. ``option`` is the robot
        option that sets ``timeout`` (named when the reply is late)."""
        raw = self._read_line(timeout, what, option)
        try:
            reply = loads_finite(raw.decode("utf-8"))
        except _NotFinite as exc:
            self._abandon()
            raise self._malformed(raw, what, f"the number {exc} is not finite") from None
        except (UnicodeDecodeError, ValueError):
            self._abandon()
            raise self._malformed(raw, what, "not JSON") from None
        if not isinstance(reply, dict):
            self._abandon()
            raise self._malformed(raw, what, "not a JSON object")
        return raw, reply

    def _read_line(self, timeout: float, what: str, option: str) -> bytes:
        deadline = time.monotonic() + timeout
        while True:
            end = self._buffer.find(b"\n")
            if end > MAX_LINE or (end < 0 and len(self._buffer) > MAX_LINE):
                raw = bytes(self._buffer[:EXCERPT * 4])
                self._abandon()
                raise self._malformed(raw, what, "a line over 1 MiB")
            if end >= 0:
                raw = bytes(self._buffer[:end])
                del self._buffer[:end + 1]
                return raw
            self._receive(deadline, timeout, what, option)

    def _receive(self, deadline: float, timeout: float, what: str, option: str) -> None:
        """Read more bytes into the buffer before ``deadline``."""
        remaining = deadline - time.monotonic()
        try:
            if remaining <= 0:
                raise socket.timeout
            self._sock.settimeout(remaining)
            chunk = self._sock.recv(65536)
        except socket.timeout:
            self._abandon()
            raise RobotError(f"no reply within {timeout:g} s to {what}", source=self.source,
                             fix=f"check that the controller is running and answering; raise the robot's "
                             f"{option} option (--robot-opt {option}=SECONDS) if it needs longer") from None
        except OSError as exc:
            self._drop()
            raise self._closed_by_controller(what, exc) from None
        if not chunk:
            self._drop()
            raise self._closed_by_controller(what, None)
        self._buffer += chunk

    # -- replies ------------------------------------------------------------------------------------

    def _parse_reply(self, raw: bytes, reply: dict, message_id: int, what: str) -> RobotReply:
        if reply.get("id") != message_id or isinstance(reply.get("id"), bool):
            self._abandon()
            raise self._malformed(raw, what, f"expected id {message_id}, got {reply.get('id')!r}")
        if not isinstance(reply.get("ok"), bool):
            self._abandon()
            raise self._malformed(raw, what, "no boolean \"ok\"")
        if not reply["ok"]:
            raise RobotError(f"the controller refused {what}: {reply.get('error') or 'no reason given'}",
                             source=self.source, fix="check that the motion is reachable (calibration, "
                             "workspace limits) and see the controller's log")
        held, held_target, detail = reply.get("held"), reply.get("held_target"), reply.get("detail", {})
        problem = ("no boolean \"held\"" if not isinstance(held, bool) else
                   "\"held_target\" is not true, false or null" if not isinstance(held_target, (bool, type(None)))
                   else "\"detail\" is not an object" if not isinstance(detail, dict) else None)
        if problem:
            self._abandon()
            raise self._malformed(raw, what, problem)
        return RobotReply(held=held, held_target=held_target, detail=dict(detail))

    def _malformed(self, raw: bytes, what: str, problem: str) -> RobotError:
        return RobotError(f"malformed reply to {what} ({problem}): {_excerpt(raw)}", source=self.source,
                          fix=FIX_CONTROLLER)

    def _closed_by_controller(self, what: str, exc: OSError | None) -> RobotError:
        reason = f" ({exc.strerror or exc})" if exc is not None else ""
        return RobotError(f"the controller closed the connection{reason} during {what}",
                          source=self.source, fix="check the controller's log for why it stopped, then restart "
                          "it and the run")
