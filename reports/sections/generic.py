"""Generic section (channel table, attachments, metadata) and shared HTML helpers.

Used for every stage that has no dedicated renderer; the helpers
(:func:`html_table`, :func:`provenance_html`, :func:`png_data_uri` ...) are
shared by the stage-specific renderers.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from swingopt.pipeline.artefacts import PROVENANCE_METADATA
from swingopt.reports.sections import Section

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact, Provenance

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def esc(value: Any) -> str:
    """HTML-escape ``str(value)``."""
    return html.escape(str(value), quote=True)


def fmt_sci(value: Any, digits: int = 2) -> str:
    """Format a number in scientific notation (``1.23e-07``); non-numbers are escaped as is."""
    try:
        return f"{float(value):.{digits}e}"
    except (TypeError, ValueError):
        return esc(value)


def html_table(
    headers: Sequence[str],
    rows: Sequence[Sequence[Any]],
    row_classes: Sequence[str] | None = None,
    cls: str = "data",
    header_rows: Sequence[Sequence[tuple[str, int]]] = (),
) -> str:
    """Build an HTML table.

    Args:
        headers: column headings (escaped).
        rows: cells; a cell that is a ``(html, css_class)`` tuple is inserted unescaped
            with that class, any other value is escaped.
        row_classes: one CSS class per row (``""`` for none).
        cls: the table's CSS class.
        header_rows: extra heading rows above ``headers``, as ``(text, colspan)`` cells.
    """
    out = [f'<div class="table-wrap"><table class="{esc(cls)}"><thead>']
    for hr in header_rows:
        out.append("<tr>" + "".join(f'<th colspan="{n}">{esc(t)}</th>' for t, n in hr) + "</tr>")
    out.append("<tr>" + "".join(f"<th>{esc(h)}</th>" for h in headers) + "</tr></thead><tbody>")
    for i, row in enumerate(rows):
        rc = row_classes[i] if row_classes else ""
        out.append(f'<tr class="{esc(rc)}">' if rc else "<tr>")
        for cell in row:
            if isinstance(cell, tuple):
                content, ccls = cell
                out.append(f'<td class="{esc(ccls)}">{content}</td>' if ccls else f"<td>{content}</td>")
            else:
                out.append(f"<td>{esc(cell)}</td>")
        out.append("</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def png_data_uri(data: bytes) -> str | None:
    """Return a ``data:image/png;base64,...`` URI, or None when ``data`` is not a PNG."""
    if not data.startswith(PNG_MAGIC):
        return None
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def image_gallery(images: Sequence[tuple[str, bytes]]) -> str:
    """Side-by-side captioned PNG figures; non-PNG data gets a note instead of an image."""
    items = []
    for caption, data in images:
        uri = png_data_uri(data)
        body = (f'<img src="{uri}" alt="{esc(caption)}">' if uri
                else f'<div class="note">{esc(caption)}: attachment is not a PNG image</div>')
        items.append(f"<figure>{body}<figcaption>{esc(caption)}</figcaption></figure>")
    return '<div class="gallery">' + "".join(items) + "</div>"


def provenance_html(prov: Provenance) -> str:
    """The provenance block every section ends with: version, timing, inputs, config."""
    rows = [
        ("stage", esc(prov.stage)),
        ("fingerprint", f"<code>{esc(prov.fingerprint)}</code>"),
        ("package version", esc(prov.package_version)),
        ("wall time", f"{float(prov.wall_time_s):.3f} s"),
        ("created (UTC)", esc(prov.created_utc)),
    ]
    kv = "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in rows)
    if prov.inputs:
        inputs = "".join(
            f"<tr><td>{esc(name)}</td><td><code>{esc(digest)}</code></td></tr>"
            for name, digest in sorted(prov.inputs.items())
        )
        inputs_html = f'<table class="data inputs"><thead><tr><th>input</th><th>digest</th></tr></thead><tbody>{inputs}</tbody></table>'
    else:
        inputs_html = '<p class="note">no inputs (first stage)</p>'
    return (
        '<div class="provenance"><h3>Provenance</h3>'
        f'<table class="kv">{kv}</table>{inputs_html}'
        f"<details><summary>config (YAML)</summary><pre class=\"yaml\">{esc(prov.config_yaml)}</pre></details>"
        "</div>"
    )


def channels_html(art: Artefact) -> str:
    """Table of the artefact's channels."""
    rows = [(c.topic, c.schema_name, c.message_count) for c in sorted(art.channels.values(), key=lambda c: c.topic)]
    return html_table(["topic", "schema", "messages"], rows)


def attachments_html(art: Artefact) -> str:
    """Table of attachments (name and size) followed by a gallery of the PNG ones."""
    if not art.attachments:
        return '<p class="note">no attachments</p>'
    rows = [(name, f"{len(data):,} B") for name, data in sorted(art.attachments.items())]
    pngs = [(n, d) for n, d in sorted(art.attachments.items()) if d.startswith(PNG_MAGIC)]
    return html_table(["attachment", "size"], rows) + (image_gallery(pngs) if pngs else "")


def metadata_html(art: Artefact) -> str:
    """Metadata records (name, key, value), provenance records left out."""
    rows = [
        (name, key, value)
        for name, rec in sorted(art.metadata.items())
        if name != PROVENANCE_METADATA
        for key, value in sorted(rec.items())
    ]
    return html_table(["record", "key", "value"], rows) if rows else ""


def render_generic(art: Artefact) -> Section:
    """Render any artefact as its channel table, attachments and metadata."""
    body = (
        f'<p class="note">No dedicated renderer for stage <code>{esc(art.stage)}</code>; '
        f"showing the contents of <code>{esc(art.path.name)}</code>.</p>"
        f"<h3>Channels</h3>{channels_html(art)}"
        f"<h3>Attachments</h3>{attachments_html(art)}"
    )
    meta = metadata_html(art)
    if meta:
        body += f"<h3>Metadata</h3>{meta}"
    return Section(stage=art.stage, title=f"Stage: {art.stage}", html=body)


MALFORMED = (KeyError, TypeError, ValueError, IndexError, AttributeError)
"""What a message that does not follow its schema raises when a renderer reads it."""
DASH = "–"
"""Cell text for a missing or non-finite figure."""


def num(value: Any, fmt: str = ".3f", unit: str = "") -> str:
    """Format a finite number (``–`` for None or a non-number), with an optional unit."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return DASH
    if not math.isfinite(v):
        return DASH
    return f"{v:{fmt}}" + (f" {unit}" if unit else "")


def missing_note(topic: str) -> str:
    """A note that a channel is missing or empty."""
    return f'<p class="note">channel <code>{esc(topic)}</code> is missing or empty</p>'


def guarded(topic: str, fn: Callable[[], str], schema: str) -> str:
    """Run one part's renderer; a malformed message gives a note naming the ``schema`` instead of an exception."""
    try:
        return fn()
    except MALFORMED as e:
        return (f'<p class="note malformed">channel <code>{esc(topic)}</code> does not follow the {esc(schema)} schema '
                f"({esc(type(e).__name__)}: {esc(e)}); part left out</p>")

