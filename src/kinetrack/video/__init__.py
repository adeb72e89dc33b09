"""Frames in and out: video files, image folders, cameras, live streams and synthetic scenes.

This is the only place where OpenCV's BGR order is converted: everything a
:class:`VideoSource` yields and everything :func:`read_image` returns is RGB.
"""

from kinetrack.video._images import encode_jpeg, read_image, write_image
from kinetrack.video._source import (
    CorruptFrameWarning,
    Frame,
    FrameProblem,
    from_frames,
    VideoSource,
    open_stream,
    open_video,
    stream_url,
)
from kinetrack.video._writer import VideoWriter

__all__ = [
    "CorruptFrameWarning",
    "Frame",
    "FrameProblem",
    "VideoSource",
    "VideoWriter",
    "encode_jpeg",
    "from_frames",
    "open_stream",
    "open_video",
    "read_image",
    "stream_url",
    "write_image",
]
