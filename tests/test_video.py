from __future__ import annotations

import numpy as np
import pytest

from kinetrack.synth import SceneConfig, render
from kinetrack.video import CorruptFrameWarning, VideoWriter, open_video, read_image, write_image


def _frames(n: int, size=(96, 64)) -> list[np.ndarray]:
    video = render(SceneConfig(size=size, n_frames=n, n_objects=1, start_range=(0, 1), noise=0, rng=1))
    return list(video.frames)


def test_file_round_trip(tmp_path):
    frames = _frames(12)
    path = tmp_path / "clip.mp4"
    with VideoWriter(path, fps=25) as writer:
        for frame in frames:
            writer.write(frame)
    assert writer.frames_written == 12 and writer.size == (96, 64)
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]  # no temporary left behind
    with open_video(path) as video:
        assert video.size == (96, 64) and video.frame_count == 12 and video.fps == pytest.approx(25)
        got = list(video)
    assert [f.index for f in got] == list(range(12))
    assert got[3].timestamp == pytest.approx(3 / 25)
    for frame, back in zip(frames, got):
        assert back.image.shape == (64, 96, 3) and back.image.dtype == np.uint8
        assert np.abs(back.image.astype(float) - frame).mean() < 8  # lossy codec, same picture
    # RGB order is kept: a red frame comes back red
    red = np.zeros((64, 96, 3), np.uint8)
    red[..., 0] = 220
    with VideoWriter(tmp_path / "red.avi", fps=10, codec="MJPG") as writer:
        writer.write(red)
    (back,) = list(open_video(tmp_path / "red.avi"))
    assert back.image[..., 0].mean() > 180 and back.image[..., 2].mean() < 40


def test_writer_rejects_a_frame_of_another_size(tmp_path):
    with VideoWriter(tmp_path / "x.mp4", fps=10) as writer:
        writer.write(np.zeros((32, 48, 3), np.uint8))
        with pytest.raises(ValueError, match="must be 48x32 like the first frame; got 40x32"):
            writer.write(np.zeros((32, 40, 3), np.uint8))


def test_image_folder_in_natural_order(tmp_path):
    frames = _frames(11)
    for i, frame in enumerate(frames):
        write_image(tmp_path / f"frame{i}.png", frame)
    (tmp_path / "notes.txt").write_text("not an image")
    with open_video(tmp_path, fps=12) as video:
        assert video.frame_count == 11 and video.size == (96, 64) and video.fps == 12
        got = list(video)
    for i, frame in enumerate(got):  # frame10 comes after frame9, not after frame1
        assert np.array_equal(frame.image, frames[i])
    pattern = list(open_video(str(tmp_path / "frame1*.png")))
    assert len(pattern) == 2  # frame1, frame10


def test_corrupt_image_in_a_folder_is_reported_and_skipped(tmp_path):
    frames = _frames(5)
    for i, frame in enumerate(frames):
        write_image(tmp_path / f"{i:03d}.png", frame)
    (tmp_path / "002.png").write_bytes(b"\x89PNG garbage")
    video = open_video(tmp_path)
    with pytest.warns(CorruptFrameWarning, match="frame 2"):
        got = list(video)
    assert [f.index for f in got] == [0, 1, 3, 4]
    assert [p.index for p in video.problems] == [2]


def test_truncated_file_delivers_the_frames_before_the_damage(tmp_path):
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(30)]
    path = tmp_path / "clip.avi"
    with VideoWriter(path, fps=25, codec="MJPG") as writer:
        for frame in frames:
            writer.write(frame)
    data = path.read_bytes()
    damaged = tmp_path / "damaged.avi"
    damaged.write_bytes(data[: len(data) // 2])
    video = open_video(damaged)
    assert video.frame_count == 30  # the header still announces 30
    with pytest.warns(CorruptFrameWarning, match="truncated or damaged"):
        got = list(video)
    assert 5 <= len(got) < 30
    assert [f.index for f in got] == list(range(len(got)))
    assert video.problems and video.problems[-1].index == len(got)
    intact = list(open_video(path))
    for frame, good in zip(got, intact):
        assert np.array_equal(frame.image, good.image)


def test_missing_path_and_non_video_give_one_line_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file or folder"):
        open_video(tmp_path / "nothing.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_text("this is not a video")
    with pytest.raises(ValueError, match="is not a readable video") as info:
        open_video(junk)
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="folder with no images"):
        open_video(tmp_path / ".." / tmp_path.name)  # holds only junk.mp4
    with pytest.raises(FileNotFoundError, match="no images match"):
        open_video(str(tmp_path / "*.png"))
    with pytest.raises(TypeError, match="source must be"):
        open_video(3.5)


def test_a_camera_that_cannot_be_opened_is_one_line(capfd):
    """OpenCV warns once per back end it tries (V4L2, FFmpeg, ...); the error says it once,
    and OpenCV's log level is left as it was."""
    import cv2

    level = cv2.utils.logging.getLogLevel()
    with pytest.raises(ValueError, match="camera 63 cannot be opened"):
        open_video(63)
    assert cv2.utils.logging.getLogLevel() == level
    assert "WARN" not in capfd.readouterr().err


def test_synthetic_sources(tmp_path):
    config = SceneConfig(size=(64, 48), n_frames=4, rng=2)
    from_config = [f.image for f in open_video(config)]
    rendered = render(config)
    from_video = [f.image for f in open_video(rendered, fps=10)]
    assert len(from_config) == 4 and all(np.array_equal(a, b) for a, b in zip(from_config, from_video))
    assert open_video(rendered, fps=10).fps == 10


def test_read_image_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="image file not found"):
        read_image(tmp_path / "x.png")
    (tmp_path / "x.png").write_bytes(b"nope")
    with pytest.raises(ValueError, match="not a readable image"):
        read_image(tmp_path / "x.png")
    gray = np.arange(12, dtype=np.uint8).reshape(3, 4)
    write_image(tmp_path / "g.png", gray)
    assert np.array_equal(read_image(tmp_path / "g.png", colour=False), gray)
    assert read_image(tmp_path / "g.png").shape == (3, 4, 3)


def test_open_video_takes_frames_and_open_sources(tmp_path):
    """A list of frames, an array (T, H, W, 3) and an open source (from_frames) are sources too:
    ``Pipeline.run(from_frames(frames))`` was refused with a TypeError (2026-12-24)."""
    from kinetrack.pipeline import Pipeline, PipelineConfig
    from kinetrack.video import from_frames, open_video

    frames = [np.full((24, 32, 3), 10 * t, np.uint8) for t in range(4)]
    for source in (frames, tuple(frames), np.stack(frames)):
        with open_video(source, fps=12) as video:
            got = [f.image for f in video]
        assert video.fps == 12 and len(got) == 4 and all(np.array_equal(a, b) for a, b in zip(got, frames))
    opened = from_frames(frames, fps=5)
    assert open_video(opened) is opened
    result = Pipeline(PipelineConfig()).run(from_frames(frames, fps=5), tmp_path, progress=False)
    assert result.frames == 4 and result.events == []
    with pytest.raises(TypeError, match="a sequence of frames; got dict"):
        open_video({"frames": frames})
    with pytest.raises(TypeError, match="got ndarray"):
        open_video(frames[0])  # one image is not a video
