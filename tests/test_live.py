"""Live watching: streams served on 127.0.0.1 only, bounded in frames and time."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from kinetrack.evaluation import iou_matrix
from kinetrack.live import (
    ClipSink,
    LivePage,
    LiveRunner,
    MjpegServer,
    StreamReader,
    WebhookSink,
    Zones,
    read_zones,
)
from kinetrack.pipeline import resolve_config
from kinetrack.synth import SceneConfig, render

SCENE = SceneConfig(camera="static", size=(320, 240), n_frames=60, n_objects=1, start_frames=(10,), rng=1)
KINETRACK = [sys.executable, "-m", "kinetrack"]


@pytest.fixture(scope="module")
def scene():
    return render(SCENE)


def _path_box(video) -> np.ndarray:
    """The box (x, y, w, h) around every place the mover is."""
    boxes = video.truth.boxes[:, 0]
    x0, y0 = np.nanmin(boxes[:, 0]), np.nanmin(boxes[:, 1])
    x1, y1 = np.nanmax(boxes[:, 0] + boxes[:, 2]), np.nanmax(boxes[:, 1] + boxes[:, 3])
    return np.array([x0, y0, x1 - x0, y1 - y0])


class _Receiver:
    """A webhook receiver on 127.0.0.1: records each POSTed JSON; answers 500 to the first
    ``fail_first`` requests."""

    def __init__(self, fail_first: int = 0) -> None:
        self.bodies: list[dict] = []
        self.requests = 0
        receiver = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                receiver.requests += 1
                body = self.rfile.read(int(self.headers["Content-Length"]))
                if receiver.requests <= fail_first:
                    self.send_response(500)
                    self.end_headers()
                    return
                receiver.bodies.append(json.loads(body))
                self.send_response(204)
                self.end_headers()

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        threading.Thread(target=self.server.serve_forever, daemon=True).start()
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/hook"

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


def _lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def test_watch_emits_each_declaration_on_stdout_in_the_events_file_at_the_webhook_and_to_a_command(scene, tmp_path):
    """`kinetrack watch` on a local MJPEG stream of a scene whose one object starts moving at
    frame 10: the object is declared, on its path, and the same events (with their latency)
    arrive on stdout, in the events file, at a webhook receiver and on a command's input."""
    receiver = _Receiver()
    got = tmp_path / "from-command.jsonl"
    try:
        with MjpegServer(scene.frames, fps=25) as server:
            done = subprocess.run(
                [*KINETRACK, "--quiet", "watch", server.url, "--out", str(tmp_path / "run"), "--events", str(tmp_path / "events.jsonl"),
                 "--webhook", receiver.url, "--exec", f"cat >> {got}", "--no-reconnect"],
                capture_output=True, text=True, timeout=120, check=False,
            )
    finally:
        receiver.close()
    assert done.returncode == 0, done.stderr
    events = _lines(done.stdout)
    assert events, done.stderr
    for event in events:
        assert {"frame", "capture_time", "emit_time", "latency_ms", "box", "change_frame", "log_likelihood_ratio", "track"} <= set(event)
        assert event["latency_ms"] == pytest.approx(1000 * (event["emit_time"] - event["capture_time"]), abs=1e-2) and event["latency_ms"] > 0
        assert iou_matrix(np.array(event["box"])[None], _path_box(scene)[None])[0, 0] > 0.05  # on the mover's path, not elsewhere
        assert event["frame"] >= SCENE.start_frames[0] - 3  # not before it moves (the first frames may go in the stream's opening)
        assert (tmp_path / "run" / event["mask"]).is_file()
    assert _lines((tmp_path / "events.jsonl").read_text()) == events
    assert _lines((tmp_path / "run" / "events.jsonl").read_text()) == events
    assert receiver.bodies == events
    assert sorted(_lines(got.read_text()), key=lambda e: e["event"]) == events
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["complete"] and run["stopped_by"] == "end of stream" and run["events"] == len(events)
    assert run["frames"] + run["dropped"] == run["frames_read"] > 30


