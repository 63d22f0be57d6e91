"""Assemble the one-file HTML report: static summary tables, lazily rendered traces."""

from __future__ import annotations

import html
import json
from typing import Any

from .assets import CSS, JS
from .collect import Proposal, RunData
from .sources import EntrySource, highlight_diff, highlight_kb, sources_data, style_css

E = html.escape


def _data_script(data: Any, id: str = "kintsugi-data") -> str:
    """JSON in an inert script element; parsed by the page only when it is needed."""
    text = json.dumps(data, separators=(",", ":"), sort_keys=True, ensure_ascii=False)
    # inside <script>, "</" could close the element and "<!--" open a comment
    text = text.replace("</", "<\\/").replace("<!--", "\\u003c!--")
    return f'<script type="application/json" id="{id}">{text}</script>'


def _page(title: str, subtitle: str, body: list[str], data: dict, episodes: list[dict] = ()) -> str:
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        # nothing may come from the network: no external script, style, font, image or frame
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data:\">",
        f"<title>{E(title)}</title>",
        f"<style>{CSS}\n{style_css()}</style>",
        "</head><body>",
        f'<header><h1>{E(title)}</h1><div class="meta">{subtitle}</div></header>',
        *body,
        _data_script(data),
        *(_data_script(ep, f"episode-data-{ep['index']}") for ep in episodes),
        f"<script>{JS}</script>",
        "</body></html>",
    ]) + "\n"


def _card(value: Any, label: str) -> str:
    return f'<div class="card"><b>{E(str(value))}</b><span>{E(label)}</span></div>'


def _num(x: Any) -> str:
    return "n/a" if x is None else str(x)


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"


def _summary_section(run: RunData) -> list[str]:
    s = run.summary
    out = ['<section id="summary"><h2>Run summary</h2>']
    if s:
        cards = [_card(f"{s.get('solved', '?')}/{s.get('total', '?')}", "solved"), _card(_pct(s.get("success_rate")), "success rate"), _card(_num(s.get("mean_steps")), "mean steps (solved)")]
        if "wall_s" in s:
            cards.append(_card(f"{s['wall_s']:.1f} s", "wall time"))
        if "engine_share" in s and s["engine_share"] is not None:
            cards.append(_card(_pct(s["engine_share"]), "time in the engine"))
        out.append('<div class="cards">' + "".join(cards) + "</div>")
        meta = [(k, s[k]) for k in ("domain", "bank", "kb", "kb_sha", "workers", "llm_calls") if k in s]
        if meta:
            out.append("<table>" + "".join(f"<tr><th>{E(k)}</th><td class=mono>{E(str(v))}</td></tr>" for k, v in meta) + "</table>")
        fams = s.get("per_family") or {}
        if fams:
            out.append('<h3>Per family</h3><table id="families"><tr><th>family</th><th class=num>solved</th><th class=num>total</th><th class=num>success</th><th class=num>mean steps</th></tr>')
            for name, v in fams.items():
                out.append(f"<tr><td class=mono>{E(name)}</td><td class=num>{v.get('solved')}</td><td class=num>{v.get('total')}</td><td class=num>{_pct(v.get('success_rate'))}</td><td class=num>{E(_num(v.get('mean_steps')))}</td></tr>")
            out.append("</table>")
        for name, b in (s.get("baselines") or {}).items():
            out.append(f"<div>baseline <b>{E(name)}</b>: solved {b.get('solved')}/{b.get('total')} ({_pct(b.get('success_rate'))}), mean steps {E(_num(b.get('mean_steps')))}</div>")
    if run.manifest:
        m = run.manifest
        rows = [(k, m[k]) for k in ("domain", "scaffold", "focus", "protect", "health", "editor", "model", "rounds", "final_sha") if m.get(k) is not None]
        if isinstance(m.get("final_focus"), dict):
            rows.append(("final focus", f"{m['final_focus'].get('solved')}/{m['final_focus'].get('total')}"))
        if isinstance(m.get("budget"), dict):
            rows.append(("budget", ", ".join(f"{k} {v}" for k, v in m["budget"].items())))
        out.append("<table>" + "".join(f"<tr><th>{E(k)}</th><td class=mono>{E(str(v))}</td></tr>" for k, v in rows) + "</table>")
    if not s and not run.manifest:
        out.append('<p class="muted">no summary.json in this folder</p>')
    out.append("</section>")
    return out


