"""Where live events go: JSON lines (stdout, a file that survives a crash), a webhook, a
command. Each is a sink with ``open / event / frame / close`` (DESIGN.md, "Streaming"); none
blocks the frame loop for longer than a write."""

from __future__ import annotations

import collections
import json
import os
import subprocess
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any, TextIO

from kinetrack.video import VideoWriter

__all__ = ["ClipSink", "CommandSink", "EventSink", "JsonLinesSink", "MqttSink", "WebhookSink", "parse_mqtt"]


class EventSink:
    """A receiver of the live runner's output. Every method does nothing unless overridden.

    ``open(info)`` once, before the first frame (``info``: the source, its size and frame
    rate); ``event(event)`` for each declaration, as it is made (a JSON-ready dict, see
    :class:`kinetrack.live.LiveRunner`); ``frame(frame, record)`` after each processed frame;
    ``close(summary)`` once, at the end, with what ``run.json`` holds.
    """

    def open(self, info: dict[str, Any]) -> None:
        pass

    def event(self, event: dict[str, Any]) -> None:
        pass

    def frame(self, frame: Any, record: Any) -> None:
        pass

    def close(self, summary: dict[str, Any]) -> None:
        pass


class JsonLinesSink(EventSink):
    """Each event as one JSON line, flushed as it is written; to a file, appended to and
    synced to disk line by line, so that every event emitted before a crash is in it.

    Parameters
    ----------
    target : path-like or text stream
        A file (created, or appended to) or an open stream such as ``sys.stdout``.
    sync : bool
        For a file: ``os.fsync`` after each line.
    append : bool
        For a file: add to what it holds (False: start it afresh).

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> sink = JsonLinesSink(out)
    >>> sink.event({"event": 1, "box": [1.0, 2.0, 3.0, 4.0]})
    >>> out.getvalue()
    '{"event": 1, "box": [1.0, 2.0, 3.0, 4.0]}\\n'
    """

    def __init__(self, target: str | os.PathLike[str] | TextIO, *, sync: bool = True, append: bool = True) -> None:
        self._own = isinstance(target, (str, os.PathLike))
        if self._own:
            path = Path(target)
            if path.is_dir():
                raise ValueError(f"events file must be a file; {path} is a folder")
            path.parent.mkdir(parents=True, exist_ok=True)
            self._stream: TextIO = path.open("a" if append else "w", encoding="utf-8")
        else:
            self._stream = target
        self._sync = sync and self._own
        self.path = Path(target) if self._own else None

    def event(self, event: dict[str, Any]) -> None:
        self._stream.write(json.dumps(event) + "\n")
        self._stream.flush()
        if self._sync:
            os.fsync(self._stream.fileno())

    def close(self, summary: dict[str, Any]) -> None:
        if self._own:
            self._stream.close()