def test_nothing_is_declared_in_the_mask_and_an_event_names_its_zones(scene, tmp_path):
    config = resolve_config(overrides={"output.max_frames": 40})
    path = np.zeros((240, 320), bool)
    x, y, w, h = (int(v) for v in _path_box(scene))
    path[max(y - 8, 0) : y + h + 8, max(x - 8, 0) : x + w + 8] = True
    with StreamReader(SCENE) as reader:
        masked = LiveRunner(config, ignore=path).run(reader, tmp_path / "masked")
    assert masked.events == 0 and masked.frames == 40
    toml = tmp_path / "zones.toml"
    toml.write_text(f'[zones]\ncrossing = [[{x}, {y}], [{x + w}, {y}], [{x + w}, {y + h}], [{x}, {y + h}]]\nsky = [[0, 0], [320, 0], [320, 20], [0, 20]]\n[detector]\nthreshold = 2500.0\n')
    zones, polygons = read_zones(toml)
    assert polygons == [] and resolve_config(toml).detector.threshold == 2500.0  # the pass's own sections are read as before
    with StreamReader(SCENE) as reader:
        watched = LiveRunner(config, zones=zones, sinks=[ClipSink(tmp_path / "zoned", 0.5)]).run(reader, tmp_path / "zoned")
    events = _lines((tmp_path / "zoned" / "events.jsonl").read_text())
    assert watched.events == len(events) >= 1
    assert all(e["zones"] == ["crossing"] for e in events)
    from kinetrack.video import open_video

    with open_video(tmp_path / "zoned" / events[0]["clip"]) as clip:  # 0.5 s (15 frames) before, then the declaring frame and 15 after
        assert clip.frame_count == min(events[0]["frame"], 15) + 16
    with pytest.raises(ValueError, match="zone 'bad' must be a polygon"):
        Zones({"bad": [[0, 0], [1, 1]]})


def test_a_slow_consumer_drops_the_oldest_frames_instead_of_queueing_them(scene):
    """A video played in real time (30 frames/s) to a consumer that takes 0.1 s a frame: about
    two frames in three are dropped, never more than one waits, and every frame read is
    either delivered or counted as dropped."""
    with StreamReader(SCENE, realtime=True) as reader:
        delivered = []
        for frame in reader:
            delivered.append(frame)
            assert len(reader._waiting) <= 1
            time.sleep(0.1)
    sequences = [f.sequence for f in delivered]
    assert sequences == sorted(set(sequences))
    assert reader.frames_read == SCENE.n_frames
    assert sum(f.dropped_before for f in delivered) == reader.dropped == SCENE.n_frames - len(delivered)
    assert 0.4 * SCENE.n_frames < reader.dropped < 0.9 * SCENE.n_frames
    with StreamReader(SCENE) as reader:  # a file, not in real time: every frame, in order
        assert [f.sequence for f in reader] == list(range(SCENE.n_frames)) and reader.dropped == 0


def test_one_thread_and_two_watch_a_file_alike(tmp_path):
    """With two threads each frame waits for the next one, whose motion is measured on the
    second thread meanwhile: on a file read without drops the events are those of one thread,
    and so is every frame processed; with max_frames, no frame past it is read ahead."""
    from kinetrack.pipeline import ExecutionConfig, OutputConfig, PipelineConfig

    scene = SceneConfig(camera="shake", size=(320, 240), n_frames=40, n_objects=2, start_frames=(8, 15), rng=4)
    events, summaries = {}, {}
    for threads in (1, 2):
        config = PipelineConfig(execution=ExecutionConfig(threads=threads))
        with StreamReader(scene) as reader:
            summaries[threads] = LiveRunner(config).run(reader, tmp_path / str(threads))
        events[threads] = [(e["frame"], e["change_frame"], e["box"], e["track"]) for e in _lines((tmp_path / str(threads) / "events.jsonl").read_text())]
    assert summaries[1].frames == summaries[2].frames == scene.n_frames
    assert len(events[1]) >= 2 and events[1] == events[2]
    config = PipelineConfig(execution=ExecutionConfig(threads=2), output=OutputConfig(max_frames=12))
    with StreamReader(scene) as reader:
        summary = LiveRunner(config).run(reader, tmp_path / "max")
    assert summary.stopped_by == "max_frames" and summary.frames == 12
    from typer.testing import CliRunner

    from kinetrack._cli import app
    from kinetrack.video import write_image

    for t, image in enumerate(render(scene).frames[:8]):
        write_image(tmp_path / "scene" / f"{t:03d}.png", image)
    done = CliRunner().invoke(app, ["--quiet", "watch", str(tmp_path / "scene"), "--out", str(tmp_path / "cli"), "--threads", "1", "--max-frames", "5"])
    assert done.exit_code == 0, done.output
    assert json.loads((tmp_path / "cli" / "run.json").read_text())["config"]["execution"]["threads"] == 1


