"""SampleGrid: an anywidget table of one page of sessions, FiftyOne's sample grid in small.

Each row shows a checkbox, two thumbnails (g*'s close-up and the best view with its mask) and
the row's cells; the failure-type cell is a coloured badge. The JavaScript is inline (nothing
fetched) and only draws: a click on a sortable header sends {"type": "sort", "key"}, a click on
a row {"type": "open", "id"}, and the checkboxes set ``selected``. Filtering, sorting and paging
are Python's (notebook/browser.py), which tests drive without a browser through ``emit``.
"""

from __future__ import annotations

import traitlets

from ovgrasp_studio.notebook.events import EventWidget
from ovgrasp_studio.notebook.html import FAILURE_COLORS

ESM = r"""
function render({ model, el }) {
  const root = document.createElement("div");
  root.className = "ovgrasp-grid";
  el.appendChild(root);
  const css = document.createElement("style");
  css.textContent = `
    .ovgrasp-grid { overflow-x: auto; }
    .ovgrasp-grid table { border-collapse: collapse; font: 12px/1.35 sans-serif; color: #1f2328; }
    .ovgrasp-grid th { background: #f6f8fa; text-align: left; padding: 4px 5px; border-bottom: 1px solid #d0d7de;
                       white-space: nowrap; user-select: none; }
    .ovgrasp-grid th.sortable { cursor: pointer; color: #0969da; }
    .ovgrasp-grid td { padding: 3px 5px; border-bottom: 1px solid #eaeef2; vertical-align: middle; }
    .ovgrasp-grid td.id { font: 11px monospace; max-width: 230px; overflow: hidden; text-overflow: ellipsis;
                          white-space: nowrap; }
    .ovgrasp-grid td.id .sub { font-family: sans-serif; white-space: normal; }
    .ovgrasp-grid td.words { max-width: 150px; }
    .ovgrasp-grid tr.row { cursor: pointer; }
    .ovgrasp-grid tr.row:hover { background: #f6f8fa; }
    .ovgrasp-grid tr.selected { background: #ddf4ff; }
    .ovgrasp-grid tr.active td { border-top: 2px solid #0969da; border-bottom: 2px solid #0969da; }
    .ovgrasp-grid img { display: block; border: 1px solid #d0d7de; background: white; }
    .ovgrasp-grid .blank { width: 96px; height: 96px; border: 1px dashed #d0d7de; color: #8c959f;
                           display: flex; align-items: center; justify-content: center; font-size: 11px; }
    .ovgrasp-grid .badge { color: white; border-radius: 4px; padding: 1px 6px; white-space: nowrap; }
    .ovgrasp-grid .sub { color: #57606a; font-size: 11px; }`;
  el.appendChild(css);
  function thumb(b64, alt) {
    if (!b64) { const d = document.createElement("div"); d.className = "blank"; d.textContent = alt; return d; }
    const img = document.createElement("img");
    img.src = "data:image/png;base64," + b64; img.width = 96; img.height = 96; img.alt = alt; img.title = alt;
    return img;
  }
  function draw() {
    const columns = model.get("columns"), rows = model.get("rows");
    const selected = new Set(model.get("selected")), active = model.get("active");
    const sort = model.get("sort"), desc = model.get("descending"), colors = model.get("colors");
    const table = document.createElement("table");
    const head = table.createTHead().insertRow();
    const all = document.createElement("input");
    all.type = "checkbox"; all.title = "select every row of this page";
    all.checked = rows.length > 0 && rows.every(r => selected.has(r.id));
    all.addEventListener("change", () => {
      const next = new Set(model.get("selected"));
      rows.forEach(r => all.checked ? next.add(r.id) : next.delete(r.id));
      model.set("selected", Array.from(next)); model.save_changes();
    });
    const th0 = document.createElement("th"); th0.appendChild(all); head.appendChild(th0);
    for (const label of ["g* close-up", "best view"]) {
      const th = document.createElement("th"); th.textContent = label; head.appendChild(th);
    }
    for (const c of columns) {
      const th = document.createElement("th");
      th.textContent = c.label + (c.key === sort ? (desc ? " ▼" : " ▲") : "");
      th.dataset.key = c.key;
      if (c.sortable) {
        th.className = "sortable"; th.title = "sort by " + c.label;
        th.addEventListener("click", () => model.send({ type: "sort", key: c.key }));
      }
      head.appendChild(th);
    }
    const body = table.createTBody();
    for (const r of rows) {
      const tr = body.insertRow();
      tr.className = "row" + (selected.has(r.id) ? " selected" : "") + (r.id === active ? " active" : "");
      tr.dataset.id = r.id;
      const box = document.createElement("input");
      box.type = "checkbox"; box.checked = selected.has(r.id);
      box.addEventListener("click", (ev) => ev.stopPropagation());
      box.addEventListener("change", () => {
        const next = new Set(model.get("selected"));
        box.checked ? next.add(r.id) : next.delete(r.id);
        model.set("selected", Array.from(next)); model.save_changes();
      });
      tr.insertCell().appendChild(box);
      tr.insertCell().appendChild(thumb(r.closeup, "no g*"));
      tr.insertCell().appendChild(thumb(r.view, "no view"));
      for (const c of columns) {
        const td = tr.insertCell();
        td.className = c.key;
        const value = r.cells[c.key];
        if (c.key === "failure_type" && value) {
          const b = document.createElement("span"); b.className = "badge";
          b.style.background = colors[value] || "#57606a"; b.textContent = value; td.appendChild(b);
        } else { td.textContent = value === null || value === undefined ? "—" : String(value); }
        if (c.key === "id") td.title = String(value);
        if (c.key === "id" && r.sub) {
          const s = document.createElement("div"); s.className = "sub"; s.textContent = r.sub; td.appendChild(s);
        }
      }
      tr.addEventListener("click", () => model.send({ type: "open", id: r.id }));
    }
    root.replaceChildren(table);
  }
  for (const name of ["rows", "columns", "selected", "active", "sort", "descending"]) model.on("change:" + name, draw);
  draw();
}
export default { render };
"""


class SampleGrid(EventWidget):
    _esm = ESM
    columns = traitlets.List([]).tag(sync=True)        # [{"key", "label", "sortable"}]
    rows = traitlets.List([]).tag(sync=True)           # [{"id", "cells": {key: text}, "sub", "closeup", "view"}]
    selected = traitlets.List([]).tag(sync=True)       # session ids, across pages
    active = traitlets.Unicode("").tag(sync=True)      # the opened row's session id
    sort = traitlets.Unicode("").tag(sync=True)
    descending = traitlets.Bool(True).tag(sync=True)
    colors = traitlets.Dict(FAILURE_COLORS).tag(sync=True)
