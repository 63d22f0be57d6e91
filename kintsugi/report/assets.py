"""The report's stylesheet and script, inlined into every page (nothing is loaded from the network)."""

from __future__ import annotations

CSS = r"""
:root { --fg: #1d2330; --muted: #667085; --line: #d9dee7; --bg: #ffffff; --panel: #f6f8fb;
        --ok: #1a7f37; --bad: #c62828; --warn: #9a6700; --accent: #2f5bd3; }
* { box-sizing: border-box; }
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif;
       color: var(--fg); background: var(--bg); margin: 0; padding: 0 24px 48px; }
header { border-bottom: 1px solid var(--line); margin: 0 -24px 16px; padding: 14px 24px; background: var(--panel); }
header h1 { font-size: 20px; margin: 0 0 4px; }
header .meta { color: var(--muted); font-size: 12.5px; }
h2 { font-size: 16px; margin: 26px 0 8px; border-bottom: 1px solid var(--line); padding-bottom: 4px; }
code, pre, .mono { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 12.5px; }
table { border-collapse: collapse; margin: 6px 0 10px; }
th, td { border: 1px solid var(--line); padding: 3px 9px; text-align: left; vertical-align: top; }
th { background: var(--panel); font-weight: 600; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; }
.cards { display: flex; flex-wrap: wrap; gap: 10px; margin: 8px 0; }
.card { border: 1px solid var(--line); border-radius: 6px; padding: 8px 14px; background: var(--panel); min-width: 130px; }
.card b { display: block; font-size: 19px; }
.card span { color: var(--muted); font-size: 12px; }
details > summary { cursor: pointer; }
details.episode, details.proposal { border: 1px solid var(--line); border-radius: 6px; margin: 6px 0; padding: 4px 10px; }
details.episode[open], details.proposal[open] { background: #fcfdff; }
details.step { border-left: 3px solid var(--line); margin: 4px 0 4px 4px; padding: 2px 0 2px 10px; }
details.step[open] { border-left-color: var(--accent); }
.tag { display: inline-block; border-radius: 10px; padding: 0 8px; font-size: 12px; border: 1px solid var(--line); background: #fff; }
.tag.kept, .tag.ok { color: var(--ok); border-color: #9fd3ac; }
.tag.apply_failed, .tag.bad, .tag.error { color: var(--bad); border-color: #f0b3b3; }
.tag.verifier_rejected { color: var(--warn); border-color: #e5cf8f; }
.muted { color: var(--muted); }
.obs { white-space: pre-wrap; background: var(--panel); border: 1px solid var(--line); border-radius: 4px; padding: 6px 8px; margin: 4px 0; max-height: 16em; overflow: auto; }
ul.tree { list-style: none; margin: 2px 0; padding-left: 18px; }
ul.tree.root { padding-left: 0; }
ul.tree li { margin: 1px 0; }
.node > summary { list-style: none; }
.node > summary::-webkit-details-marker { display: none; }
.node > summary::before { content: "\25B8"; display: inline-block; width: 1em; color: var(--muted); }
.node[open] > summary::before { content: "\25BE"; }
.leaf::before { content: "\2022"; display: inline-block; width: 1em; color: var(--muted); text-align: center; }
.atom { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 12.5px; }
.kind { font-size: 11px; color: var(--muted); margin-left: 4px; }
.key { font-family: "DejaVu Sans Mono", Menlo, monospace; font-size: 11.5px; color: var(--accent); cursor: pointer;
       border: 1px solid #c9d5f5; border-radius: 3px; padding: 0 4px; margin-left: 6px; background: #f3f6ff; }
.key:hover { background: #e3eaff; }
a.jump { font-size: 11px; margin-left: 4px; color: var(--muted); }
.src { margin: 4px 0 6px 18px; border: 1px solid var(--line); border-radius: 4px; background: #fbfbfb; overflow: auto; }
.src pre { margin: 0; padding: 4px 8px; }
.src .where { font-size: 11px; color: var(--muted); padding: 2px 8px; border-bottom: 1px solid var(--line); }
.ln { display: block; }
.ln.hit { background: #fff4c2; }
.ln i { font-style: normal; color: #a0a7b4; display: inline-block; width: 3.2em; user-select: none; }
.entry { margin: 6px 0; scroll-margin-top: 16px; }
.entry:target, .entry.flash { outline: 2px solid var(--accent); }
.entry .ekey { font-family: "DejaVu Sans Mono", monospace; font-size: 12px; font-weight: 600; }
.diff pre { margin: 0; }
.diff .add { background: #e6ffec; display: block; }
.diff .del { background: #ffebe9; display: block; }
.diff .hunk { color: var(--accent); display: block; }
.why td:first-child { white-space: nowrap; }
.facts { columns: 3 22em; font-family: "DejaVu Sans Mono", monospace; font-size: 12px; margin: 4px 0; }
svg.plot text { font: 11px system-ui, sans-serif; fill: #333; }
"""

