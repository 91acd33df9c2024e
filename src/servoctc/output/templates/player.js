/* servoctc report: a small player of the recorded motion on a <canvas>.
   Draws the scene written by servoctc.animation.Scene.to_json(): the same
   elements as the GIF/MP4 animation. No libraries, no network. */
(function () {
  "use strict";
  var scene = JSON.parse(document.getElementById("scene-data").textContent);
  var canvas = document.getElementById("stage");
  var ctx = canvas.getContext("2d");
  var slider = document.getElementById("slider");
  var playBtn = document.getElementById("play");
  var speedSel = document.getElementById("speed");
  var timeEl = document.getElementById("time");
  var t = scene.t, n = t.length, C = scene.colors;
  var frame = 0, playing = false, simTime = t[0], last = null;
  slider.max = String(n - 1);

  // world (x, z) -> canvas pixels, equal scale on both axes; canvas shaped like the scene
  var b = scene.bounds, pad = 40;
  canvas.height = Math.round(Math.max(360, Math.min(720, (canvas.width - 120) * (b[3] - b[2]) / (b[1] - b[0]) + 2 * pad)));
  var sx = (canvas.width - 2 * pad) / (b[1] - b[0]);
  var sz = (canvas.height - 2 * pad) / (b[3] - b[2]);
  var s = Math.min(sx, sz);
  var ox = pad + 0.5 * (canvas.width - 2 * pad - s * (b[1] - b[0]));
  var oz = pad + 0.5 * (canvas.height - 2 * pad - s * (b[3] - b[2]));
  function X(x) { return ox + s * (x - b[0]); }
  function Z(z) { return canvas.height - (oz + s * (z - b[2])); }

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
    ctx.beginPath();
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.lineCap = cap || "butt";
    ctx.setLineDash(dash || []);
    ctx.moveTo(X(p[0]), Z(p[1])); ctx.lineTo(X(q[0]), Z(q[1])); ctx.stroke();
    ctx.setLineDash([]);
  }
  function path(pts, upto, color, width, dash) {
    if (!pts || pts.length < 2) return;
    ctx.beginPath(); ctx.strokeStyle = color; ctx.lineWidth = width; ctx.setLineDash(dash || []);
    ctx.moveTo(X(pts[0][0]), Z(pts[0][1]));
    for (var i = 1; i <= upto && i < pts.length; i++) ctx.lineTo(X(pts[i][0]), Z(pts[i][1]));
    ctx.stroke(); ctx.setLineDash([]);
  }
  function com(p) { // centre-of-mass symbol: quartered disc
    var r = 7;
    for (var k = 0; k < 4; k++) {
      ctx.beginPath(); ctx.moveTo(X(p[0]), Z(p[1]));
      ctx.arc(X(p[0]), Z(p[1]), r, k * Math.PI / 2, (k + 1) * Math.PI / 2);
      ctx.closePath(); ctx.fillStyle = k % 2 ? "#fff" : "#000"; ctx.fill();
    }
    ctx.beginPath(); ctx.arc(X(p[0]), Z(p[1]), r, 0, 2 * Math.PI);
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.stroke();
  }
  function arrow(p, v, color, label) {
    var x0 = X(p[0]), z0 = Z(p[1]), x1 = X(p[0] + v[0]), z1 = Z(p[1] + v[1]);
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
  function P(name, j) { return scene.points[name][j]; }
  function D(name, j) { return scene.desired[name][j]; }

  function draw(j) {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    if (scene.ceiling_z !== null) { // ceiling with hatching above
      var zc = Z(scene.ceiling_z);
      ctx.strokeStyle = "#999"; ctx.lineWidth = 1;
      for (var xh = -20; xh < canvas.width + 20; xh += 12) {
        ctx.beginPath(); ctx.moveTo(xh, zc); ctx.lineTo(xh + 12, zc - 12); ctx.stroke();
      }
      ctx.strokeStyle = "#333"; ctx.lineWidth = 3;
      ctx.beginPath(); ctx.moveTo(0, zc); ctx.lineTo(canvas.width, zc); ctx.stroke();
    }
    if (scene.trace_desired) path(scene.trace_desired, scene.trace_desired.length, "#595959", 1.2, [6, 4]);
    // ghost: desired configuration
    scene.cables.forEach(function (c) { line(D(c.a, j), D(c.b, j), "rgba(154,154,154,0.55)", 1.5); });
    scene.bodies.forEach(function (bd) { line(D(bd.first, j), D(bd.second, j), "rgba(154,154,154,0.45)", 8, null, "round"); });
    scene.masses.forEach(function (m) {
      var p = D(m.point, j); ctx.beginPath(); ctx.arc(X(p[0]), Z(p[1]), 6, 0, 2 * Math.PI);
      ctx.fillStyle = "rgba(154,154,154,0.45)"; ctx.fill();
    });
    if (scene.trace_point) path(scene.points[scene.trace_point], j, C.trace, 2);
    // cables by tension
    scene.cables.forEach(function (c) {
      var T = scene.inputs[c.name][j];
      if (T < 0) line(P(c.a, j), P(c.b, j), C.push, 2.5, [8, 5]);
      else line(P(c.a, j), P(c.b, j), tensionColor(T), 2.5);
    });
    scene.bodies.forEach(function (bd) {
      line(P(bd.first, j), P(bd.second, j), "#000", 12, null, "round");
      line(P(bd.first, j), P(bd.second, j), C.body, 9, null, "round");
      if (scene.points[bd.com]) com(P(bd.com, j));
    });
    scene.masses.forEach(function (m) {
      var p = P(m.point, j);
      ctx.fillStyle = "#4d4d4d"; ctx.strokeStyle = "#000"; ctx.lineWidth = 1;
      if (m.on_rail) {
        var w = 44, h = 26; ctx.fillRect(X(p[0]) - w / 2, Z(p[1]), w, h); ctx.strokeRect(X(p[0]) - w / 2, Z(p[1]), w, h);
      } else {
        var r = 4 + 2 * Math.cbrt(m.mass);
        ctx.beginPath(); ctx.arc(X(p[0]), Z(p[1]), r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      }
    });
    scene.arrows.forEach(function (a) {
      var v = a.vector[j], f = scene.inputs[a.name][j];
      arrow(P(a.point, j), [v[0] * a.scale, v[1] * a.scale], C.arrows[a.kind] || "#000",
            a.name + " = " + f.toFixed(1) + " N");
    });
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
    items.push([C.arrows[a.kind] || "#000", "solid", a.name + " (longest arrow = " + a.max_N.toPrecision(3) + " N)"]);
  });
  var legend = document.getElementById("legend");
  items.forEach(function (it) {
    var item = document.createElement("span"), sw = document.createElement("span");
    sw.className = "sw"; sw.style.borderTopColor = it[0]; sw.style.borderTopStyle = it[1];
    item.appendChild(sw); item.appendChild(document.createTextNode(it[2])); legend.appendChild(item);
  });
  window.servoctcPlayer = { frames: n, show: show, get frame() { return frame; }, get playing() { return playing; } };
  show(0);
})();
