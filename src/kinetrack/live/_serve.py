"""Frames served as an MJPEG stream over HTTP (``multipart/x-mixed-replace``, what IP cameras
and Motion serve), with the standard library's HTTP server: a camera to rehearse on."""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np

from kinetrack.video import encode_jpeg

__all__ = ["MjpegServer"]

BOUNDARY = "kinetrackframe"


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
        self._condition = threading.Condition()
        self._current: tuple[int, bytes] | None = None
        self._done = False
        self._clock: threading.Thread | None = None
        self._stopping = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:  # quiet
                pass

            def do_GET(self) -> None:
                server._start_clock()
                self.send_response(200)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                sent = -1
                while True:
                    with server._condition:
                        server._condition.wait_for(lambda after=sent: server._ready(after) or server._done)
                        if not server._ready(sent):
                            return  # the stream ended
                        sent, data = server._current
                    try:
                        self.wfile.write(f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(data)}\r\n\r\n".encode() + data + b"\r\n")
                        self.wfile.flush()
                    except OSError:  # the client went away
                        return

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
        with self._condition:
            return 0 if self._current is None else self._current[0] + 1

    def _ready(self, sent: int) -> bool:
        """Whether a frame after ``sent`` is there to send (call with the condition held)."""
        return self._current is not None and self._current[0] > sent

    def _start_clock(self) -> None:
        with self._condition:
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
            with self._condition:
                self._current = (k, data)
                self._condition.notify_all()
            k += 1
        with self._condition:
            self._done = True
            self._condition.notify_all()

    def stop(self) -> None:
        """End the stream and close the server (its port is free again at once)."""
        self._stopping.set()
        with self._condition:
            self._done = True
            self._condition.notify_all()
        self._http.shutdown()
        self._http.server_close()

    def __enter__(self) -> MjpegServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
