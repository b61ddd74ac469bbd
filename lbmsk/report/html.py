"""One self-contained HTML page: the figures inlined as base64 PNG (``data:`` URIs), the styles
inline, and optionally the trial's 3D viewer (:mod:`lbmsk.report.embedded_view`, its script inside an
``<iframe srcdoc>``); no external asset, no URL -- it opens offline and can be mailed as one file."""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence

from lbmsk._version import __version__

GENERATOR = "lbmsk"  # <meta name="generator">: lbmsk may replace the pages it wrote

_STYLE = ("body{font-family:sans-serif;margin:1.5em auto;max-width:1500px;color:#222}"
          "figure{margin:1.2em 0}img{max-width:100%;height:auto}figcaption{font-size:90%;color:#555}"
          "ul.notes{font-size:90%}")


def report_page(title: str, figures: Sequence[tuple[str, str, bytes]], notes: Sequence[str] = (),
                viewer: str | None = None) -> str:
    """The page: ``figures`` are (file name, caption, PNG bytes); ``notes`` list what was done;
    ``viewer`` the 3D view's HTML (an iframe), placed before the figures."""

    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f'<meta name="generator" content="{GENERATOR} {html.escape(__version__)}">',
             f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>"]
    if notes:
        parts.append('<ul class="notes">' + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>")
    if viewer is not None:
        parts.append(f'<section id="view3d"><h2>Motion in 3D</h2>{viewer}</section>')
    for name, caption, png in figures:
        data = base64.b64encode(png).decode("ascii")
        parts.append(f'<figure id="{html.escape(name)}"><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                     f"<figcaption>{html.escape(name)}: {html.escape(caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


__all__ = ["report_page"]
