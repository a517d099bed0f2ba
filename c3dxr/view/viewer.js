// c3dxr's 3D viewer: decodes the trial written by c3dxr.view.viewer and plays it with plotly.js.
// The markers arrive as 16-bit grid codes, as second differences along the frames, split into a low-byte
// and a high-byte plane and deflated; the ground reactions as deflated float32 (frame, plate,
// 6: centre of pressure, force).  One frame is drawn at a time (Plotly.restyle), so playback
// skips frames when drawing is slower than the recording, and keeps the recording's clock.
"use strict";
(function () {
  const MISSING = -32768;
  const api = { ready: false, firstFrameMs: null, renders: 0, restyleMs: 0, frame: 0, error: null };
  window.c3dxrViewer = api;

  function fail(error) {
    api.error = String(error && error.stack ? error.stack : error);
    console.error("c3dxr viewer: " + api.error);
    const box = document.createElement("div");
    box.id = "c3dxr-error";
    box.textContent = "The viewer could not start: " + error;
    document.body.appendChild(box);
  }

  async function inflate(base64) {
    const text = atob(base64);
    const bytes = new Uint8Array(text.length);
    for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  }

  async function decodePoints(data) {
    const columns = data.labels.length * 3;
    const total = data.frames.length * columns;
    const planes = await inflate(data.points);
    if (planes.length !== 2 * total) throw new Error("point data of " + planes.length + " bytes; expected " + 2 * total);
    const codes = new Int16Array(total); // stores wrap modulo 2**16, as the encoder's differences do
    const last = new Uint16Array(columns), before = new Uint16Array(columns);
    for (let i = 0, f = 0; f < data.frames.length; f++) {
      for (let c = 0; c < columns; c++, i++) {
        const q = ((planes[i] | (planes[total + i] << 8)) + 2 * last[c] - before[c]) & 0xffff;
        before[c] = last[c];
        last[c] = q;
        codes[i] = q;
      }
    }
    return codes;
  }

  async function start() {
    const data = JSON.parse(document.getElementById("c3dxr-data").textContent);
    const nFrames = data.frames.length, nPoints = data.labels.length, nPlates = data.plates.length;
    const codes = await decodePoints(data);
    const reactions = nPlates ? new Float32Array((await inflate(data.reactions)).buffer) : new Float32Array(0);
    const low = data.low, step = data.step, scale = data.force_scale;
    const time = (f) => data.time0 + f / data.rate;

    function markers(f) {
      const xyz = [new Array(nPoints), new Array(nPoints), new Array(nPoints)];
      for (let p = 0; p < nPoints; p++) {
        const base = (f * nPoints + p) * 3;
        for (let a = 0; a < 3; a++) {
          const q = codes[base + a];
          xyz[a][p] = codes[base] === MISSING ? null : low[a] + step[a] * (q + 32767);
        }
      }
      return xyz;
    }
    function links(m) {
      const xyz = [[], [], []];
      for (const [i, j] of data.links) for (let a = 0; a < 3; a++) xyz[a].push(m[a][i], m[a][j], null);
      return xyz;
    }
    function forces(f) {
      const xyz = [[], [], []];
      for (let p = 0; p < nPlates; p++) {
        const r = (f * nPlates + p) * 6;
        for (let a = 0; a < 3; a++) {
          const cop = reactions[r + a], force = reactions[r + 3 + a];
          const loaded = !Number.isNaN(reactions[r]) && !Number.isNaN(reactions[r + 3]);
          xyz[a].push(loaded ? cop : null, loaded ? cop + scale * force : null, null);
        }
      }
      return xyz;
    }
    api.coordinates = markers;
    const outline = [[], [], []];
    for (const plate of data.plates) {
      for (const k of [0, 1, 2, 3, 0]) for (let a = 0; a < 3; a++) outline[a].push(plate.corners[k][a]);
      for (let a = 0; a < 3; a++) outline[a].push(null);
    }

    // fixed axis ranges: the markers' extent, the plates and every force vector's tip
    const lo = data.low.slice(), hi = data.high.slice();
    const widen = (a, v) => { if (v !== null && Number.isFinite(v)) { lo[a] = Math.min(lo[a], v); hi[a] = Math.max(hi[a], v); } };
    outline.forEach((values, a) => values.forEach((v) => widen(a, v)));
    for (let f = 0; f < nFrames; f++) forces(f).forEach((values, a) => values.forEach((v) => widen(a, v)));
    const spans = lo.map((l, a) => Math.max(hi[a] - l, 1e-6));
    const largest = Math.max(...spans);
    const axisNames = ["x", "y", "z"];
    const axis = (a) => ({
      range: [lo[a] - 0.05 * largest, hi[a] + 0.05 * largest],
      title: { text: axisNames[a] + (data.units ? " (" + data.units + ")" : "") },
      autorange: false,
    });
    const up = { x: 0, y: 0, z: 0 }, eye = {};
    up[data.up] = 1;
    // from the side and a little above: the first horizontal axis across the view, the second towards it
    const [across, towards] = axisNames.filter((n) => n !== data.up);
    eye[data.up] = 0.5; eye[across] = 0.5; eye[towards] = -1.3;

    const m0 = markers(0), l0 = links(m0), f0 = forces(0);
    const traces = [
      { type: "scatter3d", mode: "markers", name: "markers", x: m0[0], y: m0[1], z: m0[2], text: data.labels,
        textposition: "top center", marker: { size: 4, color: "#1f77b4" },
        hovertemplate: "%{text}<br>%{x:.1f}, %{y:.1f}, %{z:.1f}<extra></extra>" },
      { type: "scatter3d", mode: "lines", name: "links", x: l0[0], y: l0[1], z: l0[2], hoverinfo: "skip",
        line: { color: "#8c8c8c", width: 3 } },
      { type: "scatter3d", mode: "lines", name: "plates", x: outline[0], y: outline[1], z: outline[2], hoverinfo: "skip",
        line: { color: "#555599", width: 4 } },
      { type: "scatter3d", mode: "lines", name: "ground reaction", x: f0[0], y: f0[1], z: f0[2], hoverinfo: "skip",
        line: { color: "#d62728", width: 8 } },
    ];
    const aspect = {};
    axisNames.forEach((n, a) => { aspect[n] = (spans[a] + 0.1 * largest) / (1.1 * largest); });
    const layout = {
      margin: { l: 0, r: 0, t: 0, b: 0 }, showlegend: false, uirevision: "c3dxr",
      scene: { xaxis: axis(0), yaxis: axis(1), zaxis: axis(2), aspectmode: "manual", aspectratio: aspect,
               camera: { up: up, eye: eye } },
    };
    const scene = document.getElementById("c3dxr-scene");
    await Plotly.newPlot(scene, traces, layout, { responsive: true, displaylogo: false });
    api.ready = true;
    api.firstFrameMs = performance.now();

    const slider = document.getElementById("c3dxr-slider");
    const clock = document.getElementById("c3dxr-clock");
    const eventBox = document.getElementById("c3dxr-event");
    const playButton = document.getElementById("c3dxr-play");
    const speed = document.getElementById("c3dxr-speed");
    const ticks = document.getElementById("c3dxr-event-ticks");
    slider.max = String(Math.max(nFrames - 1, 0));
    for (const e of data.events) {
      const option = document.createElement("option");
      option.value = String(Math.round((e.time - data.time0) * data.rate));
      option.label = (e.context + " " + e.label).trim();
      ticks.appendChild(option);
    }

    function showClock(f) {
      const t = time(f);
      clock.textContent = "frame " + data.frames[f] + " · " + t.toFixed(3) + " s";
      let last = null;
      for (const e of data.events) if (e.time <= t + 0.5 / data.rate) last = e;
      eventBox.textContent = last ? "event: " + (last.context + " " + last.label).trim() + " at " + last.time.toFixed(3) + " s" : "";
      eventBox.className = last && t - last.time < 2 / data.rate ? "now" : "";
    }

    let shown = 0, wanted = 0, busy = false;
    async function draw() {
      if (busy) return;
      busy = true;
      try {
        while (shown !== wanted) {
          const f = wanted;
          const m = markers(f), l = links(m), r = forces(f);
          const before = performance.now();
          await Plotly.restyle(scene, { x: [m[0], l[0], r[0]], y: [m[1], l[1], r[1]], z: [m[2], l[2], r[2]] }, [0, 1, 3]);
          api.restyleMs += performance.now() - before;
          shown = f;
          api.frame = f;
          api.renders += 1;
        }
      } catch (error) {
        fail(error);
      } finally {
        busy = false;
      }
    }
    function go(f) {
      wanted = Math.min(Math.max(Math.round(f), 0), nFrames - 1);
      slider.value = String(wanted);
      showClock(wanted);
      draw();
    }
    api.setFrame = go;

    let playing = false, startedAt = 0, startFrame = 0;
    function tick(now) {
      if (!playing) return;
      const f = startFrame + Math.floor(((now - startedAt) / 1000) * data.rate * Number(speed.value));
      if (f >= nFrames - 1) { go(nFrames - 1); pause(); return; }
      if (f !== wanted) go(f);
      requestAnimationFrame(tick);
    }
    function restartClock() { startedAt = performance.now(); startFrame = wanted; }
    function play() {
      if (playing || nFrames < 2) return;
      if (wanted >= nFrames - 1) go(0);
      playing = true;
      playButton.textContent = "pause";
      restartClock();
      requestAnimationFrame(tick);
    }
    function pause() { playing = false; playButton.textContent = "play"; }
    api.play = play;
    api.pause = pause;
    api.playing = () => playing;

    playButton.addEventListener("click", () => (playing ? pause() : play()));
    slider.addEventListener("input", () => { go(Number(slider.value)); restartClock(); });
    speed.addEventListener("change", restartClock);
    document.getElementById("c3dxr-labels").addEventListener("change", (event) =>
      Plotly.restyle(scene, { mode: event.target.checked ? "markers+text" : "markers" }, [0]));
    document.addEventListener("keydown", (event) => {
      if (event.target.tagName === "SELECT") return;
      if (event.key === " ") { event.preventDefault(); playing ? pause() : play(); }
      else if (event.key === "ArrowRight" && event.target !== slider) go(wanted + 1);
      else if (event.key === "ArrowLeft" && event.target !== slider) go(wanted - 1);
    });
    showClock(0);
  }

  start().catch(fail);
})();
