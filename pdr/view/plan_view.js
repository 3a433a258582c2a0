// The plan view shared by the replay page and the live page (pdr/view/plan_view.py inlines it into both):
// the map's SVG (map metres, y up, drawn at (x, -y)), its view box, zoom and pan, the north arrow and
// the scale bar, a metric grid, and the walker (dot, heading arrow, accuracy cone, disturbed ring).
function pdrPlanView(o) {
  "use strict";
  // o: { svg, northDeg(): the plan's map_north_deg, onView(): after every change of the view,
  //      onUser(): when the user zooms or pans }
  var NS = "http://www.w3.org/2000/svg", svg = o.svg;
  var V = { vb: null, u: null };
  function $(id) { return document.getElementById(id); }
  function el(name, attrs, parent) {
    var e = document.createElementNS(NS, name);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  // map metres per screen pixel: read from the layout once per view (a read after a change of the
  // drawing would lay the page out again), cleared when the view or the window changes
  function mpp() {
    if (V.u === null) { var m = svg.getScreenCTM(); V.u = m && m.a ? 1 / m.a : 1; }
    return V.u;
  }
  // the sector of half-width s (deg) about heading h (deg clockwise from +y) of radius r at (cx, cy), SVG units
  function sector(cx, cy, r, h, s) {
    var rad = Math.PI / 180;
    if (s >= 179) return "M" + (cx - r) + " " + cy + "a" + r + " " + r + " 0 1 0 " + 2 * r + " 0a" + r + " " + r + " 0 1 0 " + (-2 * r) + " 0Z";
    var a1 = (h - s) * rad, a2 = (h + s) * rad;
    return "M" + cx + " " + cy + "L" + (cx + r * Math.sin(a1)) + " " + (cy - r * Math.cos(a1)) +
      "A" + r + " " + r + " 0 " + (2 * s > 180 ? 1 : 0) + " 1 " + (cx + r * Math.sin(a2)) + " " + (cy - r * Math.cos(a2)) + "Z";
  }
  // the scale bar's length, m: 1, 2 or 5 times a power of ten, at most `target_m`
  function niceLength(target_m) {
    var e = Math.pow(10, Math.floor(Math.log10(target_m))), L = e;
    [1, 2, 5, 10].forEach(function (m) { if (m * e <= target_m) L = m * e; });
    return L;
  }
  function overlay() {
    var r = svg.getBoundingClientRect(), u = mpp();
    $("north").setAttribute("transform", "translate(" + (r.width - 34) + ",40) rotate(" + (-o.northDeg()) + ")");
    var L = niceLength(120 * u), px = L / u, g = $("scale");
    g.setAttribute("transform", "translate(16," + (r.height - 18) + ")");
    g.querySelector("rect").setAttribute("width", px + 8);
    g.querySelector("path").setAttribute("d", "M0 -4V0H" + px + "V-4");
    var t = g.querySelector("text"); t.setAttribute("x", px / 2); t.setAttribute("y", -5);
    t.textContent = (L >= 1 ? L.toFixed(0) : L.toPrecision(1)) + " m";
  }
  function setView(vb) {
    V.vb = vb; V.u = null;
    var box = vb.x + " " + vb.y + " " + vb.w + " " + vb.h;
    svg.setAttribute("viewBox", box);
    $("movers").setAttribute("viewBox", box);
    overlay();
    if (o.onView) o.onView();
  }
  // the view on the box (x0, y0)-(x1, y1), m, grown to at least minSpan_m across, then to the plan's
  // bounds [x0, y0, x1, y1] when given, with a margin of a tenth
  function fitBox(x0, y0, x1, y1, minSpan_m, bounds) {
    if (!isFinite(x0)) { x0 = -10; y0 = -10; x1 = 10; y1 = 10; }
    var grow = function (lo, hi, span) { var m = (lo + hi) / 2, h = Math.max(hi - lo, span) / 2; return [m - h, m + h]; };
    var gx = grow(x0, x1, minSpan_m), gy = grow(y0, y1, minSpan_m);
    x0 = gx[0]; x1 = gx[1]; y0 = gy[0]; y1 = gy[1];
    if (bounds) { x0 = Math.min(x0, bounds[0]); y0 = Math.min(y0, bounds[1]); x1 = Math.max(x1, bounds[2]); y1 = Math.max(y1, bounds[3]); }
    var pad = 0.1 * Math.max(x1 - x0, y1 - y0, 2);
    setView({ x: x0 - pad, y: -y1 - pad, w: x1 - x0 + 2 * pad, h: y1 - y0 + 2 * pad });
  }
  function zoomAt(f, cx, cy) {
    var vb = V.vb, r = svg.getBoundingClientRect(), m = svg.getScreenCTM();
    if (cx === undefined) { cx = r.left + r.width / 2; cy = r.top + r.height / 2; }
    var p = svg.createSVGPoint(); p.x = cx; p.y = cy; p = p.matrixTransform(m.inverse());
    setView({ x: p.x - (p.x - vb.x) * f, y: p.y - (p.y - vb.y) * f, w: vb.w * f, h: vb.h * f });
  }
  function user() { if (o.onUser) o.onUser(); }
  // a metric grid over the whole view (lines every scale-bar length / 2), for a walk without a plan
  function grid(g) {
    g.textContent = "";
    var vb = V.vb, u = mpp(), step = niceLength(120 * u) / 2, d = [];
    if (!vb || !(step > 0)) return;
    for (var x = Math.ceil(vb.x / step) * step; x <= vb.x + vb.w; x += step) d.push("M" + x + " " + vb.y + "V" + (vb.y + vb.h));
    for (var y = Math.ceil(vb.y / step) * step; y <= vb.y + vb.h; y += step) d.push("M" + vb.x + " " + y + "H" + (vb.x + vb.w));
    el("path", { "class": "gridlines", d: d.join("") }, g);
    el("path", { "class": "gridaxes", d: "M" + vb.x + " 0H" + (vb.x + vb.w) + "M0 " + vb.y + "V" + (vb.y + vb.h) }, g);
  }
  // a walker: dot, disturbed ring, and with `heading` an arrow and an accuracy cone, in `colour`
  function makeWalker(parent, kind, colour, heading) {
    var g = el("g", { "class": "walker " + kind }, parent);
    var w = { g: g, kind: kind };
    if (heading) {
      w.cone = el("path", { "class": "cone", fill: colour }, g);
      w.arrow = el("line", { "class": "arrow", stroke: colour }, g);
    }
    w.ring = el("circle", { "class": "ring", display: "none" }, g);
    w.dot = el("circle", { "class": "dot", fill: colour }, g);
    return w;
  }
  // put a walker at s = {x, y (m), heading_deg, sigma_deg (cone half-width), disturbed}; sizes in pixels
  // (u: metres per pixel, mpp(), read once before a batch of walkers: each read after a change lays out the page)
  function placeWalker(w, s, u) {
    if (s.x === null || s.x === undefined || !s.visible) { w.g.setAttribute("display", "none"); return; }
    if (u === undefined) u = mpp();
    w.g.setAttribute("display", "inline");
    var cx = s.x, cy = -s.y, r = (w.kind === "truth" ? 5 : 6) * u;
    w.dot.setAttribute("cx", cx); w.dot.setAttribute("cy", cy); w.dot.setAttribute("r", r);
    w.ring.setAttribute("cx", cx); w.ring.setAttribute("cy", cy); w.ring.setAttribute("r", 10 * u);
    w.ring.setAttribute("display", s.disturbed ? "inline" : "none");
    if (!w.arrow) return;
    var h = s.heading_deg, L = 26 * u;
    if (h === null || h === undefined) { w.arrow.setAttribute("display", "none"); w.cone.setAttribute("display", "none"); return; }
    var a = h * Math.PI / 180;
    w.arrow.setAttribute("display", "inline");
    w.arrow.setAttribute("x1", cx); w.arrow.setAttribute("y1", cy);
    w.arrow.setAttribute("x2", cx + L * Math.sin(a)); w.arrow.setAttribute("y2", cy - L * Math.cos(a));
    // the cone only once the heading has an accuracy: before the compass's first fix σ is the
    // filter's first guess (90° or more), which is no cone but a disc
    if (s.sigma_deg === null || s.sigma_deg === undefined || !(s.sigma_deg < 90)) w.cone.setAttribute("display", "none");
    else { w.cone.setAttribute("display", "inline"); w.cone.setAttribute("d", sector(cx, cy, 40 * u, h, Math.max(s.sigma_deg, 1))); }
  }

  $("zin").addEventListener("click", function () { user(); zoomAt(1 / 1.5); });
  $("zout").addEventListener("click", function () { user(); zoomAt(1.5); });
  svg.addEventListener("wheel", function (e) { e.preventDefault(); user(); zoomAt(Math.exp(Math.max(-1, Math.min(1, e.deltaY * 0.002))), e.clientX, e.clientY); }, { passive: false });
  var drag = null;
  svg.addEventListener("pointerdown", function (e) { drag = { x: e.clientX, y: e.clientY, vb: V.vb, u: mpp() }; svg.setPointerCapture(e.pointerId); svg.classList.add("dragging"); });
  svg.addEventListener("pointermove", function (e) {
    if (!drag) return;
    user();
    setView({ x: drag.vb.x - (e.clientX - drag.x) * drag.u, y: drag.vb.y - (e.clientY - drag.y) * drag.u, w: drag.vb.w, h: drag.vb.h });
  });
  function endDrag() { drag = null; svg.classList.remove("dragging"); }
  svg.addEventListener("pointerup", endDrag);
  svg.addEventListener("pointercancel", endDrag);
  window.addEventListener("resize", function () { V.u = null; overlay(); if (o.onView) o.onView(); });

  return { el: el, mpp: mpp, sector: sector, setView: setView, fitBox: fitBox, zoomAt: zoomAt, grid: grid,
           makeWalker: makeWalker, placeWalker: placeWalker, view: function () { return V.vb; } };
}