JS = r"""
(function () {
  "use strict";
  var DATA = JSON.parse(document.getElementById("kintsugi-data").textContent);
  var TAGS = { action: "rule", derived: "derived", fact: "state", prev: "previous step", absent: "absent", compare: "holds", builtin: "built-in" };

  function el(tag, cls, text) {
    var e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }

  // ------------------------------------------------------------ KB sources
  // [key, layer, file:line, highlighted html], parsed and laid out only when first needed
  var SOURCES = null;
  function sources() {
    if (SOURCES) return SOURCES;
    SOURCES = {};
    var node = document.getElementById("kb-sources-data");
    if (node) JSON.parse(node.textContent).forEach(function (e) { SOURCES[e[0]] = { layer: e[1], file: e[2], html: e[3] }; });
    return SOURCES;
  }
  function entryPre(src) {
    var pre = el("pre", "hl");
    pre.innerHTML = src.html;
    return pre;
  }
  function fillKB() {
    var d = document.getElementById("kb-sources");
    if (!d || d.getAttribute("data-filled")) return;
    d.setAttribute("data-filled", "1");
    var layer = null, box = null, all = sources();
    Object.keys(all).forEach(function (key) {
      var s = all[key];
      if (s.layer !== layer) { layer = s.layer; box = el("div", "layer"); box.appendChild(el("h3", null, layer)); d.appendChild(box); }
      var e = el("div", "entry");
      e.id = "src-" + key;
      e.appendChild(el("span", "ekey", key));
      e.appendChild(document.createTextNode(" "));
      e.appendChild(el("span", "muted", s.file));
      e.appendChild(entryPre(s));
      box.appendChild(e);
    });
  }
  var kbd = document.getElementById("kb-sources");
  if (kbd) kbd.addEventListener("toggle", function () { if (kbd.open) fillKB(); });

  function sourceBox(key, where) {
    var box = el("div", "src");
    var src = sources()[key];
    if (!src) { box.appendChild(el("div", "where", key + ": no source entry in this KB (engine built-in)")); return box; }
    box.appendChild(el("div", "where", src.file + (where ? "  \u2014 clause at " + where : "")));
    var pre = entryPre(src);
    if (where) {
      var line = where.split(":").slice(-2, -1)[0];
      var hit = pre.querySelector('.ln[data-l="' + line + '"]');
      if (hit) hit.classList.add("hit");
    }
    box.appendChild(pre);
    return box;
  }

  function keyChip(key, where, host) {
    var frag = document.createDocumentFragment();
    var chip = el("span", "key", key);
    chip.title = "show the KB entry's source";
    chip.setAttribute("role", "button");
    chip.addEventListener("click", function (ev) {
      ev.preventDefault(); ev.stopPropagation();
      var open = host.querySelector(":scope > .src");
      if (open) { open.remove(); return; }
      var box = sourceBox(key, where);
      if (host.tagName === "DETAILS") host.open = true;
      var after = host.querySelector(":scope > summary, :scope > .row");
      if (after && after.nextSibling) host.insertBefore(box, after.nextSibling); else host.appendChild(box);
    });
    frag.appendChild(chip);
    if (sources()[key]) {
      var a = el("a", "jump", "\u2197");
      a.href = "#src-" + key;
      a.title = "go to the entry in the KB section";
      a.addEventListener("click", function (ev) {
        ev.stopPropagation(); ev.preventDefault();
        var d = document.getElementById("kb-sources");
        if (d) { d.open = true; fillKB(); }
        var t = document.getElementById("src-" + key);
        if (t) { t.scrollIntoView(); history.replaceState(null, "", "#src-" + key); t.classList.add("flash"); }
      });
      frag.appendChild(a);
    }
    return frag;
  }

  // ------------------------------------------------------------ proof trees
  // nodes[i] = [atom, key, kind, where, [child ids]]: subtrees shared between steps are stored once
  function renderNode(nodes, id, depth) {
    var n = nodes[id], atom = n[0], key = n[1], kind = n[2], where = n[3], kids = n[4];
    var li = el("li");
    function label(row) {
      row.appendChild(el("span", "atom", atom));
      row.appendChild(el("span", "kind", TAGS[kind] || kind));
    }
    if (kids.length) {
      var d = el("details", "node");
      d.setAttribute("data-atom", atom);
      var s = el("summary");
      label(s);
      s.appendChild(keyChip(key, where, d));
      d.appendChild(s);
      var filled = false;
      var fill = function () {
        if (filled) return; filled = true;
        var ul = el("ul", "tree");
        kids.forEach(function (c) { ul.appendChild(renderNode(nodes, c, depth + 1)); });
        d.appendChild(ul);
      };
      d.addEventListener("toggle", function () { if (d.open) fill(); });
      if (depth < 1) { d.open = true; fill(); }
      li.appendChild(d);
    } else {
      var row = el("div", "row leafrow");
      row.setAttribute("data-atom", atom);
      row.appendChild(el("span", "leaf"));
      label(row);
      li.appendChild(row);
      row.appendChild(keyChip(key, where, li));
    }
    return li;
  }

  function renderTree(nodes, root, host) {
    var ul = el("ul", "tree root");
    ul.appendChild(renderNode(nodes, root, 0));
    host.appendChild(ul);
  }

  function renderWhyNot(list, host) {
    if (!list || !list.length) return;
    host.appendChild(el("div", "muted", "why not (higher-priority candidates that did not fire):"));
    var t = el("table", "why");
    var h = el("tr");
    ["rule", "priority", "reason", "blocked by"].forEach(function (c) { h.appendChild(el("th", null, c)); });
    t.appendChild(h);
    list.forEach(function (w) {
      var tr = el("tr");
      var td = el("td"); td.appendChild(el("span", "mono", w.name)); td.appendChild(keyChip(w.key, null, td)); tr.appendChild(td);
      tr.appendChild(el("td", "num", w.priority));
      tr.appendChild(el("td", null, w.reason));
      var tb = el("td"); tb.appendChild(el("span", "mono", w.blocked_by));
      if (w.blocked_by_key) tb.appendChild(keyChip(w.blocked_by_key, null, tb));
      tr.appendChild(tb);
      t.appendChild(tr);
    });
    host.appendChild(t);
  }

  window.kintsugiRenderDecision = function (d, host, nodes, facts) {
    if (d.observation) { host.appendChild(el("div", "muted", "observation")); host.appendChild(el("div", "obs", d.observation)); }
    if (d.calls && d.calls.length) {
      var c = el("div"); c.appendChild(el("span", "muted", "skill call: "));
      c.appendChild(el("span", "mono", d.calls.map(function (x) { return typeof x === "string" ? x : x.primitive + "(" + x.args.join(", ") + ")"; }).join("; ")));
      host.appendChild(c);
    }
    if (d.feedback) { host.appendChild(el("div", "muted", "environment feedback")); host.appendChild(el("div", "obs", d.feedback)); }
    if (d.error) host.appendChild(el("div", "tag error", d.error));
    if (d.trace !== null && d.trace !== undefined) { host.appendChild(el("div", "muted", "proof")); renderTree(nodes, d.trace, host); }
    else if (d.status === "none") host.appendChild(el("div", "muted", "no rule applies to this state"));
    renderWhyNot(d.why_not, host);
    if (d.state) {
      var sd = el("details", "state");
      var n = (d.state.facts || []).length, p = (d.state.prev || []).length;
      sd.appendChild(el("summary", "muted", "state: " + n + " fact(s), " + p + " previous-step fact(s)"));
      sd.addEventListener("toggle", function () {
        if (!sd.open || sd.querySelector(".facts")) return;
        var box = el("div", "facts");
        (d.state.facts || []).forEach(function (f) { box.appendChild(el("div", null, facts[f])); });
        (d.state.prev || []).forEach(function (f) { box.appendChild(el("div", "muted", "prev " + facts[f])); });
        sd.appendChild(box);
      });
      host.appendChild(sd);
    }
  };


  // ------------------------------------------------------------ failed episodes
  function renderEpisode(ep, host) {
    if (ep.error) host.appendChild(el("div", "tag error", ep.error));
    ep.steps.forEach(function (s) {
      var d = el("details", "step");
      d.id = "ep" + ep.index + "-step" + s.step;
      var sm = el("summary");
      sm.appendChild(el("b", null, "step " + s.step + " "));
      sm.appendChild(el("span", "mono", s.action || s.status));
      if (s.rule) sm.appendChild(el("span", "muted", "  by " + s.rule));
      if (s.why_not && s.why_not.length) sm.appendChild(el("span", "tag", "why-not"));
      d.appendChild(sm);
      d.addEventListener("toggle", function () {
        if (!d.open || d.getAttribute("data-filled")) return;
        d.setAttribute("data-filled", "1");
        var body = el("div");
        window.kintsugiRenderDecision(s, body, ep.nodes, ep.facts);
        d.appendChild(body);
      });
      host.appendChild(d);
    });
  }

  document.querySelectorAll("details.episode").forEach(function (d) {
    d.addEventListener("toggle", function () {
      if (!d.open || d.getAttribute("data-filled")) return;
      d.setAttribute("data-filled", "1");
      var ep = JSON.parse(document.getElementById("episode-data-" + d.getAttribute("data-index")).textContent);
      var body = el("div");
      renderEpisode(ep, body);
      d.appendChild(body);
    });
  });

  var decision = document.getElementById("decision");
  if (decision && DATA.decision) window.kintsugiRenderDecision(DATA.decision, decision, DATA.decision.nodes, DATA.decision.facts);
  document.body.setAttribute("data-ready", "1");
})();
"""
