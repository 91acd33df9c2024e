/* servoctc report: a small player of the recorded motion on a <canvas>.
   Draws the scene written by servoctc.output.animation.Scene.to_json(): the same
   elements as the GIF/MP4 animation. No libraries, no network.
   A planar scene is drawn in (x, z); a spatial one (scene.dim === 3) through an
   orthographic camera, the same projection as servoctc.output.animation.View: drag to
   orbit (azimuth, elevation), wheel to zoom, double-click to reset, buttons for the
   named views. Everything is drawn through proj(p): world point -> canvas pixels. */
(function () {
  "use strict";
  var scene = JSON.parse(document.getElementById("scene-data").textContent);
  var canvas = document.getElementById("stage");
  var ctx = canvas.getContext("2d");
  var slider = document.getElementById("slider");
  var playBtn = document.getElementById("play");
  var speedSel = document.getElementById("speed");
  var timeEl = document.getElementById("time");
  var t = scene.t, n = t.length, C = scene.colors, links = scene.links || [];
  var frame = 0, playing = false, simTime = t[0], last = null;
  slider.max = String(n - 1);
  var is3d = scene.dim === 3, b = scene.bounds, pad = 40, proj, cam = null;

  if (!is3d) {
    // world (x, z) -> canvas pixels, equal scale on both axes; canvas shaped like the scene
    canvas.height = Math.round(Math.max(360, Math.min(720, (canvas.width - 120) * (b[3] - b[2]) / (b[1] - b[0]) + 2 * pad)));
    var sx = (canvas.width - 2 * pad) / (b[1] - b[0]);
    var sz = (canvas.height - 2 * pad) / (b[3] - b[2]);
    var s = Math.min(sx, sz);
    var ox = pad + 0.5 * (canvas.width - 2 * pad - s * (b[1] - b[0]));
    var oz = pad + 0.5 * (canvas.height - 2 * pad - s * (b[3] - b[2]));
    proj = function (p) { return [ox + s * (p[0] - b[0]), canvas.height - (oz + s * (p[1] - b[2]))]; };
  } else {
    // world (x, y, z) -> screen (p . right, p . up) about the centre of the bounds, scaled
    // so that the bounds' box fits the canvas in the view first shown (zoom 1)
    canvas.height = 640;
    var centre = [0.5 * (b[0] + b[1]), 0.5 * (b[2] + b[3]), 0.5 * (b[4] + b[5])];
    var cx = 0.5 * (canvas.width - 70), cy = 0.5 * canvas.height;
    var home = { azim: scene.view.azim, elev: scene.view.elev };
    cam = { azim: home.azim, elev: home.elev, zoom: 1, fit: 1, B: null };
    var cosSin = function (deg) { // exact at multiples of 90 degrees, as View in Python
      var q = deg / 90;
      if (q === Math.round(q)) return [[1, 0], [0, 1], [-1, 0], [0, -1]][((Math.round(q) % 4) + 4) % 4];
      var r = deg * Math.PI / 180; return [Math.cos(r), Math.sin(r)];
    };
    var viewBasis = function (azim, elev) { // rows: right, up, toward the viewer
      var a = cosSin(azim), e = cosSin(elev);
      var d = [e[0] * a[0], e[0] * a[1], e[1]], r = [-a[1], a[0], 0];
      var u = [d[1] * r[2] - d[2] * r[1], d[2] * r[0] - d[0] * r[2], d[0] * r[1] - d[1] * r[0]];
      return [r, u, d];
    };
    var setBasis = function () { cam.B = viewBasis(cam.azim, cam.elev); };
    var refit = function () { // the scale at which the bounds' 8 corners fit the canvas
      setBasis();
      var lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
      for (var k = 0; k < 8; k++) {
        var c = [b[k & 1 ? 1 : 0], b[k & 2 ? 3 : 2], b[k & 4 ? 5 : 4]];
        for (var i = 0; i < 2; i++) {
          var v = cam.B[i][0] * (c[0] - centre[0]) + cam.B[i][1] * (c[1] - centre[1]) + cam.B[i][2] * (c[2] - centre[2]);
          lo[i] = Math.min(lo[i], v); hi[i] = Math.max(hi[i], v);
        }
      }
      cam.fit = Math.min((2 * cx - 2 * pad) / (hi[0] - lo[0]), (canvas.height - 2 * pad) / (hi[1] - lo[1]));
    };
    refit();
    proj = function (p) {
      var B = cam.B, s3 = cam.fit * cam.zoom;
      var d0 = p[0] - centre[0], d1 = p[1] - centre[1], d2 = p[2] - centre[2];
      return [cx + s3 * (B[0][0] * d0 + B[0][1] * d1 + B[0][2] * d2),
              cy - s3 * (B[1][0] * d0 + B[1][1] * d1 + B[1][2] * d2)];
    };
  }
  function add(p, v) { return p.map(function (x, k) { return x + v[k]; }); }

  function hexToRgb(h) {
    return [parseInt(h.substr(1, 2), 16), parseInt(h.substr(3, 2), 16), parseInt(h.substr(5, 2), 16)];
  }
  var stops = C.tension.map(hexToRgb);
  function tensionColor(T) {
    var u = Math.max(0, Math.min(1, T / scene.tension_max)) * (stops.length - 1);
    var i = Math.min(stops.length - 2, Math.floor(u)), f = u - i, a = stops[i], c = stops[i + 1];
    return "rgb(" + [0, 1, 2].map(function (k) { return Math.round(a[k] + f * (c[k] - a[k])); }).join(",") + ")";
  }
  function line(p, q, color, width, dash, cap) {
    var a = proj(p), c = proj(q);
    ctx.beginPath();
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.lineCap = cap || "butt";
    ctx.setLineDash(dash || []);
    ctx.moveTo(a[0], a[1]); ctx.lineTo(c[0], c[1]); ctx.stroke();
    ctx.setLineDash([]);
  }
  function path(pts, upto, color, width, dash) {
    if (!pts || pts.length < 2) return;
    ctx.beginPath(); ctx.strokeStyle = color; ctx.lineWidth = width; ctx.setLineDash(dash || []);
    var a = proj(pts[0]); ctx.moveTo(a[0], a[1]);
    for (var i = 1; i <= upto && i < pts.length; i++) { a = proj(pts[i]); ctx.lineTo(a[0], a[1]); }
    ctx.stroke(); ctx.setLineDash([]);
  }
  function polygon(pts, fill, stroke, width) { // a closed polygon of world points
    ctx.beginPath();
    pts.forEach(function (p, i) { var a = proj(p); if (i) ctx.lineTo(a[0], a[1]); else ctx.moveTo(a[0], a[1]); });
    ctx.closePath();
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = width; ctx.lineJoin = "round"; ctx.stroke(); ctx.lineJoin = "miter"; }
  }
  function com(p) { // centre-of-mass symbol: quartered disc
    var r = 7, c = proj(p);
    for (var k = 0; k < 4; k++) {
      ctx.beginPath(); ctx.moveTo(c[0], c[1]);
      ctx.arc(c[0], c[1], r, k * Math.PI / 2, (k + 1) * Math.PI / 2);
      ctx.closePath(); ctx.fillStyle = k % 2 ? "#fff" : "#000"; ctx.fill();
    }
    ctx.beginPath(); ctx.arc(c[0], c[1], r, 0, 2 * Math.PI);
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.stroke();
  }
  function arrow(p, v, color, label) {
    var a = proj(p), e = proj(add(p, v)), x0 = a[0], z0 = a[1], x1 = e[0], z1 = e[1];
    var L = Math.hypot(x1 - x0, z1 - z0);
    ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = 2.5;
    if (L > 1) {
      ctx.beginPath(); ctx.moveTo(x0, z0); ctx.lineTo(x1, z1); ctx.stroke();
      var ux = (x1 - x0) / L, uz = (z1 - z0) / L, h = Math.min(10, 0.6 * L + 4);
      ctx.beginPath(); ctx.moveTo(x1, z1);
      ctx.lineTo(x1 - h * ux - 0.5 * h * uz, z1 - h * uz + 0.5 * h * ux);
      ctx.lineTo(x1 - h * ux + 0.5 * h * uz, z1 - h * uz - 0.5 * h * ux);
      ctx.closePath(); ctx.fill();
    }
    ctx.font = "12px sans-serif"; ctx.fillText(label, x1 + 6, z1 - 4);
  }
  //@@joints
  // the joints (scene.joints; their style C.joints): the parent's link to a branch's joint
  // as a body's bar, a circle at each joint (filled when a torque drives it, a grey sphere
  // for a ball joint, a dot for a loop's coincidence), a spiral for a spring, a ring for a
  // damper; sizes in marker radii (C.joints.radius points = 1.5 canvas pixels each)
  var joints = scene.joints || [], JS = C.joints;
  function drawJointLinks(j) {
    if (!joints.length) return;
    joints.forEach(function (jt) {
      if (!jt.parent) return;
      var w = 1.5 * JS.link.width;
      line(P(jt.parent, j), P(jt.point, j), "#000", w + 3, null, "round");
      line(P(jt.parent, j), P(jt.point, j), JS.link.color, w, null, "round");
    });
  }
  function drawJoints(j) {
    if (!joints.length) return;
    var r = 1.5 * JS.radius, sp = JS.spring;
    joints.forEach(function (jt) {
      var c = proj(P(jt.point, j)), st = JS[jt.role];
      ctx.lineWidth = 1.8;
      if (jt.spring === "spring") {
        ctx.beginPath(); ctx.strokeStyle = sp.color;
        for (var k = 0; k < 48; k++) {
          var f = k / 47, rr = r * (sp.radii[0] + (sp.radii[1] - sp.radii[0]) * f);
          var a = 2 * Math.PI * sp.turns * f, x = c[0] + rr * Math.cos(a), y = c[1] - rr * Math.sin(a);
          if (k) ctx.lineTo(x, y); else ctx.moveTo(x, y);
        }
        ctx.stroke();
      } else if (jt.spring === "damper") {
        ctx.beginPath(); ctx.strokeStyle = JS.damper.color; ctx.arc(c[0], c[1], 1.7 * r, 0, 2 * Math.PI); ctx.stroke();
      }
      ctx.beginPath(); ctx.arc(c[0], c[1], r, 0, 2 * Math.PI);
      ctx.fillStyle = jt.torque ? JS.torque.fill : st.fill; ctx.fill();
      ctx.strokeStyle = st.edge; ctx.stroke();
      if (jt.role === "coincidence") {
        ctx.beginPath(); ctx.arc(c[0], c[1], 0.4 * r, 0, 2 * Math.PI); ctx.fillStyle = st.edge; ctx.fill();
      }
    });
  }
  //@@end
  // the workspace's feasible poses (servoctc workspace's workspace.html): points coloured
  // by margin, drawn far to near (a spatial view), and the margin's colour bar
  var ws = scene.workspace || null, wsStops = ws ? ws.stops.map(hexToRgb) : null;
  function marginColor(m) {
    var u = Math.max(0, Math.min(1, ws.margin_max > 0 ? m / ws.margin_max : 1)) * (wsStops.length - 1);
    var i = Math.min(wsStops.length - 2, Math.floor(u)), f = u - i, a = wsStops[i], c = wsStops[i + 1];
    return "rgb(" + [0, 1, 2].map(function (k) { return Math.round(a[k] + f * (c[k] - a[k])); }).join(",") + ")";
  }
  function drawWorkspace() {
    var pts = ws.points, order = pts.map(function (_, i) { return i; });
    if (is3d) {
      var D3 = cam.B[2];
      var depth = pts.map(function (p) { return D3[0] * p[0] + D3[1] * p[1] + D3[2] * p[2]; });
      order.sort(function (a, c) { return depth[a] - depth[c]; });
    }
    var r = pts.length > 5000 ? 1.5 : 2.5;
    order.forEach(function (i) {
      var c = proj(pts[i]);
      ctx.fillStyle = marginColor(ws.margin[i]); ctx.fillRect(c[0] - r, c[1] - r, 2 * r, 2 * r);
    });
    var bx = 12, by = 40, bw = 160;
    for (var k = 0; k < bw; k++) { ctx.fillStyle = marginColor(ws.margin_max * k / (bw - 1)); ctx.fillRect(bx + k, by, 1, 10); }
    ctx.strokeStyle = "#333"; ctx.lineWidth = 1; ctx.strokeRect(bx, by, bw, 10);
    ctx.fillStyle = "#000"; ctx.font = "11px sans-serif";
    ctx.fillText("0 N", bx, by + 22); ctx.textAlign = "right";
    ctx.fillText(ws.margin_max.toFixed(2) + " N", bx + bw, by + 22); ctx.textAlign = "left";
    ctx.fillText("margin of the " + ws.count + " feasible poses", bx, by + 36);
  }
  function P(name, j) { return scene.points[name][j]; }
  function D(name, j) { return scene.desired[name][j]; }

  function triad() { // the world axes as seen, lower left
    var o = [44, canvas.height - 44];
    ctx.strokeStyle = "#404040"; ctx.fillStyle = "#404040"; ctx.lineWidth = 1.5;
    ctx.font = "12px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
    for (var k = 0; k < 3; k++) {
      var dx = 28 * cam.B[0][k], dy = -28 * cam.B[1][k];
      ctx.beginPath(); ctx.moveTo(o[0], o[1]); ctx.lineTo(o[0] + dx, o[1] + dy); ctx.stroke();
      ctx.fillText("xyz"[k], o[0] + 1.35 * dx, o[1] + 1.35 * dy);
    }
    ctx.textAlign = "left"; ctx.textBaseline = "alphabetic";
  }

  function draw(j) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    if (is3d) {
      if (scene.ceiling_outline) polygon(scene.ceiling_outline, "rgba(128,128,128,0.12)", "#595959", 1.5);
    } else if (scene.ceiling_z !== null) { // ceiling with hatching above
      var zc = proj([0, scene.ceiling_z])[1];
      ctx.strokeStyle = "#999"; ctx.lineWidth = 1;
      for (var xh = -20; xh < canvas.width + 20; xh += 12) {
        ctx.beginPath(); ctx.moveTo(xh, zc); ctx.lineTo(xh + 12, zc - 12); ctx.stroke();
      }
      ctx.strokeStyle = "#333"; ctx.lineWidth = 3;
      ctx.beginPath(); ctx.moveTo(0, zc); ctx.lineTo(canvas.width, zc); ctx.stroke();
    }
    if (ws) drawWorkspace();
    if (scene.trace_desired) path(scene.trace_desired, scene.trace_desired.length, "#595959", 1.2, [6, 4]);
    // ghost: desired configuration
    scene.cables.forEach(function (c) { line(D(c.a, j), D(c.b, j), "rgba(154,154,154,0.55)", 1.5); });
    links.forEach(function (k) { line(D(k.a, j), D(k.b, j), "rgba(154,154,154,0.55)", 1.5); });
    scene.bodies.forEach(function (bd) {
      if (bd.outline) polygon(bd.outline.map(function (r) { return D(r, j); }), null, "rgba(154,154,154,0.45)", 4);
      else line(D(bd.first, j), D(bd.second, j), "rgba(154,154,154,0.45)", 8, null, "round");
    });
    scene.masses.forEach(function (m) {
      var p = proj(D(m.point, j)); ctx.beginPath(); ctx.arc(p[0], p[1], 6, 0, 2 * Math.PI);
      ctx.fillStyle = "rgba(154,154,154,0.45)"; ctx.fill();
    });
    if (scene.trace_point) path(scene.points[scene.trace_point], j, C.trace, 2);
    // a spatial body: its translucent plate, under the cables (as in the animation)
    scene.bodies.forEach(function (bd) {
      if (bd.outline) polygon(bd.outline.map(function (r) { return P(r, j); }), "rgba(217,224,237,0.55)", "#000", 1.5);
    });
    // ropes, springs and rods in their role's style (C.links: colour, width, dash in widths)
    links.forEach(function (k) {
      var st = C.links[k.role] || { color: "#404040", width: 1.5, dash: null };
      var w = 1.25 * st.width, dash = st.dash ? st.dash.map(function (x) { return x * w; }) : null;
      line(P(k.a, j), P(k.b, j), st.color, w, dash);
    });
    // cables by tension
    scene.cables.forEach(function (c) {
      var T = scene.inputs[c.name][j];
      if (T < 0) line(P(c.a, j), P(c.b, j), C.push, 2.5, [8, 5]);
      else line(P(c.a, j), P(c.b, j), tensionColor(T), 2.5);
    });
    //@@joints
    drawJointLinks(j);
    //@@end
    scene.bodies.forEach(function (bd) {
      if (!bd.outline) {
        line(P(bd.first, j), P(bd.second, j), "#000", 12, null, "round");
        line(P(bd.first, j), P(bd.second, j), C.body, 9, null, "round");
      }
      if (scene.points[bd.com]) com(P(bd.com, j));
    });
    scene.masses.forEach(function (m) {
      var p = proj(P(m.point, j));
      ctx.fillStyle = "#4d4d4d"; ctx.strokeStyle = "#000"; ctx.lineWidth = 1;
      if (m.on_rail) { // a trolley under the rail; a spatial carriage: centred on its point
        var w = 44, h = 26, top = is3d ? p[1] - h / 2 : p[1];
        ctx.fillRect(p[0] - w / 2, top, w, h); ctx.strokeRect(p[0] - w / 2, top, w, h);
      } else {
        var r = 4 + 2 * Math.cbrt(m.mass);
        ctx.beginPath(); ctx.arc(p[0], p[1], r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      }
    });
    //@@joints
    drawJoints(j);
    //@@end
    scene.arrows.forEach(function (a) {
      var v = a.vector[j], f = scene.inputs[a.name][j];
      arrow(P(a.point, j), v.map(function (x) { return x * a.scale; }), C.arrows[a.role] || "#000",
            a.name + " = " + f.toFixed(1) + " N");
    });
    if (is3d) {
      triad();
      ctx.fillStyle = "#404040"; ctx.font = "12px sans-serif";
      ctx.fillText(viewText(), 84, canvas.height - 14);
    }
    ctx.fillStyle = "#000"; ctx.font = "16px monospace";
    ctx.fillText("t = " + t[j].toFixed(2) + " s", 12, 24);
    // tension colour bar
    var bx = canvas.width - 34, by = 60, bh = canvas.height - 160;
    for (var k = 0; k < bh; k++) { ctx.fillStyle = tensionColor(scene.tension_max * (1 - k / bh)); ctx.fillRect(bx, by + k, 14, 1); }
    ctx.strokeStyle = "#333"; ctx.lineWidth = 1; ctx.strokeRect(bx, by, 14, bh);
    ctx.fillStyle = "#000"; ctx.font = "11px sans-serif"; ctx.textAlign = "right";
    ctx.fillText((scene.tension_clipped ? "\u2265 " : "") + scene.tension_max.toFixed(0) + " N", bx + 14, by - 6); ctx.fillText("0 N", bx + 14, by + bh + 14);
    ctx.fillText("tension", bx + 14, by + bh + 28); ctx.textAlign = "left";
  }

  function viewText() {
    var name = "";
    Object.keys(scene.views).forEach(function (k) {
      if (scene.views[k][0] === cam.azim && scene.views[k][1] === cam.elev) name = k + " view, ";
    });
    return name + "azim " + Math.round(cam.azim) + "\u00b0, elev " + Math.round(cam.elev) +
      "\u00b0, zoom " + cam.zoom.toFixed(2) + "x";
  }
  function orbitControls(api) {
    // drag: orbit (0.4 degree per pixel: right turns the scene's front to the right, down
    // looks more from above); wheel: zoom; double-click: the first view; buttons: named views
    var viewEl = document.getElementById("view"), box = document.getElementById("views");
    var drag = null;
    function changed() { setBasis(); viewEl.textContent = viewText(); draw(frame); }
    function setView(azim, elev, zoom) {
      cam.azim = azim; cam.elev = Math.max(-90, Math.min(90, elev));
      if (zoom !== undefined) { cam.zoom = zoom; refit(); }
      changed();
    }
    canvas.classList.add("orbit");
    canvas.addEventListener("pointerdown", function (e) {
      drag = { x: e.clientX, y: e.clientY, azim: cam.azim, elev: cam.elev };
      canvas.setPointerCapture(e.pointerId); canvas.classList.add("dragging");
    });
    canvas.addEventListener("pointermove", function (e) {
      if (!drag) return;
      var k = 0.4 * canvas.width / canvas.getBoundingClientRect().width;
      var azim = drag.azim - k * (e.clientX - drag.x);
      setView(((azim % 360) + 540) % 360 - 180, drag.elev + k * (e.clientY - drag.y));
    });
    function end() { drag = null; canvas.classList.remove("dragging"); }
    canvas.addEventListener("pointerup", end);
    canvas.addEventListener("pointercancel", end);
    canvas.addEventListener("wheel", function (e) {
      e.preventDefault();
      cam.zoom = Math.max(0.2, Math.min(20, cam.zoom * Math.exp(-0.0015 * e.deltaY)));
      changed();
    }, { passive: false });
    canvas.addEventListener("dblclick", function () { setView(home.azim, home.elev, 1); });
    // the keyboard, once the drawing has the focus: arrows orbit by 5 degrees, + and - zoom,
    // 0 resets
    canvas.tabIndex = 0;
    canvas.addEventListener("keydown", function (e) {
      var step = { ArrowLeft: [5, 0], ArrowRight: [-5, 0], ArrowUp: [0, -5], ArrowDown: [0, 5] }[e.key];
      if (step) setView(((cam.azim + step[0]) % 360 + 540) % 360 - 180, cam.elev + step[1]);
      else if (e.key === "+" || e.key === "=") { cam.zoom = Math.min(20, cam.zoom * 1.25); changed(); }
      else if (e.key === "-") { cam.zoom = Math.max(0.2, cam.zoom / 1.25); changed(); }
      else if (e.key === "0") setView(home.azim, home.elev, 1);
      else return;
      e.preventDefault();
    });
    Object.keys(scene.views).forEach(function (name) {
      var btn = document.createElement("button");
      btn.type = "button"; btn.textContent = name; btn.dataset.view = name;
      btn.addEventListener("click", function () { setView(scene.views[name][0], scene.views[name][1], 1); });
      box.insertBefore(btn, viewEl);
    });
    viewEl.textContent = viewText();
    api.setView = setView;
    Object.defineProperty(api, "view", { get: function () { return { azim: cam.azim, elev: cam.elev, zoom: cam.zoom }; } });
    api.basis = function () { return cam.B.map(function (r) { return r.slice(); }); };
    api.project = function (p) { return proj(p); };
  }

  function nearest(time) { // index of the recorded time nearest to `time`
    var lo = 0, hi = n - 1;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (t[mid] <= time) lo = mid; else hi = mid; }
    return (time - t[lo] <= t[hi] - time) ? lo : hi;
  }
  function show(j) {
    frame = j; slider.value = String(j);
    timeEl.textContent = "t = " + t[j].toFixed(2) + " s";
    draw(j);
  }
  function tick(now) {
    if (!playing) return;
    if (last !== null) simTime += (now - last) / 1000 * parseFloat(speedSel.value);
    last = now;
    if (simTime >= t[n - 1]) { simTime = t[n - 1]; show(n - 1); setPlaying(false); return; }
    show(nearest(simTime));
    window.requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    playing = on; playBtn.textContent = on ? "Pause" : "Play"; last = null;
    if (on) {
      if (frame >= n - 1) { simTime = t[0]; show(0); }
      window.requestAnimationFrame(tick);
    }
  }
  playBtn.addEventListener("click", function () { setPlaying(!playing); });
  slider.addEventListener("input", function () { var j = parseInt(slider.value, 10); simTime = t[j]; show(j); });

  // legend (HTML, below the canvas); names go in as text, never as markup
  var items = [["rgba(154,154,154,0.8)", "solid", "desired configuration (q^d)"],
               [C.push, "dashed", "cable pushing (T < 0)"],
               [C.tension[6], "solid", "cable, colour = tension (bar on the right)"]];
  if (scene.trace_point) {
    items.push([C.trace, "solid", scene.trace_point + " realised"]);
    items.push(["#595959", "dashed", scene.trace_point + " desired"]);
  }
  scene.arrows.forEach(function (a) {
    items.push([C.arrows[a.role] || "#000", "solid", a.name + " (longest arrow = " + a.max_N.toPrecision(3) + " N)"]);
  });
  //@@joints
  if (joints.some(function (jt) { return jt.torque; })) items.push([JS.torque.fill, "solid", "joint driven by a torque (filled circle)"]);
  if (joints.some(function (jt) { return jt.spring === "spring"; })) items.push([JS.spring.color, "solid", "joint spring (spiral)"]);
  if (joints.some(function (jt) { return jt.spring === "damper"; })) items.push([JS.damper.color, "solid", "joint damper (ring)"]);
  //@@end
  if (ws) items.push([marginColor(0.5 * ws.margin_max), "solid", "feasible pose at " + ws.point + ", colour = margin (bar top left)"]);
  var legend = document.getElementById("legend");
  items.forEach(function (it) {
    var item = document.createElement("span"), sw = document.createElement("span");
    sw.className = "sw"; sw.style.borderTopColor = it[0]; sw.style.borderTopStyle = it[1];
    item.appendChild(sw); item.appendChild(document.createTextNode(it[2])); legend.appendChild(item);
  });
  var api = { frames: n, dim: is3d ? 3 : 2, show: show, get frame() { return frame; }, get playing() { return playing; } };
  //@@joints
  api.joints = joints.map(function (jt) { return { name: jt.name, point: jt.point, role: jt.role, torque: jt.torque, spring: jt.spring }; });
  api.jointPixels = function () { return joints.map(function (jt) { return proj(P(jt.point, frame)); }); };
  //@@end
  if (ws) api.workspace = { count: ws.points.length, margin_max: ws.margin_max, points: ws.points, margins: ws.margin, color: marginColor };
  if (is3d) orbitControls(api);
  window.servoctcPlayer = api;
  show(0);
})();
