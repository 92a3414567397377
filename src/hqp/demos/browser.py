"""What runs in the page besides viser's client: URL state, the help overlay, PNG export.

viser renders an HTML element's content as given; an ``<img>`` whose source
cannot load runs its ``onerror`` attribute, which is how the small script
below gets into the page (viser has no script element). Each time the server
changes the element (a new state), the script runs again. It:

* keeps the address bar in step with the app: ``?scene=humanoid&backend=hqp&
  order=...`` (:func:`format_state`); on the page's first load, a URL that
  asks for another state is typed into the panel's *Link* field, which the
  server parses (:func:`parse_state`) and applies;
* shows the keyboard help overlay on ``?`` (and *Shortcuts* button) and
  pauses on the space bar (through the *Pause* checkbox: viser's hotkeys do
  not match the space bar); ``s``, ``r`` and shift + ``r`` are viser commands
  (hotkeys) handled by the server;
* composes every plot of the page into one PNG and downloads it (*Plots as
  PNG*); the history's CSV comes from the server (*Download CSV*).
"""

from __future__ import annotations

import html
import json
from collections.abc import Mapping, Sequence
from urllib.parse import parse_qs, quote, urlencode

__all__ = [
    "HELP",
    "LINK_LABEL",
    "STATE_KEYS",
    "client_html",
    "format_order",
    "format_state",
    "parse_order",
    "parse_state",
]

#: The URL's keys, in the order they are applied.
STATE_KEYS = ("scene", "backend", "formula", "solver", "order", "ghost")
LINK_LABEL = "Link"

#: Keyboard shortcuts: key -> what it does (the overlay's table).
HELP: tuple[tuple[str, str], ...] = (
    ("space", "pause / resume the controller"),
    ("s", "step one tick (while paused)"),
    ("r", "reset: robot, targets and obstacles back"),
    ("shift + r", "reset all: also priorities, backend and parameters"),
    ("?", "show / hide this help"),
    ("esc", "close this help"),
    ("drag", "a gizmo moves a target or an obstacle; the mouse elsewhere orbits"),
    ("double-click a plot", "reset its zoom"),
)


def format_order(levels: Sequence[Sequence[str]]) -> str:
    """``[["joint limits"], ["a", "b"]]`` -> ``"joint limits>a|b"`` (levels ``>``, shared ``|``)."""
    return ">".join("|".join(level) for level in levels)


def parse_order(text: str) -> list[list[str]]:
    """Inverse of :func:`format_order`."""
    return [[name.strip() for name in level.split("|") if name.strip()]
            for level in text.split(">") if level.strip()]  # fmt: skip


def format_state(state: Mapping[str, str | None]) -> str:
    """The query string (no ``?``) of a state; keys in :data:`STATE_KEYS` order, empty skipped."""
    return urlencode([(k, state[k]) for k in STATE_KEYS if state.get(k)])


def parse_state(query: str) -> dict[str, str]:
    """The state keys of a query string (a leading ``?`` is allowed; unknown keys dropped)."""
    query = query.strip()
    if "?" in query:
        query = query.split("?", 1)[1]
    parsed = parse_qs(query, keep_blank_values=False)
    return {k: parsed[k][-1] for k in STATE_KEYS if parsed.get(k)}


