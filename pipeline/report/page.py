"""The report's HTML page: the figures, the RMS per trial as a table, and the session's
provenance (what the recording says about how it was made)."""
from __future__ import annotations

import json
from html import escape

from .session import Session


def html_page(session: Session, images: dict, chosen: list[int]) -> str:
    """images: title -> PNG file name (relative to the page)."""
    rec, info = session.rec, session.rec.info
    versions = json.loads(info.get("versions") or "{}")
    options = {k: v for k, v in rec.run_options.items() if v not in (None, [], "")}
    provenance = [("recording", rec.path), ("graph", f"{rec.graph_name} ({info.get('graph_file', '?')})"),
                  ("profile", info.get("profile_file") or "—"), ("session", rec.session),
                  ("started", info.get("start_time", "?")), ("host", info.get("host", "?")),
                  ("duration", f"{rec.duration:.2f} s of sample clock at {rec.base_rate:g} Hz"),
                  ("run options", json.dumps(options)), ("seeds", info.get("seeds", "{}")),
                  ("parameter changes", str(len(rec.changes))),
                  ("software", ", ".join(f"{k} {v}" for k, v in versions.items())),
                  ("state", "truncated: " + rec.recovered if rec.truncated else "complete")]
    rows = "".join(f"<tr><th>{escape(k)}</th><td>{escape(str(v))}</td></tr>" for k, v in provenance)
    header = "".join(f"<th>{escape(j.label)} RMS [°]</th>" for j in session.joints)
    trials = ""
    rms = [j.rms() for j in session.joints]
    for t in range(session.trials):
        cells = "".join(f'<td class="{"ok" if r[t] < session.target else "miss"}">{r[t]:.2f}</td>' for r in rms)
        trials += f"<tr><td>{t + 1}</td>{cells}</tr>"
    figures = "".join(f'<figure><img src="{escape(name)}" alt="{escape(title)}"><figcaption>{escape(title)}'
                      "</figcaption></figure>" for title, name in images.items())
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{escape(rec.graph_name)} — training report</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1100px}} img{{max-width:100%}}
table{{border-collapse:collapse;margin:1em 0}} th,td{{border:1px solid #ccc;padding:3px 8px;text-align:left}}
td.ok{{color:#1a7f37}} td.miss{{color:#b42318}} figure{{margin:1.5em 0}}</style></head>
<body><h1>{escape(rec.graph_name)}: training report</h1>
<p>{session.trials} trials of {session.trial_seconds:g} s; target RMS error {session.target:g}°;
angles shown for trials {", ".join(map(str, chosen))}.</p>
<h2>RMS tracking error per trial</h2><table><tr><th>trial</th>{header}</tr>{trials}</table>
{figures}
<h2>Provenance</h2><table>{rows}</table>
</body></html>
"""