def svg_curve(curve: tuple[tuple[int, float], ...], width: int = 420, height: int = 220) -> str:
    """The success-vs-accepted-edits step plot as inline SVG."""
    if not curve:
        return '<p class="muted">no evaluated proposal, no curve</p>'
    left, right, top, bottom = 44, 14, 12, 34
    w, h = width - left - right, height - top - bottom
    xmax = max(1, max(x for x, _ in curve))

    def X(x: float) -> float:
        return left + w * x / xmax

    def Y(y: float) -> float:
        return top + h * (1 - y)

    parts = [f'<svg class="plot" id="curve" xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" role="img" aria-label="focus success versus accepted edits">']
    for t in (0, 0.25, 0.5, 0.75, 1.0):
        parts.append(f'<line x1="{left}" x2="{left + w}" y1="{Y(t):.1f}" y2="{Y(t):.1f}" stroke="#e3e7ee"/><text x="{left - 6}" y="{Y(t) + 4:.1f}" text-anchor="end">{int(t * 100)}%</text>')
    for x in range(0, xmax + 1, max(1, xmax // 10)):
        parts.append(f'<text x="{X(x):.1f}" y="{top + h + 16}" text-anchor="middle">{x}</text>')
    pts = []
    for i, (x, y) in enumerate(curve):
        if i:
            pts.append(f"{X(x):.1f},{Y(curve[i - 1][1]):.1f}")
        pts.append(f"{X(x):.1f},{Y(y):.1f}")
    parts.append(f'<polyline fill="none" stroke="#2f5bd3" stroke-width="2" points="{" ".join(pts)}"/>')
    for x, y in curve:
        parts.append(f'<circle cx="{X(x):.1f}" cy="{Y(y):.1f}" r="3.5" fill="#2f5bd3"><title>{x} accepted: {100 * y:.1f}%</title></circle>')
    parts.append(f'<text x="{left + w / 2:.1f}" y="{height - 4}" text-anchor="middle">accepted edits</text>')
    parts.append(f'<text x="12" y="{top + h / 2:.1f}" transform="rotate(-90 12 {top + h / 2:.1f})" text-anchor="middle">focus success</text>')
    parts.append("</svg>")
    return "".join(parts)


def _metrics_table(p: Proposal) -> str:
    rows = []
    for bank in ("focus", "protect"):
        b = (p.before or {}).get(bank) or {}
        a = (p.after or {}).get(bank) or {}
        if not (a or b):
            continue
        for label, k in (("solved", "solved"), ("health", "health"), ("mean steps", "mean_steps")):
            bv, av = b.get(k), a.get(k)
            if bv is None and av is None:
                continue
            if k == "solved":
                bv = f"{bv}/{b.get('total')}" if bv is not None else None
                av = f"{av}/{a.get('total')}" if av is not None else None
            fmt = lambda v: "n/a" if v is None else (f"{v:.3g}" if isinstance(v, float) else str(v))  # noqa: E731
            rows.append(f"<tr><td>{bank} <span class=muted>{E(str(b.get('bank') or a.get('bank') or ''))}</span></td><td>{label}</td><td class=num>{E(fmt(bv))}</td><td class=num>{E(fmt(av))}</td></tr>")
    if not rows:
        return '<div class="muted">not evaluated (the applier refused it)</div>'
    return '<table class="metrics"><tr><th>bank</th><th>figure</th><th class=num>before</th><th class=num>after</th></tr>' + "".join(rows) + "</table>"


def _proposals_section(run: RunData) -> list[str]:
    out = ['<section id="proposals"><h2>Edits: success vs accepted edits, and every proposal</h2>', svg_curve(run.curve)]
    counts: dict[str, int] = {}
    for p in run.proposals:
        counts[p.klass] = counts.get(p.klass, 0) + 1
    out.append("<p>" + ", ".join(f'<span class="tag {E(k)}">{E(k)}</span> {v}' for k, v in sorted(counts.items())) + "</p>")
    for p in run.proposals:
        cls = "kept" if p.decision == "kept" else p.decision
        out.append(f'<details class="proposal" id="proposal-{p.id}"><summary><b>#{p.id}</b> <span class="tag {E(cls)}">{E(p.klass)}</span>'
                   f'{(" <span class=muted>" + E(p.reason) + "</span>") if p.reason and p.reason != p.decision else ""} '
                   f'<span class="mono">{E(p.op)} {E(p.key)}</span></summary>')
        if p.diff.get("rationale"):
            out.append(f"<p><b>rationale</b>: {E(str(p.diff['rationale']))}</p>")
        if p.message:
            out.append(f'<div class="obs">{E(p.message)}</div>')
        out.append(_metrics_table(p))
        payload = p.diff.get("payload", p.diff.get("raw", ""))
        if isinstance(payload, str) and payload:
            body = highlight_kb(payload) if "raw" not in p.diff else E(payload)
            out.append(f'<div class="muted">payload</div><pre class="hl">{body}</pre>')
        elif payload:
            out.append(f'<div class="muted">payload</div><pre>{E(json.dumps(payload, indent=1))}</pre>')
        if p.unified:
            out.append(f'<div class="muted">diff of the KB text</div><div class="diff"><pre class="hl">{highlight_diff(p.unified)}</pre></div>')
        out.append("</details>")
    out.append("</section>")
    return out


def fact_text(f: list) -> str:
    """A state fact ``[pred, args...]`` as the KB writes it: ``pos(goal,x,-25)``."""
    from ..engine import fact_to_asp
    from ..errors import StateError

    try:
        return fact_to_asp(tuple(_freeze(x) for x in f))
    except (StateError, TypeError, IndexError):
        return json.dumps(f)


def _freeze(v):
    return tuple(_freeze(x) for x in v) if isinstance(v, list) else v


class _Facts:
    """State facts repeat from step to step: each distinct fact text is stored once per episode."""

    def __init__(self) -> None:
        self.texts: list[str] = []
        self.ids: dict[str, int] = {}

    def add(self, f) -> int:
        t = fact_text(f) if isinstance(f, list) else str(f)
        i = self.ids.get(t)
        if i is None:
            i = self.ids[t] = len(self.texts)
            self.texts.append(t)
        return i

    def state(self, st: dict) -> dict:
        return {"facts": [self.add(f) for f in st.get("facts", [])], "prev": [self.add(f) for f in st.get("prev", [])]}


class _Interner:
    """Proof subtrees shared between steps are stored once: ``nodes[i] = [atom, key, kind, where, [child ids]]``."""

    def __init__(self) -> None:
        self.nodes: list[list] = []
        self.ids: dict[tuple, int] = {}

    def add(self, n: dict) -> int:
        kids = tuple(self.add(c) for c in n.get("children", ()) if isinstance(c, dict))
        sig = (n.get("atom"), n.get("key"), n.get("kind"), n.get("where", ""), kids)
        i = self.ids.get(sig)
        if i is None:
            i = self.ids[sig] = len(self.nodes)
            self.nodes.append([sig[0], sig[1], sig[2], sig[3], list(kids)])
        return i


def _episode_view(ep: dict, index: int) -> dict:
    steps = []
    nodes = _Interner()
    facts = _Facts()
    last_feedback = None
    for s in ep.get("steps", []):
        if isinstance(s, dict):
            s = dict(s)
            if "observation" not in s and last_feedback:
                # older run folders keep no observation text: the previous step's feedback is it
                s["observation"] = last_feedback
            last_feedback = s.get("feedback")
            if isinstance(s.get("trace"), dict):
                s["trace"] = nodes.add(s["trace"])
            if isinstance(s.get("state"), dict):
                s["state"] = facts.state(s["state"])
            steps.append(s)
    return {"index": index, "id": ep.get("episode_id"), "family": ep.get("family"), "error": ep.get("error"), "steps": steps, "nodes": nodes.nodes, "facts": facts.texts}


def _failed_section(run: RunData) -> tuple[list[str], list[dict]]:
    out = [f'<section id="failed"><h2>Failed episodes ({len(run.failed)})</h2>']
    if not run.failed:
        out.append('<p class="muted">no failed episode in this run</p>')
    data = []
    for i, ep in enumerate(run.failed):
        view = _episode_view(ep, i)
        data.append(view)
        last = view["steps"][-1] if view["steps"] else {}
        err = ' &middot; <span class="tag error">error</span>' if view["error"] else ""
        out.append(f'<details class="episode" data-index="{i}" id="episode-{i}"><summary><b class="mono">{E(str(view["id"]))}</b> '
                   f'<span class="muted">{E(str(view["family"] or ""))}</span> &middot; {len(view["steps"])} step(s)'
                   f"{err}"
                   f' &middot; last: <span class="mono">{E(str(last.get("action") or last.get("status") or ""))}</span></summary></details>')
    out.append("</section>")
    return out, data


def _kb_section(sources: list[EntrySource] | None, kb_path: str | None) -> list[str]:
    if sources is None:
        return ['<section><h2>KB sources</h2><p class="muted">the KB of this run was not found; pass --kb PATH to show entry sources</p></section>']
    return [f'<details id="kb-sources"><summary><h2 style="display:inline">KB sources</h2> <span class="muted">{E(kb_path or "")} &middot; {len(sources)} entries</span></summary>',
            "</details>", _data_script(sources_data(sources), "kb-sources-data")]


def run_page(run: RunData, sources: list[EntrySource] | None) -> str:
    body = _summary_section(run)
    if run.is_evolve:
        body += _proposals_section(run)
    failed, episodes = _failed_section(run)
    body += failed
    body += _kb_section(sources, run.kb_path)
    title = "Kintsugi run report"
    s = run.summary
    # no generation time: the same run folder always gives the same bytes
    sub = E(f"{run.path}" + (f" · {s.get('domain', '')} {s.get('bank', '')}" if s else ""))
    return _page(title, sub, body, {"episodes": len(episodes)}, episodes)


def decision_page(decision: dict, state: dict, sources: list[EntrySource], kb_path: str, state_path: str) -> str:
    """``kintsugi solve --format html``: one decision with its proof tree, why-not and the KB."""
    d = dict(decision)
    table = _Facts()
    d["state"] = table.state(state)
    d["facts"] = table.texts
    nodes = _Interner()
    if isinstance(d.get("trace"), dict):
        d["trace"] = nodes.add(d["trace"])
    d["nodes"] = nodes.nodes
    head = d.get("action") or d.get("status")
    body = ['<section><h2>Decision</h2>', '<div class="cards">', _card(head, "action" if d.get("action") else "status")]
    if d.get("rule_key"):
        body.append(_card(d["rule_key"], f"rule (priority {d.get('priority')})"))
    body.append("</div>")
    if d.get("effects"):
        body.append(f'<div><span class="muted">expected effects: </span><span class="mono">{E(", ".join(d["effects"]))}</span></div>')
    body += ['<div id="decision"></div></section>', *_kb_section(sources, kb_path)]
    return _page("Kintsugi decision", E(f"{kb_path} · state {state_path}"), body, {"episodes": 0, "decision": d})