_SCRIPT = r"""
var el = this, w = window;
function editable(t) {
  return t && (t.tagName === 'INPUT' || t.tagName === 'TEXTAREA' || t.isContentEditable);
}
if (!w.__hqp) {
  w.__hqp = {applied: false};
  w.hqpHelp = function (show) {
    var o = document.getElementById('hqp-help');
    if (!o) {
      var tpl = document.getElementById('hqp-help-template');
      if (!tpl) return;
      o = document.createElement('div');
      o.id = 'hqp-help';
      o.innerHTML = tpl.innerHTML;
      o.style.cssText = 'position:fixed;inset:0;z-index:10000;display:none;' +
        'background:rgba(0,0,0,0.45);align-items:center;justify-content:center';
      o.addEventListener('click', function () { w.hqpHelp(false); });
      document.body.appendChild(o);
    }
    var visible = o.style.display !== 'none';
    var want = (show === undefined) ? !visible : show;
    o.style.display = want ? 'flex' : 'none';
  };
  w.hqpToggle = function (label) {
    var labels = document.querySelectorAll('label');
    for (var i = 0; i < labels.length; i++) {
      if (labels[i].textContent !== label) continue;
      var row = labels[i].closest('.mantine-Flex-root') || labels[i].parentNode.parentNode;
      var box = row && row.querySelector('input[type=checkbox]');
      if (box) { box.click(); return true; }
    }
    return false;
  };
  // Capture phase: the 3-D view stops key events from bubbling to the document.
  document.addEventListener('keydown', function (e) {
    if (editable(e.target) || e.ctrlKey || e.metaKey || e.altKey) return;
    if (e.key === '?') { w.hqpHelp(); e.preventDefault(); }
    else if (e.key === 'Escape') { w.hqpHelp(false); }
    else if (e.key === ' ') {
      // viser's hotkeys do not match the space bar: pause through the Pause checkbox
      // (preventDefault: a focused button is not pressed as well).
      if (w.hqpToggle('Pause')) e.preventDefault();
    }
  }, true);
  w.hqpPlotsPng = function () {
    var plots = Array.prototype.slice.call(document.querySelectorAll('.uplot'));
    plots = plots.filter(function (p) { return !p.closest('.mantine-Modal-content'); });
    if (!plots.length) return null;
    var pad = 8, titleH = 20, legendH = 18, width = 0, height = pad;
    plots.forEach(function (p) {
      var c = p.querySelector('canvas');
      width = Math.max(width, c.clientWidth);
      height += titleH + c.clientHeight + legendH + pad;
    });
    var out = document.createElement('canvas');
    out.width = width + 2 * pad; out.height = height;
    var ctx = out.getContext('2d');
    ctx.fillStyle = 'white'; ctx.fillRect(0, 0, out.width, out.height);
    var y = pad;
    plots.forEach(function (p) {
      var c = p.querySelector('canvas');
      var title = p.querySelector('.u-title');
      ctx.fillStyle = '#222'; ctx.font = 'bold 13px sans-serif';
      ctx.fillText(title ? title.textContent : '', pad, y + 14);
      y += titleH;
      ctx.drawImage(c, pad, y, c.clientWidth, c.clientHeight);
      y += c.clientHeight;
      var x = pad;
      ctx.font = '11px sans-serif';
      p.querySelectorAll('.u-legend .u-series').forEach(function (s, i) {
        if (i === 0) return;
        var label = s.querySelector('.u-label'), marker = s.querySelector('.u-marker');
        if (!label) return;
        ctx.fillStyle = marker ? getComputedStyle(marker).borderColor : '#222';
        ctx.fillRect(x, y + 6, 10, 3);
        ctx.fillStyle = '#222';
        ctx.fillText(label.textContent, x + 13, y + 12);
        x += 20 + ctx.measureText(label.textContent).width;
      });
      y += legendH + pad;
    });
    var url = out.toDataURL('image/png');
    var a = document.createElement('a');
    a.href = url; a.download = 'hqp-plots.png';
    document.body.appendChild(a); a.click(); a.remove();
    return url.length;
  };
}
function linkInput() {
  var labels = document.querySelectorAll('label');
  for (var i = 0; i < labels.length; i++) {
    if (labels[i].textContent === el.getAttribute('data-link')) {
      var row = labels[i].closest('.mantine-Flex-root') ||
        labels[i].parentNode.parentNode.parentNode;
      var input = row && row.querySelector('input');
      if (input) return input;
    }
  }
  return null;
}
w.__hqp.runs = (w.__hqp.runs || 0) + 1;
var state = el.getAttribute('data-state') || '';
var keys = JSON.parse(el.getAttribute('data-keys'));
if (!w.__hqp.applied) {
  var asked = new URLSearchParams(location.search), wanted = new URLSearchParams();
  keys.forEach(function (k) { if (asked.get(k)) wanted.set(k, asked.get(k)); });
  var current = new URLSearchParams(state), differs = false;
  wanted.forEach(function (v, k) { if (current.get(k) !== v) differs = true; });
  if (differs) {
    var input = linkInput();
    if (input) {
      w.__hqp.applied = true;
      var setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
      setter.call(input, wanted.toString());
      input.dispatchEvent(new Event('input', {bubbles: true}));
      return;
    }
    setTimeout(function () { el.querySelector('img').src = 'data:,retry' + Math.random(); }, 200);
    return;
  }
  w.__hqp.applied = true;
}
var others = new URLSearchParams(location.search);
keys.forEach(function (k) { others.delete(k); });
var query = state + (others.toString() ? (state ? '&' : '') + others.toString() : '');
var target = location.pathname + (query ? '?' + query : '') + location.hash;
if (target !== location.pathname + location.search + location.hash) {
  history.replaceState(null, '', target);
}
"""


def _help_html() -> str:
    rows = "".join(
        f'<tr><td style="padding:2px 14px 2px 0"><kbd style="border:1px solid #aaa;'
        f'border-radius:3px;padding:0 5px;background:#f4f4f4">{html.escape(k)}</kbd></td>'
        f"<td>{html.escape(v)}</td></tr>"
        for k, v in HELP
    )
    return (
        '<div style="background:white;border-radius:8px;padding:16px 20px;max-width:520px;'
        'box-shadow:0 4px 24px rgba(0,0,0,0.3);font-family:sans-serif;font-size:14px">'
        '<div style="font-weight:700;font-size:16px;margin-bottom:8px">Keyboard shortcuts</div>'
        f"<table>{rows}</table>"
        '<div style="margin-top:10px;color:#666;font-size:12px">The address bar keeps the scene, '
        "backend, formula, solver, order and ghost: copy it to share this set-up. "
        "Click anywhere to close.</div></div>"
    )


def client_html(state: str) -> str:
    """The element that carries the page script, its buttons and the help overlay."""
    script = html.escape(json.dumps(_SCRIPT), quote=True)
    button = (
        'style="border:1px solid #228be6;color:#228be6;background:white;border-radius:4px;'
        'padding:2px 8px;margin-right:6px;cursor:pointer;font-size:12px"'
    )
    return (
        f'<div class="hqp-client" data-state="{html.escape(state, quote=True)}" '
        f'data-link="{LINK_LABEL}" data-keys="{html.escape(json.dumps(STATE_KEYS), quote=True)}">'
        f'<button type="button" class="hqp-png" {button} '
        'onclick="window.hqpPlotsPng && window.hqpPlotsPng()">Plots as PNG</button>'
        f'<button type="button" class="hqp-help-button" {button} '
        'onclick="window.hqpHelp && window.hqpHelp()">Shortcuts (?)</button>'
        f'<template id="hqp-help-template">{_help_html()}</template>'
        f'<img alt="" src="data:,{quote(state)}" style="display:none" '
        f'onerror="(new Function({script})).call(this.parentNode)">'
        "</div>"
    )