def test_a_lost_stream_is_reconnected_the_outage_reported_and_events_go_on(scene, tmp_path):
    """The stream stops after 20 frames and comes back a second later on the same port with
    another scene (its object starts moving at its frame 10): the reader reconnects, the
    outage is in run.json, and the new scene's mover is declared after it."""
    after = render(SceneConfig(camera="static", size=(320, 240), n_frames=50, n_objects=1, start_frames=(10,), rng=5))
    first = MjpegServer(scene.frames[:20], fps=25)
    port = int(first.url.rsplit(":", 1)[1].split("/")[0])
    reader = StreamReader(first.url, give_up_after=5.0)
    runner = LiveRunner(resolve_config())
    watching = threading.Thread(target=runner.run, args=(reader, tmp_path / "run"), kwargs={"duration": 8.0}, daemon=True)
    try:
        watching.start()
        while reader.frames_read < 20 and not reader.ended:
            time.sleep(0.05)
        first.stop()
        time.sleep(1.0)  # the stream is down
        with MjpegServer(after.frames, fps=25, port=port):
            watching.join(timeout=30)
    finally:
        reader.close()
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    events = _lines((tmp_path / "run" / "events.jsonl").read_text())
    assert run["reconnects"] >= 1 and run["outages"][0]["seconds"] > 0.5 and run["outages"][0]["sequence"] >= 20
    assert run["frames_read"] > 40  # frames came again after the outage
    later = [e for e in events if e["frame"] >= 20]
    assert later and all(iou_matrix(np.array(e["box"])[None], _path_box(after)[None])[0, 0] > 0.05 for e in later), events


