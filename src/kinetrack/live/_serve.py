"""Frames served over HTTP with the standard library's server: as an MJPEG stream
(``multipart/x-mixed-replace``, what IP cameras and Motion serve; a camera to rehearse on), and
the watch's live page."""

from __future__ import annotations

import collections
import html
import json
import threading
import time
from collections.abc import Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np

from kinetrack.live._sinks import EventSink
from kinetrack.report import draw_overlay, thumbnail
from kinetrack.video import encode_jpeg

__all__ = ["LivePage", "MjpegServer"]

BOUNDARY = "kinetrackframe"


class _Latest:
    """The newest JPEG of a stream and its number, for any number of clients to wait on."""

    def __init__(self) -> None:
        self._condition = threading.Condition()
        self.current: tuple[int, bytes] | None = None
        self.done = False
        self.clients = 0

    def publish(self, data: bytes) -> None:
        with self._condition:
            k = 0 if self.current is None else self.current[0] + 1
            self.current = (k, data)
            self._condition.notify_all()

    def end(self) -> None:
        with self._condition:
            self.done = True
            self._condition.notify_all()

    def _ready(self, sent: int) -> bool:
        return self.current is not None and self.current[0] > sent

    def next_after(self, sent: int) -> tuple[int, bytes] | None:
        """The newest frame after number ``sent`` once there is one; None when the stream ended."""
        with self._condition:
            self._condition.wait_for(lambda: self._ready(sent) or self.done)
            return self.current if self._ready(sent) else None

    def serve(self, handler: BaseHTTPRequestHandler) -> None:
        """Answer ``handler``'s request with the stream, as multipart JPEG, until it ends or
        the client goes."""
        handler.send_response(200)
        handler.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
        handler.send_header("Cache-Control", "no-cache")
        handler.end_headers()
        with self._condition:
            self.clients += 1
        try:
            sent = -1
            while (frame := self.next_after(sent)) is not None:
                sent, data = frame
                handler.wfile.write(f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(data)}\r\n\r\n".encode() + data + b"\r\n")
                handler.wfile.flush()
        except OSError:  # the client went away
            pass
        finally:
            with self._condition:
                self.clients -= 1


class MjpegServer:
    """Serve ``frames`` as a live MJPEG stream at ``fps``, like a camera: the stream's clock
    starts when the first client connects, every client sees the frame of the moment, and the
    stream ends (connections close) after the last frame, unless ``loop``.

    Parameters
    ----------
    frames : sequence of ndarray, shape (H, W, 3), RGB
    fps : float
    host : str
        Default loopback only.
    port : int
        0: any free port (see :attr:`url`).
    loop : bool
        Start again from the first frame after the last.
    quality : int
        JPEG quality.

    Examples
    --------
    >>> import numpy as np
    >>> from kinetrack.video import open_video
    >>> frames = [np.full((48, 64, 3), 10 * k, np.uint8) for k in range(5)]
    >>> with MjpegServer(frames, fps=50) as server, open_video(server.url) as video:
    ...     video.size, len([f for f in video])
    ((64, 48), 5)
    """

    def __init__(self, frames: Sequence[np.ndarray], *, fps: float, host: str = "127.0.0.1", port: int = 0, loop: bool = False, quality: int = 85) -> None:
        if len(frames) == 0:
            raise ValueError("frames must hold at least one frame")
        if not fps > 0:
            raise ValueError(f"fps must be positive; got {fps!r}")
        self._frames, self.fps, self.loop, self.quality = frames, float(fps), loop, quality
        self._latest = _Latest()
        self._lock = threading.Lock()
        self._sent = 0
        self._clock: threading.Thread | None = None
        self._stopping = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:  # quiet
                pass

            def do_GET(self) -> None:
                server._start_clock()
                server._latest.serve(self)

        self._http = ThreadingHTTPServer((host, port), Handler)
        self._http.daemon_threads = True
        self._serving = threading.Thread(target=self._http.serve_forever, name="kinetrack mjpeg server", daemon=True)
        self._serving.start()

    @property
    def url(self) -> str:
        """``http://HOST:PORT/stream.mjpg``."""
        host, port = self._http.server_address[:2]
        return f"http://{host}:{port}/stream.mjpg"

    @property
    def frames_sent(self) -> int:
        """Frames the stream's clock has reached."""
        return self._sent

    def _start_clock(self) -> None:
        with self._lock:
            if self._clock is None:
                self._clock = threading.Thread(target=self._tick, name="kinetrack mjpeg clock", daemon=True)
                self._clock.start()

    def _tick(self) -> None:
        start = time.monotonic()
        k = 0
        while not self._stopping.is_set():
            if k >= len(self._frames) and not self.loop:
                break
            data = encode_jpeg(self._frames[k % len(self._frames)], quality=self.quality)
            delay = start + k / self.fps - time.monotonic()
            if delay > 0 and self._stopping.wait(delay):
                break
            self._latest.publish(data)
            self._sent = k = k + 1
        self._latest.end()

    def stop(self) -> None:
        """End the stream and close the server (its port is free again at once)."""
        self._stopping.set()
        self._latest.end()
        self._http.shutdown()
        self._http.server_close()

    def __enter__(self) -> MjpegServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Kinetrack live: {title}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1em; background: #111; color: #eee; }}
