"""An RTSP server for the live tests: serves ``PATTERN`` (numbered JPEG files, e.g.
``frames/%04d.jpg``, from 0) live at FPS frames/s on rtsp://127.0.0.1:PORT/live, as RTP/JPEG,
with GStreamer's RTSP server; the stream ends after the last file. Run by a Python that has
PyGObject and GstRtspServer (the system's: python3-gi, gir1.2-gst-rtsp-server-1.0,
gstreamer1.0-plugins-good and -bad); prints "ready" once it listens.

Usage: python rtsp_server.py PATTERN FPS PORT"""

import os
import sys

import gi

gi.require_version("Gst", "1.0")
gi.require_version("GstRtspServer", "1.0")
from gi.repository import GLib, Gst, GstRtspServer  # noqa: E402

pattern, fps, port = sys.argv[1], int(sys.argv[2]), sys.argv[3]
frames = []
while os.path.isfile(pattern % len(frames)):
    with open(pattern % len(frames), "rb") as f:
        frames.append(f.read())
if not frames:
    sys.exit(f"no files match {pattern}")
Gst.init(None)


def configure(factory, media):
    source = media.get_element().get_by_name("source")
    state = {"k": 0}
    duration = Gst.SECOND // fps

    def push():
        k = state["k"]
        if k >= len(frames):
            source.emit("end-of-stream")
            return False
        buffer = Gst.Buffer.new_wrapped(frames[k])
        buffer.pts = buffer.dts = k * duration
        buffer.duration = duration
        source.emit("push-buffer", buffer)
        state["k"] = k + 1
        return True

    GLib.timeout_add(1000 // fps, push)


server = GstRtspServer.RTSPServer()
server.set_address("127.0.0.1")
server.set_service(port)
factory = GstRtspServer.RTSPMediaFactory()
factory.set_launch(f"( appsrc name=source is-live=true format=time caps=image/jpeg,framerate={fps}/1 ! jpegparse ! rtpjpegpay name=pay0 pt=26 )")
factory.set_shared(True)
factory.connect("media-configure", configure)
server.get_mount_points().add_factory("/live", factory)
if server.attach(None) == 0:
    sys.exit(f"cannot listen on 127.0.0.1:{port}")
print("ready", flush=True)
GLib.MainLoop().run()