def test_a_stream_that_never_opens_is_a_one_line_error(tmp_path):
    done = subprocess.run([*KINETRACK, "watch", "http://127.0.0.1:9/none.mjpg", "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 1
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "cannot be opened" in errors[0] and "Traceback" not in done.stderr


@pytest.mark.skipif(os.name != "posix", reason="SIGINT to a child process is POSIX")
def test_sigint_mid_stream_leaves_every_output_complete(scene, tmp_path):
    with MjpegServer(scene.frames, fps=25, loop=True) as server:
        process = subprocess.Popen([*KINETRACK, "--quiet", "watch", server.url, "--out", str(tmp_path / "run"), "--events", str(tmp_path / "events.jsonl")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        first = process.stdout.readline()  # the first event: the stream is being watched
        process.send_signal(signal.SIGINT)
        rest, errors = process.communicate(timeout=60)
    assert process.returncode == 0, errors
    events = _lines(first + rest)
    assert events
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["stopped_by"] == "stop" and run["complete"] and run["events"] == len(events)
    assert _lines((tmp_path / "events.jsonl").read_text()) == events


def test_a_webhook_is_retried_and_never_blocks():
    receiver = _Receiver(fail_first=2)
    try:
        sink = WebhookSink(receiver.url, retries=3)
        started = time.monotonic()
        sink.event({"event": 1})
        assert time.monotonic() - started < 0.1  # queued, not posted in the caller's thread
        sink.close({})
    finally:
        receiver.close()
    assert receiver.bodies == [{"event": 1}] and receiver.requests == 3
    assert sink.delivered == 1 and sink.failed == 0
    with pytest.raises(ValueError, match="webhook url must start with http"):
        WebhookSink("ftp://example.org")


def test_bad_live_arguments_name_what_was_expected(tmp_path):
    with pytest.raises(ValueError, match="buffer must be a positive integer"):
        StreamReader(SCENE, buffer=0)
    with StreamReader(SCENE) as reader:
        with pytest.raises(ValueError, match="ignore must have the stream's shape"):
            LiveRunner(ignore=np.zeros((10, 10), bool)).run(reader, tmp_path)
        with pytest.raises(TypeError, match="sinks must be EventSink"):
            LiveRunner(sinks=[print])
    with pytest.raises(ValueError, match="url must be a stream URL"):
        from kinetrack.video import open_stream

        open_stream("clip.mp4")
    assert Path(tmp_path).is_dir()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _system_python_with_rtsp_server() -> str | None:
    """A Python with PyGObject, GStreamer's RTSP server and the elements rtsp_server.py uses
    (appsrc, jpegparse, rtpjpegpay: plugins base, bad and good), or None."""
    for python in ("/usr/bin/python3", "python3"):
        try:
            check = (
                "import gi; gi.require_version('Gst', '1.0'); gi.require_version('GstRtspServer', '1.0'); from gi.repository import Gst, GstRtspServer; Gst.init(None); "
                "raise SystemExit(not all(Gst.ElementFactory.find(name) for name in ('appsrc', 'jpegparse', 'rtpjpegpay')))"
            )
            done = subprocess.run([python, "-c", check], capture_output=True, timeout=30, check=False)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if done.returncode == 0:
            return python
    return None


def test_watch_reads_an_rtsp_stream(scene, tmp_path):
    """GStreamer's RTSP server serves the scene live (RTP/JPEG, 25 frames/s); `kinetrack
    watch rtsp://...` declares the object that starts moving, on its path."""
    python = _system_python_with_rtsp_server()
    if python is None:
        pytest.skip("needs GStreamer's RTSP server for Python (apt: python3-gi gir1.2-gst-rtsp-server-1.0 gstreamer1.0-rtsp gstreamer1.0-plugins-base/-good/-bad; `make test` installs them as root)")
    from kinetrack.video import write_image

    (tmp_path / "frames").mkdir()
    for k, frame in enumerate(scene.frames):
        write_image(tmp_path / "frames" / f"{k:04d}.jpg", frame)
    port = _free_port()
    server = subprocess.Popen([python, str(Path(__file__).with_name("rtsp_server.py")), str(tmp_path / "frames" / "%04d.jpg"), "25", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert server.stdout.readline().strip() == "ready", server.stderr.read()
        done = subprocess.run([*KINETRACK, "--quiet", "watch", f"rtsp://127.0.0.1:{port}/live", "--out", str(tmp_path / "run"), "--events", str(tmp_path / "events.jsonl"), "--no-reconnect"], capture_output=True, text=True, timeout=120, check=False)
    finally:
        server.kill()
        server.communicate()
    assert done.returncode == 0, done.stderr
    events = _lines(done.stdout)
    assert events and _lines((tmp_path / "events.jsonl").read_text()) == events
    assert all(iou_matrix(np.array(e["box"])[None], _path_box(scene)[None])[0, 0] > 0.05 and e["latency_ms"] > 0 for e in events)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["complete"] and run["frames_read"] > 30 and run["size"] == [320, 240]


def test_watch_publishes_each_event_on_mqtt(scene, tmp_path):
    """A local mosquitto broker on a loopback port receives each event on the topic."""
    broker = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if Path("/usr/sbin/mosquitto").is_file() else None)
    if broker is None:
        pytest.skip("needs the mosquitto broker (apt: mosquitto; `make test` installs it as root)")
    mqtt = pytest.importorskip("paho.mqtt.client", reason="needs paho-mqtt (the live extra)")
    port = _free_port()
    (tmp_path / "mosquitto.conf").write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\n")
    process = subprocess.Popen([broker, "-c", str(tmp_path / "mosquitto.conf")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    received: list[dict] = []
    subscribed = threading.Event()
    client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2)
    client.on_connect = lambda c, *_: c.subscribe("kinetrack/test", qos=1)
    client.on_subscribe = lambda *_: subscribed.set()
    client.on_message = lambda c, u, message: received.append(json.loads(message.payload))
    try:
        for _ in range(50):  # the broker takes a moment to listen
            try:
                client.connect("127.0.0.1", port)
                break
            except OSError:
                time.sleep(0.1)
        client.loop_start()
        assert subscribed.wait(10)
        with MjpegServer(scene.frames, fps=25) as server:
            done = subprocess.run([*KINETRACK, "--quiet", "watch", server.url, "--out", str(tmp_path / "run"), "--mqtt", f"127.0.0.1:{port}/kinetrack/test", "--no-reconnect"], capture_output=True, text=True, timeout=120, check=False)
        deadline = time.monotonic() + 10
        while len(received) < len(_lines(done.stdout)) and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        client.loop_stop()
        process.kill()
        process.wait()
    assert done.returncode == 0, done.stderr
    events = _lines(done.stdout)
    assert events and received == events


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
BROWSER = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=1100,700", "--timeout=3000"]


@pytest.mark.skipif(CHROMIUM is None, reason="needs Chromium (Debian package chromium; `make test` installs it when it can)")
def test_the_live_page_shows_the_stream_advancing_and_the_events(scene, tmp_path):
    """The watch's page in headless Chromium: two screenshots a second apart show different
    frames of the stream, and the page lists the event."""
    from kinetrack.video import read_image

    page = LivePage(port=0, threshold=2500.0)
    runner = LiveRunner(resolve_config(), sinks=[page])
    with MjpegServer(scene.frames, fps=25, loop=True) as server, StreamReader(server.url) as reader:
        watching = threading.Thread(target=runner.run, args=(reader, tmp_path / "run"), daemon=True)
        watching.start()
        deadline = time.monotonic() + 30
        while not page.state()["events"] and time.monotonic() < deadline:
            time.sleep(0.1)
        shots = []
        for k in range(2):
            shots.append(tmp_path / f"page{k}.png")
            subprocess.run([CHROMIUM, *BROWSER, f"--screenshot={shots[-1]}", page.url], capture_output=True, timeout=60, check=True)
            time.sleep(1.0)
        dom = subprocess.run([CHROMIUM, *BROWSER[:-1], "--virtual-time-budget=3000", "--dump-dom", page.url], capture_output=True, text=True, timeout=60, check=True).stdout
        runner.stop()
        watching.join(timeout=30)
    first, second = (read_image(s) for s in shots)
    video = (slice(82, 322), slice(16, 338))  # where the stream is drawn (320x240 under the title)
    assert first[video].std() > 10 and np.abs(first[video].astype(int) - second[video]).mean() > 1.0  # a picture, and it moved on
    assert re.search(r'<ul id="events"><li>.*#1 frame \d+', dom), dom[-800:]