main {{ display: flex; gap: 1em; flex-wrap: wrap; }}
#video {{ max-width: 100%; border: 1px solid #444; }}
#side {{ flex: 1; min-width: 280px; }}
#events {{ list-style: none; padding: 0; max-height: 70vh; overflow-y: auto; }}
#events li {{ display: flex; gap: .5em; align-items: center; border-bottom: 1px solid #333; padding: .3em 0; }}
#events img {{ width: 96px; }}
small {{ color: #aaa; }}
</style></head>
<body><h1>Kinetrack live <small>{title}</small></h1>
<main><div><img id="video" alt="the stream with the objects followed">
<p id="status"><small>connecting...</small></p>
<canvas id="statistic" width="640" height="120" aria-label="detection statistic against the threshold"></canvas></div>
<div id="side"><h2>Events</h2><ul id="events"></ul></div></main>
<script>
const list = document.getElementById("events"), status = document.getElementById("status");
const canvas = document.getElementById("statistic"), g = canvas.getContext("2d");
let shown = 0;
function draw(values, threshold) {{
  g.fillStyle = "#222"; g.fillRect(0, 0, canvas.width, canvas.height);
  const top = Math.log10(Math.max(threshold * 10, ...values, 10)), y = v => canvas.height * (1 - Math.log10(Math.max(v, 1)) / top);
  g.strokeStyle = "#e44"; g.beginPath(); g.moveTo(0, y(threshold)); g.lineTo(canvas.width, y(threshold)); g.stroke();
  g.strokeStyle = "#4c4"; g.beginPath();
  values.forEach((v, i) => {{ const x = i * canvas.width / Math.max(values.length - 1, 1); i ? g.lineTo(x, y(v)) : g.moveTo(x, y(v)); }});
  g.stroke();
}}
async function poll() {{
  try {{
    const state = await (await fetch("/state.json", {{cache: "no-store"}})).json();
    status.innerHTML = `<small>frame ${{state.frame}} &middot; ${{state.frames_per_second.toFixed(1)}} frames/s &middot; ${{state.dropped}} dropped &middot; threshold b = ${{state.threshold}}</small>`;
    draw(state.statistic, state.threshold);
    for (const e of state.events.filter(e => e.event > shown)) {{
      const item = document.createElement("li");
      item.innerHTML = `<img src="/thumb/${{e.event}}.jpg" alt="event ${{e.event}}"><span>#${{e.event}} frame ${{e.frame}} &middot; track ${{e.track ?? "-"}}<br><small>${{e.latency_ms.toFixed(0)}} ms after capture${{e.zones.length ? " &middot; " + e.zones.join(", ") : ""}}</small></span>`;
      list.prepend(item); shown = e.event;
    }}
  }} catch (error) {{ status.innerHTML = "<small>the watch has stopped</small>"; }}
  setTimeout(poll, 500);
}}
poll();
window.addEventListener("load", () => {{ document.getElementById("video").src = "/stream.mjpg"; }});
</script></body></html>
"""
MAX_PAGE_EVENTS = 100  # events the page lists (the newest)
STATISTIC_FRAMES = 300  # frames of the statistic the page plots


class LivePage(EventSink):
    """A live page of the watch, served over HTTP: the stream with the followed objects drawn
    on it (MJPEG at ``/stream.mjpg``), the detection statistic against its threshold, and the
    events with thumbnails (``/state.json`` holds the numbers). The overlay is drawn only while
    someone watches. The page has no authentication: it binds to loopback unless told
    otherwise.

    Parameters
    ----------
    host : str
    port : int
        0: any free port (:attr:`url`).
    threshold : float
        The detector's b, drawn against the statistic.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, *, threshold: float = 1.0) -> None:
        self.threshold = float(threshold)
        self._latest = _Latest()
        self._lock = threading.Lock()
        self._events: collections.deque[dict] = collections.deque(maxlen=MAX_PAGE_EVENTS)
        self._thumbs: dict[int, bytes] = {}
        self._pending: list[dict] = []
        self._statistic: collections.deque[float] = collections.deque(maxlen=STATISTIC_FRAMES)
        self._state = {"frame": 0, "frames_per_second": 0.0, "dropped": 0}
        self._title = ""
        self._started = time.monotonic()
        self._frames = 0
        page = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:
                pass

            def _send(self, body: bytes, kind: str) -> None:
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self) -> None:
                path = self.path.split("?", 1)[0]
                if path == "/":
                    self._send(PAGE.format(title=html.escape(page._title)).encode(), "text/html; charset=utf-8")
                elif path == "/stream.mjpg":
                    page._latest.serve(self)
                elif path == "/state.json":
                    self._send(json.dumps(page.state()).encode(), "application/json")
                elif path.startswith("/thumb/") and path.endswith(".jpg") and path[7:-4].isdigit() and (thumb := page._thumbs.get(int(path[7:-4]))) is not None:
                    self._send(thumb, "image/jpeg")
                else:
                    self.send_error(404)

        self._http = ThreadingHTTPServer((host, port), Handler)
        self._http.daemon_threads = True
        threading.Thread(target=self._http.serve_forever, name="kinetrack live page", daemon=True).start()

    @property
    def url(self) -> str:
        host, port = self._http.server_address[:2]
        return f"http://{host}:{port}/"

    def state(self) -> dict:
        """What ``/state.json`` serves."""
        with self._lock:
            return {**self._state, "threshold": self.threshold, "statistic": list(self._statistic), "events": list(self._events)}

    def open(self, info: dict) -> None:
        self._title = str(info.get("source", ""))
        self._started = time.monotonic()

    def event(self, event: dict) -> None:
        self._pending.append(event)

    def frame(self, frame: Any, record: Any) -> None:
        self._frames += 1
        for event in self._pending:  # declared in this frame: its thumbnail, then it is listed
            mask = next((o.declaration.mask for o in record.new_objects if [round(float(v), 2) for v in o.declaration.box] == event["box"]), None)
            self._thumbs[event["event"]] = encode_jpeg(thumbnail(frame.image, np.asarray(event["box"]), mask))
            with self._lock:
                self._events.append(event)
            for old in [k for k in self._thumbs if k <= event["event"] - MAX_PAGE_EVENTS]:
                del self._thumbs[old]
        self._pending = []
        with self._lock:
            self._statistic.append(float(record.statistic))
            elapsed = time.monotonic() - self._started
            self._state = {"frame": frame.sequence, "frames_per_second": self._frames / elapsed if elapsed > 0 else 0.0, "dropped": self._state["dropped"] + frame.dropped_before}
        if self._latest.clients:  # drawn only for someone watching
            overlay = draw_overlay(frame.image, boxes=record.boxes, ids=[t.id for t in record.tracks], masks=[o.declaration.mask for o in record.new_objects], statistics=list(self._statistic), threshold=self.threshold, label=f"frame {frame.sequence}")
            self._latest.publish(encode_jpeg(overlay, quality=80))

    def close(self, summary: dict) -> None:
        self._latest.end()
        self._http.shutdown()
        self._http.server_close()
