"""A run's report: one self-contained HTML page (images inlined), readable without the tool."""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np

from kinetrack._files import atomic_path

__all__ = ["write_report"]

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; line-height: 1.45; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { font-size: 1.2em; margin-top: 1.8em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.5em 0; } td, th { padding: 0.25em 0.8em; border-bottom: 1px solid #eee; text-align: left; }
th { background: #f5f5f5; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
img.plot { max-width: 100%; border: 1px solid #ddd; }
.thumbs { display: flex; flex-wrap: wrap; gap: 12px; } .thumbs figure { margin: 0; font-size: 0.85em; text-align: center; }
.note { color: #666; font-size: 0.9em; } pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
"""


def _png_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _array_uri(image: np.ndarray) -> str:
    ok, data = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(image, dtype=np.uint8), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - imencode fails only on invalid arrays
        raise ValueError("thumbnail cannot be encoded as PNG")
    return _png_uri(data.tobytes())


def _table(rows: Mapping[str, object] | Sequence[Sequence[object]], header: Sequence[str] | None = None) -> str:
    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in header) + "</tr>")
    items = rows.items() if isinstance(rows, Mapping) else rows
    for row in items:
        cells = []
        for value in row:
            numeric = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            text = f"{value:.4g}" if isinstance(value, (float, np.floating)) else str(value)
            cells.append(f"<td class='num'>{html.escape(text)}</td>" if numeric else f"<td>{html.escape(text)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def write_report(
    path: str | os.PathLike[str],
    *,
    title: str,
    summary: Mapping[str, object],
    sections: Sequence[tuple[str, str, Sequence[Sequence[object]], Sequence[str]]] = (),
    plots: Sequence[tuple[str, str | os.PathLike[str], str]] = (),
    thumbnails: Sequence[tuple[str, np.ndarray]] = (),
    details: str = "",
) -> Path:
    """Write a self-contained HTML report (every image inlined as a data URI).

    Parameters
    ----------
    path : path-like
        Written atomically.
    title : str
    summary : mapping
        Name to value, the page's first table.
    sections : sequence of (heading, text, rows, header)
        Further tables, each with a sentence explaining it.
    plots : sequence of (heading, PNG path, caption)
        Pictures, embedded; a missing file is named instead of silently dropped.
    thumbnails : sequence of (caption, image (h, w, 3) uint8)
        Small pictures shown side by side (e.g. each declaration).
    details : str
        Preformatted text at the end (e.g. the configuration).

    Returns
    -------
    Path
    """
    parts = [
        "<!DOCTYPE html>",
        "<html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        _table(summary),
    ]
    for heading, text, rows, header in sections:
        parts += [f"<h2>{html.escape(heading)}</h2>", f"<p class='note'>{html.escape(text)}</p>", _table(rows, header)]
    if thumbnails:
        parts.append("<h2>What was declared</h2><p class='note'>Each object at the frame it was declared: the detected mask tinted, its box outlined.</p><div class='thumbs'>")
        for caption, image in thumbnails:
            parts.append(f"<figure><img class='thumb' alt='{html.escape(caption)}' src='{_array_uri(image)}'><figcaption>{html.escape(caption)}</figcaption></figure>")
        parts.append("</div>")
    for heading, png, caption in plots:
        parts.append(f"<h2>{html.escape(heading)}</h2>")
        png = Path(png)
        if png.is_file():
            parts.append(f"<img class='plot' alt='{html.escape(heading)}' src='{_png_uri(png.read_bytes())}'>")
        else:
            parts.append(f"<p class='note'>({html.escape(png.name)} was not written)</p>")
        parts.append(f"<p class='note'>{html.escape(caption)}</p>")
    if details:
        parts += ["<h2>Configuration</h2>", f"<pre>{html.escape(details)}</pre>"]
    # after loading, the page records how many of its pictures decoded (for people: a line at
    # the bottom; for tests: data attributes on <body>)
    parts.append(
        "<p class='note' id='loaded'></p><script>window.addEventListener('load', function () {"
        "var images = Array.from(document.images);"
        "var ok = images.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;"
        "document.body.dataset.imagesLoaded = ok; document.body.dataset.imagesTotal = images.length;"
        "document.getElementById('loaded').textContent = ok + ' of ' + images.length + ' pictures shown.';"
        "});</script>"
    )
    parts.append("</body></html>")
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(parts), encoding="utf-8")
    return path