class WebhookSink(EventSink):
    """POST each event as JSON to a URL, from a thread of its own: a slow or unreachable
    receiver never holds up the frame loop. A failed POST (a network error, an HTTP status of
    400 or more) is retried after 0.5 s, 1 s, 2 s, ... up to ``retries`` times, then counted in
    :attr:`failed`. At most ``capacity`` events wait; beyond that the oldest is given up.

    Parameters
    ----------
    url : str
        ``http://`` or ``https://``.
    timeout : float
        Seconds per POST.
    retries : int
    capacity : int
    drain : float
        Seconds :meth:`close` waits for the events still waiting.
    """

    def __init__(self, url: str, *, timeout: float = 5.0, retries: int = 5, capacity: int = 1000, drain: float = 10.0) -> None:
        if not isinstance(url, str) or not url.startswith(("http://", "https://")):
            raise ValueError(f"webhook url must start with http:// or https://; got {url!r}")
        if not (isinstance(retries, int) and retries >= 0):
            raise ValueError(f"retries must be an integer >= 0; got {retries!r}")
        if not (isinstance(capacity, int) and capacity >= 1):
            raise ValueError(f"capacity must be a positive integer; got {capacity!r}")
        self.url, self.timeout, self.retries, self.drain = url, float(timeout), retries, float(drain)
        self._queue: collections.deque[dict[str, Any]] = collections.deque(maxlen=capacity)
        self._condition = threading.Condition()
        self._closing = False
        self._busy = False
        self.delivered = 0
        """Events the receiver accepted."""
        self.failed = 0
        """Events given up (retries spent, the queue full, or still waiting at close)."""
        self._thread = threading.Thread(target=self._run, name=f"kinetrack webhook {url}", daemon=True)
        self._thread.start()

    def event(self, event: dict[str, Any]) -> None:
        with self._condition:
            if len(self._queue) == self._queue.maxlen:
                self.failed += 1  # the oldest waiting one falls out
            self._queue.append(event)
            self._condition.notify_all()

    def close(self, summary: dict[str, Any]) -> None:
        deadline = time.monotonic() + self.drain
        with self._condition:
            self._condition.wait_for(lambda: not self._queue and not self._busy, max(deadline - time.monotonic(), 0.0))
            self._closing = True
            self.failed += len(self._queue)
            self._queue.clear()
            self._condition.notify_all()
        self._thread.join(timeout=self.timeout + 1.0)

    def _post(self, event: dict[str, Any]) -> bool:
        request = urllib.request.Request(self.url, data=json.dumps(event).encode(), headers={"Content-Type": "application/json"}, method="POST")
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as response:
                return response.status < 400
        except (urllib.error.URLError, OSError, ValueError):
            return False

    def _run(self) -> None:
        while True:
            with self._condition:
                self._condition.wait_for(lambda: self._queue or self._closing)
                if self._closing:
                    return
                event = self._queue.popleft()
                self._busy = True
            ok = self._post(event)
            wait = 0.5
            for _ in range(self.retries):
                if ok:
                    break
                with self._condition:
                    if self._condition.wait_for(lambda: self._closing, wait):
                        break
                wait *= 2
                ok = self._post(event)
            with self._condition:
                self.delivered += ok
                self.failed += not ok
                self._busy = False
                self._condition.notify_all()


