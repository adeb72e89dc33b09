"""Live: watch a camera or a stream and emit each moving object the moment it is declared.

:class:`StreamReader` reads a source on its own thread and hands the newest frames on
(dropping the oldest unprocessed ones when processing falls behind, reconnecting a lost
stream); :class:`LiveRunner` runs the pipeline's pass (:class:`kinetrack.pipeline.StreamingPass`)
on them and sends each declaration, as it is made, to its sinks: JSON lines on stdout or in a
file (:class:`JsonLinesSink`), a webhook (:class:`WebhookSink`), a command
(:class:`CommandSink`), an MQTT topic (:class:`MqttSink`, the ``live`` extra). :class:`Zones` names parts of the view; :func:`read_mask` and
:func:`read_zones` read where nothing is declared. :class:`LivePage` serves the watch as a web
page (the overlay, the statistic, the events); :class:`MjpegServer` serves frames as an MJPEG
stream over HTTP (a local rehearsal of a camera). ``kinetrack watch`` is a thin layer
over these. HTTP is the standard library's (``http.server``, ``urllib``): a webhook client and a local
stream server need no framework, and nothing else is installed for them.
"""

from kinetrack.live._reader import LiveFrame, Outage, StreamReader
from kinetrack.live._runner import LiveRunner, LiveSummary
from kinetrack.live._serve import LivePage, MjpegServer
from kinetrack.live._sinks import (
    ClipSink,
    CommandSink,
    EventSink,
    JsonLinesSink,
    MqttSink,
    WebhookSink,
    parse_mqtt,
)
from kinetrack.live._zones import Zones, mask_of, read_mask, read_zones

__all__ = [
    "ClipSink",
    "CommandSink",
    "EventSink",
    "JsonLinesSink",
    "LiveFrame",
    "LivePage",
    "LiveRunner",
    "LiveSummary",
    "MjpegServer",
    "MqttSink",
    "Outage",
    "StreamReader",
    "WebhookSink",
    "Zones",
    "mask_of",
    "parse_mqtt",
    "read_mask",
    "read_zones",
]
