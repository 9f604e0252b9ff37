// shapeprint report page: sortable score table, method (grid cell) selector, query
// browser, viewer wiring, and, with `#debug` in the URL, the status line tests read
// (renderer, triangles drawn, errors, requests blocked by the page's
// Content-Security-Policy, external resources).
(function () {
  "use strict";
  var errors = window.SP_ERRORS || [];
  var status = document.getElementById("status");
  var viewer = null;
  function $(id) { return document.getElementById(id); }
  function el(tag, cls, text) { var e = document.createElement(tag); if (cls) e.className = cls; if (text != null) e.textContent = text; return e; }
  function fmt(x) { return x == null ? "–" : x.toFixed(4); }
  var hash = new URLSearchParams(location.hash.slice(1));
  var debug = hash.has("debug");
  if (debug) status.hidden = false;
  function intParam(k, d) { var v = hash.get(k); return v != null && v !== "" && isFinite(+v) ? +v : d; }

  function rect(id) {
    var e = document.getElementById(id);
    if (!e || !e.offsetParent) return "none";
    var r = e.getBoundingClientRect();
    return [r.left, r.top, r.width, r.height].map(function (x) { return Math.round(x); }).join(",");
  }
  function setStatus(state) {
    if (!debug) return;
    var ext = 0;
    try {
      ext = performance.getEntriesByType("resource").filter(function (e) { return !/^(data|blob):/.test(e.name); }).length;
    } catch (e) { /* no resource timing */ }
    var parts = ["status: " + state,
      "renderer=" + (viewer ? viewer.renderer : "none"),
      "triangles=" + (viewer ? viewer.triangles() : 0),
      "errors=" + errors.length,
      "blocked=" + (window.SP_BLOCKED || 0),
      "external=" + ext,
      "interactive_ms=" + (performance.now()).toFixed(1),
      "viewrect=" + rect("view-a"), "viewrect2=" + rect("view-b"), "barrect=" + rect("colorbar")];
    status.textContent = parts.join("; ") + (errors.length ? " — " + errors.join(" | ") : "");
  }

  try {
    var data = JSON.parse($("sp-data").textContent);
    if (hash.get("only") === "viewer") document.body.classList.add("only-viewer");

    // ---- table ------------------------------------------------------------------------
    var table = $("scores");
    if (table) {
      var all = $("allcols");
      if (all) all.addEventListener("change", function () { table.classList.toggle("showall", all.checked); });
      var ths = table.querySelectorAll("thead th");
      ths.forEach(function (th, c) {
        th.addEventListener("click", function () {
          var desc = !th.classList.contains("sorted-desc");
          ths.forEach(function (t) { t.classList.remove("sorted-asc", "sorted-desc"); });
          th.classList.add(desc ? "sorted-desc" : "sorted-asc");
          var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
          rows.sort(function (a, b) {
            var x = a.cells[c].textContent, y = b.cells[c].textContent, nx = parseFloat(x), ny = parseFloat(y);
            var r = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : x.localeCompare(y, undefined, { numeric: true });
            return desc ? -r : r;
          });
          rows.forEach(function (r) { body.appendChild(r); });
        });
      });
    }

    // ---- viewer -----------------------------------------------------------------------
    if (data.meshes.length && $("view-a")) {
      viewer = SPViewer.init({
        canvasA: $("view-a"), canvasB: $("view-b"), figB: $("fig-b"), capA: $("cap-a"), capB: $("cap-b"),
        fieldSelect: $("field"), slider: $("slider"), label: $("field-label"), shared: $("shared"),
        colorbar: $("colorbar"), lo: $("cbar-lo"), hi: $("cbar-hi"), note: $("fallback-note")
      }, data.meshes, { forceFallback: hash.get("fallback") === "1" });
    }
    function meshOf(row) { var s = data.shapes[row]; return s && s.mesh != null ? s.mesh : null; }
    function showShapes(q, other) {
      if (!viewer) return;
      var a = q != null ? meshOf(q) : 0;
      if (a == null) a = 0;
      viewer.show(a, other != null ? meshOf(other) : null);
    }

    // ---- query browser ------------------------------------------------------------------
    var methodSel = $("method");
    var current = { m: 0, q: null, other: null };
    function thumb(row, cls, caption) {
      var s = data.shapes[row], d = el("div", "thumb " + cls);
      if (s.thumb) { var img = el("img"); img.src = s.thumb; img.alt = s.name; d.appendChild(img); }
      else d.appendChild(el("div", "noimg", "no shape"));
      d.appendChild(el("div", null, caption));
      d.appendChild(el("div", "muted", s.name + " · " + data.classes[s.class]));
      d.title = s.name + " (" + data.classes[s.class] + ")";
      return d;
    }
    function firstMiss(m, q) {
      var cls = data.shapes[q].class, r = m.ranking[q];
      for (var i = 0; i < r.length; i++) if (data.shapes[r[i]].class !== cls) return i;
      return -1;
    }
    function showQuery(q) {
      var m = data.methods[current.m];
      current.q = q;
      var box = $("qdetail"); box.innerHTML = "";
      var cls = data.shapes[q].class;
      box.appendChild(el("h3", null, "Query " + data.shapes[q].name + " (" + data.classes[cls] + ")"));
      box.appendChild(el("p", null, "AP " + fmt(m.ap[q]) + "; error of class " + data.classes[cls] + ": " + fmt(m.classError[cls]) + "; method " + m.id));
      var row = el("div", "thumbs");
      row.appendChild(thumb(q, "query", "query"));
      var fm = firstMiss(m, q);
      m.ranking[q].forEach(function (j, i) {
        var hit = data.shapes[j].class === cls;
        var t = thumb(j, (hit ? "hit" : "miss") + (i === fm ? " first" : ""), "#" + (i + 1) + (hit ? " hit" : i === fm ? " FIRST MISS" : " miss"));
        t.dataset.row = j;
        t.addEventListener("click", function () {
          row.querySelectorAll(".chosen").forEach(function (x) { x.classList.remove("chosen"); });
          t.classList.add("chosen"); current.other = j; showShapes(q, j);
        });
        if (current.other === j) t.classList.add("chosen");
        row.appendChild(t);
      });
      box.appendChild(row);
      document.querySelectorAll("#queries tr.selected").forEach(function (r) { r.classList.remove("selected"); });
      var tr = document.querySelector("#queries tr[data-q=\"" + q + "\"]");
      if (tr) tr.classList.add("selected");
      showShapes(q, current.other);
    }
    function showMethod(mi) {
      current.m = mi;
      var m = data.methods[mi];
      $("method-label").textContent = m.label;
      if (table) {
        table.querySelectorAll("tr.selected").forEach(function (r) { r.classList.remove("selected"); });
        if (m.row != null) { var tr = table.querySelector("tr[data-row=\"" + m.row + "\"]"); if (tr) tr.classList.add("selected"); }
      }
      var order = [];
      for (var q = 0; q < data.shapes.length; q++) if (m.ranking[q] && m.ap[q] != null) order.push(q);
      order.sort(function (a, b) { return m.ap[a] - m.ap[b] || a - b; });
      var body = $("queries").tBodies[0]; body.innerHTML = "";
      order.forEach(function (q) {
        var s = data.shapes[q], tr = el("tr"), fm = firstMiss(m, q);
        tr.dataset.q = q;
        tr.appendChild(el("td", null, s.name));
        tr.appendChild(el("td", null, data.classes[s.class]));
        tr.appendChild(el("td", m.ap[q] < 0.5 ? "bad" : null, fmt(m.ap[q])));
        tr.appendChild(el("td", null, fmt(m.classError[s.class])));
        tr.appendChild(el("td", null, fm < 0 ? "none in 2R" : "#" + (fm + 1) + " " + data.shapes[m.ranking[q][fm]].name));
        tr.addEventListener("click", function () { current.other = null; showQuery(q); });
        body.appendChild(tr);
      });
      var q0 = intParam("q", order.length ? order[0] : null);
      if (q0 != null && data.shapes[q0]) showQuery(q0); else showShapes(null, null);
    }
    if (methodSel && data.methods.length) {
      data.methods.forEach(function (m, i) { var o = el("option", null, m.id + (m.label ? " — " + m.label : "")); o.value = i; methodSel.appendChild(o); });
      var m0 = Math.min(Math.max(0, intParam("method", 0)), data.methods.length - 1);
      methodSel.value = m0;
      methodSel.addEventListener("change", function () { current.other = null; showMethod(+methodSel.value); });
      current.other = intParam("other", null);
      showMethod(m0);
    } else {
      showShapes(null, null);
    }
    if (viewer) {
      var first = data.meshes[0].fields.length ? data.meshes[0].fields[0].group : null;
      var init = data.initialField || [first, 0];
      var g = hash.get("field");
      viewer.setField(g != null ? (g || null) : init[0], intParam("i", init[1]));
    }
    setStatus("ready");
    setStatus("ready"); // again: the rectangles as laid out with the final status text
  } catch (e) {
    errors.push(String(e && e.stack || e));
    setStatus("failed");
  }
  // Late errors or policy violations still reach the status line.
  window.addEventListener("error", function () { setStatus("ready"); });
  document.addEventListener("securitypolicyviolation", function () { setStatus("ready"); });
})();