class CommandSink(EventSink):
    """Run a command for each event (``sh -c COMMAND`` on POSIX), the event's JSON on its
    standard input and in the ``KINETRACK_EVENT`` environment variable. The command runs on
    its own: the frame loop does not wait for it; :meth:`close` waits for those still running
    (at most ``drain`` seconds, then they are killed).

    Parameters
    ----------
    command : str
    drain : float
    """

    def __init__(self, command: str, *, drain: float = 10.0) -> None:
        if not isinstance(command, str) or not command.strip():
            raise ValueError(f"command must be a non-empty string; got {command!r}")
        self.command, self.drain = command, float(drain)
        self._running: list[subprocess.Popen] = []
        self.started = 0
        self.failed = 0
        """Commands that could not start or exited with a non-zero status."""

    def event(self, event: dict[str, Any]) -> None:
        self._reap()
        text = json.dumps(event)
        try:
            process = subprocess.Popen(self.command, shell=True, stdin=subprocess.PIPE, stdout=2, env={**os.environ, "KINETRACK_EVENT": text})  # the user's own command, as Motion's on_event_start
        except OSError:
            self.failed += 1
            return
        self.started += 1
        try:
            process.stdin.write(text.encode() + b"\n")
            process.stdin.close()
        except OSError:  # it exited without reading its input
            pass
        self._running.append(process)

    def _reap(self) -> None:
        still = []
        for process in self._running:
            code = process.poll()
            if code is None:
                still.append(process)
            elif code != 0:
                self.failed += 1
        self._running = still

    def close(self, summary: dict[str, Any]) -> None:
        deadline = time.monotonic() + self.drain
        for process in self._running:
            try:
                process.wait(timeout=max(deadline - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        self._reap()


def parse_mqtt(target: str) -> tuple[str, int, str]:
    """``HOST[:PORT]/TOPIC`` as ``(host, port, topic)`` (port 1883 by default).

    Examples
    --------
    >>> parse_mqtt("broker.local/kinetrack/events"), parse_mqtt("127.0.0.1:1884/cam1")
    (('broker.local', 1883, 'kinetrack/events'), ('127.0.0.1', 1884, 'cam1'))
    """
    address, _, topic = target.partition("/")
    host, _, port = address.partition(":")
    if not host or not topic or (port and not port.isdigit()):
        raise ValueError(f"mqtt target must look like HOST[:PORT]/TOPIC, e.g. broker.local/kinetrack/events; got {target!r}")
    return host, int(port) if port else 1883, topic


class MqttSink(EventSink):
    """Publish each event as JSON on an MQTT topic (Home Assistant and most home-automation
    set-ups listen there), QoS 1, with paho-mqtt's network loop on its own thread: a slow or
    lost broker never holds up the frame loop, and paho reconnects a lost connection (events
    published meanwhile wait in its queue). Needs the ``live`` extra
    (``pip install "kinetrack[live]"``).

    Parameters
    ----------
    target : str
        ``HOST[:PORT]/TOPIC``.
    drain : float
        Seconds :meth:`close` waits for unacknowledged events.
    """

    def __init__(self, target: str, *, drain: float = 10.0) -> None:
        self.host, self.port, self.topic = parse_mqtt(target)
        try:
            from paho.mqtt import client as mqtt
        except ImportError:
            raise ImportError('publishing to MQTT needs paho-mqtt: pip install "kinetrack[live]"') from None
        self.drain = float(drain)
        self._client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=f"kinetrack-{os.getpid()}")
        self._client.connect_async(self.host, self.port)
        self._client.loop_start()
        self._messages: list[Any] = []  # published, not yet acknowledged
        self.sent = 0
        """Events handed to the client."""
        self.failed = 0
        """Events the broker had not acknowledged at :meth:`close`."""

    def event(self, event: dict[str, Any]) -> None:
        self._messages.append(self._client.publish(self.topic, json.dumps(event), qos=1))
        self.sent += 1
        self._messages = [m for m in self._messages if not m.is_published()]

    def close(self, summary: dict[str, Any]) -> None:
        deadline = time.monotonic() + self.drain
        for message in self._messages:
            try:
                message.wait_for_publish(timeout=max(deadline - time.monotonic(), 0.0))
            except (RuntimeError, ValueError):  # not connected: it stays unpublished
                pass
        self.failed = sum(not m.is_published() for m in self._messages)
        self._client.disconnect()
        self._client.loop_stop()


class ClipSink(EventSink):
    """A short video around each event: the ``seconds`` of frames before it (kept in a ring
    buffer) and after it, as ``clips/NNNN.mp4`` in ``folder``, renamed into place when done
    (a clip cut short by the end of the watch is kept, shorter). Memory: ``seconds`` × frame
    rate frames (e.g. 50 frames of 1280x720, 140 MB, for 2 s at 25 frames/s). The frames are the
    processed ones, written at the stream's frame rate: where frames were dropped, a clip plays
    faster than life. It adds ``clip`` (the path in ``folder``) to each event: the runner gives
    it every event before the sinks that write events.

    Parameters
    ----------
    folder : path-like
    seconds : float
        Before and after the event.
    """

    def __init__(self, folder: str | os.PathLike[str], seconds: float) -> None:
        if not (isinstance(seconds, (int, float)) and seconds > 0):
            raise ValueError(f"seconds must be positive; got {seconds!r}")
        self.folder, self.seconds = Path(folder), float(seconds)
        self._ring: collections.deque[Any] = collections.deque()
        self._open: list[list[Any]] = []  # [writer, frames still to write]
        self._fps = 25.0
        self.paths: list[Path] = []

    def open(self, info: dict[str, Any]) -> None:
        self._fps = float(info.get("fps") or 25.0)
        self._ring = collections.deque(maxlen=max(round(self.seconds * self._fps), 1))
        (self.folder / "clips").mkdir(parents=True, exist_ok=True)

    def event(self, event: dict[str, Any]) -> None:
        path = self.folder / "clips" / f"{event['event']:04d}.mp4"
        writer = VideoWriter(path, fps=self._fps)
        for image in self._ring:  # the frames before, the declaring one not yet among them
            writer.write(image)
        self._open.append([writer, self._ring.maxlen + 1])
        self.paths.append(path)
        event["clip"] = str(path.relative_to(self.folder))

    def frame(self, frame: Any, record: Any) -> None:
        self._ring.append(frame.image)
        still = []
        for entry in self._open:
            entry[0].write(frame.image)
            entry[1] -= 1
            if entry[1] > 0:
                still.append(entry)
            else:
                entry[0].close()
        self._open = still

    def close(self, summary: dict[str, Any]) -> None:
        for writer, _ in self._open:
            writer.close()
        self._open = []
