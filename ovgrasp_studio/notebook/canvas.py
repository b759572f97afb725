"""ImageCanvas: an anywidget that shows a PNG and reports clicks and brush strokes in image
pixels. The JavaScript is inline (no CDN, nothing fetched), and all the logic lives in
Python: the widget only draws ``image`` and sends {"type": "click", "x", "y"},
{"type": "stroke", "points": [[x, y], ...]} (mode "brush") or {"type": "box", "x0", "y0",
"x1", "y1"} (mode "box": a dragged rectangle) messages, which ``on_event`` callbacks receive.
Tests call ``emit`` with the same dicts."""

from __future__ import annotations

import traitlets

from ovgrasp_studio.notebook.events import EventWidget

ESM = r"""
function render({ model, el }) {
  const canvas = document.createElement("canvas");
  canvas.className = "ovgrasp-canvas";
  canvas.style.cursor = "crosshair";
  canvas.style.imageRendering = "pixelated";
  canvas.style.border = "1px solid #d0d7de";
  const ctx = canvas.getContext("2d");
  const img = new Image();
  let stroke = null;
  function draw() {
    const scale = model.get("scale");
    canvas.width = img.naturalWidth * scale; canvas.height = img.naturalHeight * scale;
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(img, 0, 0, canvas.width, canvas.height);
  }
  img.onload = draw;
  function load() { img.src = "data:image/png;base64," + model.get("image"); }
  function pixel(ev) {
    const r = canvas.getBoundingClientRect();
    return [(ev.clientX - r.left) * img.naturalWidth / r.width, (ev.clientY - r.top) * img.naturalHeight / r.height];
  }
  canvas.addEventListener("pointerdown", (ev) => {
    const [x, y] = pixel(ev);
    const mode = model.get("mode");
    if (mode === "brush" || mode === "box") { stroke = [[x, y]]; canvas.setPointerCapture(ev.pointerId); }
    else { model.send({ type: "click", x: x, y: y, button: ev.button }); }
  });
  canvas.addEventListener("pointermove", (ev) => {
    if (!stroke) return;
    const [x, y] = pixel(ev); stroke.push([x, y]);
    const s = model.get("scale");
    if (model.get("mode") === "box") {          // the rectangle so far, over a clean image
      draw(); const [x0, y0] = stroke[0];
      ctx.strokeStyle = "rgb(40,220,90)"; ctx.lineWidth = 2; ctx.strokeRect(x0 * s, y0 * s, (x - x0) * s, (y - y0) * s);
      return;
    }
    const r = model.get("brush_radius") * s;
    ctx.fillStyle = "rgba(40,220,90,0.5)"; ctx.beginPath(); ctx.arc(x * s, y * s, r, 0, 2 * Math.PI); ctx.fill();
  });
  const finish = () => {
    if (!stroke) return;
    if (model.get("mode") === "box") {
      const [x0, y0] = stroke[0], [x1, y1] = stroke[stroke.length - 1];
      model.send({ type: "box", x0: x0, y0: y0, x1: x1, y1: y1 });
    } else { model.send({ type: "stroke", points: stroke }); }
    stroke = null;
  };
  canvas.addEventListener("pointerup", finish);
  canvas.addEventListener("pointercancel", finish);
  model.on("change:image", load);
  model.on("change:scale", draw);
  el.appendChild(canvas);
  load();
}
export default { render };
"""


class ImageCanvas(EventWidget):
    _esm = ESM
    image = traitlets.Unicode("").tag(sync=True)          # base64 PNG
    scale = traitlets.Int(2).tag(sync=True)               # screen pixels per image pixel
    mode = traitlets.Unicode("click").tag(sync=True)      # "click" | "brush" | "box"
    brush_radius = traitlets.Float(4.0).tag(sync=True)    # image pixels
