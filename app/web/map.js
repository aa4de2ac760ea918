// The thematic map (report 6.4): an indicator over Europe, or a landscape's land use and changes,
// drawn by the service (its map image endpoints) for the box in view; zoom and pan ask for another box.
"use strict";
(() => {
  const { api, el, num, signed, VALUE_KINDS } = SIAT;
  const $ = id => document.getElementById(id);
  const AREA_UNITS = { "m2": 1, "m²": 1, "ha": 1e4, "km2": 1e6, "km²": 1e6 };
  const st = { mode: "indicator", doc: null, scenes: [], meta: null, extent: null, bbox: null, shown: null,
               relative: true, comparators: [] };
  let division;

  SIAT.header("map");
  SIAT.overlay("The thematic map shows one indicator at a time over Europe, or one landscape's land use and its change (report 6.4). Esc closes this layer.");

  const map = $("map"), mimg = $("map-img"), status = $("map-status");

  // --- the box in view, and the image for it -------------------------------------------------
  const size = () => [Math.max(16, map.clientWidth), Math.max(16, map.clientHeight)];
  const mpp = b => (b[2] - b[0]) / size()[0];

  function fit(b) {  // the box, widened to the map's aspect, about its centre
    const [w, h] = size();
    const m = Math.max((b[2] - b[0]) / w, (b[3] - b[1]) / h);
    const cx = (b[0] + b[2]) / 2, cy = (b[1] + b[3]) / 2;
    return [cx - w * m / 2, cy - h * m / 2, cx + w * m / 2, cy + h * m / 2];
  }

  function imageUrl() {
    const [w, h] = size();
    const dpr = Math.min(2, window.devicePixelRatio || 1);
    const pw = Math.min(2048, Math.round(w * dpr)), ph = Math.min(2048, Math.round(h * dpr));
    const q = baseQuery();
    q.set("bbox", st.bbox.map(v => v.toFixed(1)).join(","));
    q.set("width", String(pw)); q.set("height", String(ph));
    return `${basePath()}.png?${q}`;
  }

  function basePath() {
    if (st.mode === "indicator") return `/api/v1/indicator-maps/${encodeURIComponent($("indicator").value)}`;
    return `/api/v1/landscapes/${encodeURIComponent($("landscape").value)}/maps/${encodeURIComponent($("layer").value)}`;
  }

  function baseQuery() {
    const q = new URLSearchParams();
    if (st.mode === "indicator") {
      if (SIAT.tableId() !== "builtin") q.set("table", SIAT.tableId());
      q.set("scenario", $("scenario").value);
      q.set("value", $("value").value);
      const ind = indicator();
      const d = division.value();
      q.set("scheme", (ind ? ind.scheme : "PuOr") + division.classes());
      for (const [k, v] of Object.entries(d)) q.set(k, Array.isArray(v) ? v.join(",") : String(v));
    } else if ($("layer").value.endsWith("-changes")) {
      if ($("land-use").value) q.set("land_use", $("land-use").value);
      q.set("block", $("block").value);
    }
    return q;
  }

  let inflight = null, idle = null;
  function refresh() {
    if (!st.bbox) return;
    const url = imageUrl();
    if (inflight === url || mimg.dataset.src === url) return;
    inflight = url;
    status.textContent = "drawing…";
    const box = st.bbox.slice();
    const probe = new Image();
    probe.onload = () => {
      if (inflight !== url) return;
      inflight = null;
      mimg.src = url;
      mimg.dataset.src = url;
      st.shown = box;
      preview();
      status.textContent = st.mode === "indicator" ? `${$("indicator").value} · ${$("scenario").value}` : `${$("landscape").value} · ${$("layer").value}`;
    };
    probe.onerror = () => { if (inflight === url) { inflight = null; status.textContent = "could not draw the map"; } };
    probe.src = url;
  }

  function preview() {  // the image drawn for st.shown, moved and scaled to where st.bbox puts it
    if (st.shown) {
      const m = mpp(st.bbox), ms = (st.shown[2] - st.shown[0]) / size()[0];
      mimg.style.transform = `translate(${(st.shown[0] - st.bbox[0]) / m}px, ${(st.bbox[3] - st.shown[3]) / m}px) scale(${ms / m})`;
    }
    scalebar();
    placeComparators();
  }

  function moved() {
    preview();
    clearTimeout(idle);
    idle = setTimeout(refresh, 220);
  }

  function zoom(f, px, py) {
    const [w, h] = size();
    if (px === undefined) { px = w / 2; py = h / 2; }
    const m = mpp(st.bbox);
    const lo = st.mode === "indicator" ? 150 : 0.5;
    const hi = (st.extent[2] - st.extent[0]) / w * 3;
    const m2 = Math.min(hi, Math.max(lo, m * f));
    const x = st.bbox[0] + px * m, y = st.bbox[3] - py * m;
    st.bbox = [x - px * m2, y - (h - py) * m2, x + (w - px) * m2, y + py * m2];
    moved();
  }
  function pan(dx, dy) {
    const m = mpp(st.bbox);
    st.bbox = [st.bbox[0] - dx * m, st.bbox[1] + dy * m, st.bbox[2] - dx * m, st.bbox[3] + dy * m];
    moved();
  }
  function all() { st.bbox = fit(st.extent); moved(); }

  let drag = null;
  map.addEventListener("pointerdown", e => {
    if (e.target.closest(".zoom") || e.target.closest(".comparator")) return;
    drag = { x: e.clientX, y: e.clientY };
    map.setPointerCapture(e.pointerId);
    map.classList.add("dragging");
  });
  map.addEventListener("pointermove", e => {
    if (!drag) return;
    pan(e.clientX - drag.x, e.clientY - drag.y);
    drag = { x: e.clientX, y: e.clientY };
  });
  const release = () => { drag = null; map.classList.remove("dragging"); };
  map.addEventListener("pointerup", release);
  map.addEventListener("pointercancel", release);
  map.addEventListener("wheel", e => {
    e.preventDefault();
    const r = map.getBoundingClientRect();
    zoom(Math.exp(e.deltaY * 0.0015), e.clientX - r.left, e.clientY - r.top);
  }, { passive: false });
  map.addEventListener("keydown", e => {
    const [w, h] = size();
    const k = e.key;
    if (k === "ArrowLeft") pan(w * 0.15, 0); else if (k === "ArrowRight") pan(-w * 0.15, 0);
    else if (k === "ArrowUp") pan(0, h * 0.15); else if (k === "ArrowDown") pan(0, -h * 0.15);
    else if (k === "+" || k === "=") zoom(1 / 1.4); else if (k === "-") zoom(1.4); else if (k === "0") all();
    else return;
    e.preventDefault();
  });
  $("zoom-in").addEventListener("click", () => zoom(1 / 1.4));
  $("zoom-out").addEventListener("click", () => zoom(1.4));
  $("zoom-all").addEventListener("click", all);
  window.addEventListener("resize", () => { if (st.bbox) { st.bbox = fit(st.bbox); moved(); } });

  function scalebar() {
    const m = mpp(st.bbox);
    const target = 110 * m;
    const p = Math.pow(10, Math.floor(Math.log10(target)));
    const len = [5, 2, 1].map(f => f * p).find(v => v <= target) || p;
    const bar = $("scalebar");
    bar.querySelector("span").textContent = len >= 1000 ? `${num(len / 1000)} km` : `${num(len)} m`;
    bar.querySelector("i").style.width = `${len / m}px`;
  }

  // --- the spatial embodiment comparator: a square of an indicator's area, at the map's scale ----
  function placeComparators() {
    const m = mpp(st.bbox);
    for (const c of st.comparators) {
      const side = Math.max(3, Math.sqrt(c.area) / m);
      Object.assign(c.node.style, { left: `${(c.x - st.bbox[0]) / m}px`, top: `${(st.bbox[3] - c.y) / m}px`,
                                    width: `${side}px`, height: `${side}px` });
      c.node.title = `${c.label}: a square of ${num(Math.sqrt(c.area))} m a side${side <= 3 ? " (smaller than a pixel here: zoom in)" : ""}`;
    }
  }

  function addComparator(area, label, clientX, clientY) {
    const r = map.getBoundingClientRect();
    const m = mpp(st.bbox);
    const px = clientX === undefined ? r.width / 2 : clientX - r.left, py = clientY === undefined ? r.height / 2 : clientY - r.top;
    const node = el("div", { class: "comparator", tabindex: "0", role: "img", "aria-label": `Comparator: ${label}. Delete removes it.` },
      el("span", { text: label }));
    const c = { x: st.bbox[0] + px * m, y: st.bbox[3] - py * m, area, label, node };
    node.addEventListener("keydown", e => { if (e.key === "Delete" || e.key === "Backspace") { remove(c); e.preventDefault(); } });
    node.addEventListener("dblclick", () => remove(c));
    let grab = null;
    node.addEventListener("pointerdown", e => { grab = { x: e.clientX, y: e.clientY }; node.setPointerCapture(e.pointerId); e.stopPropagation(); });
    node.addEventListener("pointermove", e => {
      if (!grab) return;
      const mm = mpp(st.bbox);
      c.x += (e.clientX - grab.x) * mm; c.y -= (e.clientY - grab.y) * mm;
      grab = { x: e.clientX, y: e.clientY };
      placeComparators();
    });
    node.addEventListener("pointerup", () => { grab = null; });
    map.append(node);
    st.comparators.push(c);
    placeComparators();
    node.focus({ preventScroll: true });
  }
  function remove(c) { c.node.remove(); st.comparators = st.comparators.filter(x => x !== c); map.focus({ preventScroll: true }); }
  function clearComparators() { st.comparators.forEach(c => c.node.remove()); st.comparators = []; }

  function handle(area, label) {
    const b = el("button", { type: "button", class: "handle", "aria-label": area ? `Drag onto the map: ${label}` : "no area to compare",
                             title: area ? `Drag onto the map: ${label}` : "no area", disabled: !area });
    if (!area) return b;
    b.addEventListener("click", () => addComparator(area, label));
    b.addEventListener("pointerdown", e => {
      e.preventDefault();
      const ghost = el("div", { class: "comparator", style: { position: "fixed", width: "14px", height: "14px", left: `${e.clientX}px`, top: `${e.clientY}px` } });
      document.body.append(ghost);
      const move = ev => { ghost.style.left = `${ev.clientX}px`; ghost.style.top = `${ev.clientY}px`; };
      const up = ev => {
        window.removeEventListener("pointermove", move);
        window.removeEventListener("pointerup", up);
        ghost.remove();
        const r = map.getBoundingClientRect();
        if (ev.clientX >= r.left && ev.clientX <= r.right && ev.clientY >= r.top && ev.clientY <= r.bottom) addComparator(area, label, ev.clientX, ev.clientY);
      };
      window.addEventListener("pointermove", move);
      window.addEventListener("pointerup", up);
    });
    return b;
  }

  // --- indicator mode -----------------------------------------------------------------------
  function indicator() { return st.doc ? st.doc.indicators.find(i => i.id === $("indicator").value) : null; }

  function fillIndicators(wanted) {
    const sel = $("indicator");
    sel.replaceChildren(...st.doc.dimensions.map(dim => {
      const inds = st.doc.indicators.filter(i => i.dimension === dim);
      return inds.length ? el("optgroup", { label: dim }, inds.map(i => el("option", { value: i.id, text: `${i.id} ${i.name}` }))) : null;
    }).filter(Boolean));
    if (wanted && st.doc.indicators.some(i => i.id === wanted)) sel.value = wanted;
    fillScenarios(SIAT.params().get("scenario"));
  }
  function fillScenarios(wanted) {
    const id = $("indicator").value;
    const scen = [...new Set(st.doc.values.filter(v => v.indicator === id).map(v => v.scenario))].sort();
    const sel = $("scenario");
    const keep = wanted || sel.value;
    sel.replaceChildren(...scen.map(s => el("option", { value: s, text: s })));
    if (scen.includes(keep)) sel.value = keep;
  }

  let gen = 0;
  async function showIndicator() {
    const mine = ++gen;
    const q = baseQuery();
    try {
      const meta = await api(`${basePath()}.json?${q}`);
      if (mine !== gen) return;
      st.meta = meta;
      $("error").hidden = true;
      $("map-title").textContent = `${meta.indicator.id} ${meta.indicator.name}, ${meta.scenario}`;
      $("legend").replaceChildren(meta.legend
        ? el("img", { src: meta.legend, width: 260, alt: `Legend: ${meta.classification.classes.map(c => c.label).join("; ")}` })
        : el("p", { class: "muted small", text: "No values for this scenario." }));
      dataIndicator();
      syncUrl();
      refresh();
    } catch (err) { if (mine === gen) SIAT.showError($("error"), err, "This map cannot be drawn"); }
  }

  function dataIndicator() {
    const meta = st.meta, ind = indicator();
    const factor = AREA_UNITS[(ind.unit || "").trim()] || null;
    $("data-title").textContent = `${meta.indicator.id}: ${meta.indicator.name}`;
    const rows = meta.regions.map(r => {
      const shown = st.relative ? (r.relative === null ? "new" : `${signed(r.relative, 3)} %`) : `${num(r.policy)} ${ind.unit}`;
      const area = factor ? (st.relative ? Math.abs(r.change) : Math.abs(r.policy)) * factor : 0;
      const label = st.relative ? `${r.region}: change ${signed(r.change)} ${ind.unit}` : `${r.region}: ${num(r.policy)} ${ind.unit}`;
      const value = el("button", { type: "button", class: "value", title: "absolute or relative numbers", text: shown });
      value.addEventListener("click", () => { st.relative = !st.relative; dataIndicator(); });
      const tr = el("tr", { "data-region": r.region },
        el("td", {}, el("span", { class: "swatch", style: { background: r.colour || "transparent" } }), " ", r.region),
        el("td", { text: `${r.name || ""}${r.located ? "" : " (not on the map: no location)"}` }),
        el("td", {}, value), el("td", { text: `${num(r.baseline)} \u2192 ${num(r.policy)} ${ind.unit}` }),
        el("td", {}, factor ? handle(area, label) : null));
      tr.addEventListener("mouseenter", () => SIAT.inspect($("inspector"), ind, r, r, r.colour));
      return tr;
    });
    $("data").replaceChildren(el("table", {},
      el("thead", {}, el("tr", {}, el("th", { text: "Region" }), el("th", { text: "Name" }),
        el("th", { text: st.relative ? "relative change" : "policy value" }), el("th", { text: "baseline \u2192 policy" }),
        el("th", { text: factor ? "area" : "" }))),
      el("tbody", {}, rows)),
      factor ? null : el("p", { class: "small muted", text: `The spatial comparator needs an indicator in m², ha or km² (this one is in ${ind.unit || "no unit"}).` }));
    SIAT.inspect($("inspector"), null);
  }

  // --- landscape mode -----------------------------------------------------------------------
  function fillLandscapes(wanted) {
    const sel = $("landscape");
    sel.replaceChildren(...st.scenes.map(s => el("option", { value: s.id, text: `${s.region} ${s.name}${s.preset ? "" : " " + s.id.slice(0, 8)}` })));
    if (wanted && st.scenes.some(s => s.id === wanted)) sel.value = wanted;
    fillLayers(SIAT.params().get("layer"));
  }
  function fillLayers(wanted) {
    const s = st.scenes.find(x => x.id === $("landscape").value);
    const policies = s.scenarios.filter(x => x !== "baseline");
    const layers = [...s.scenarios.map(x => [x, `land use: ${x}`]), ...policies.map(p => [`${p}-changes`, `change: baseline \u2192 ${p}`])];
    const sel = $("layer");
    const keep = wanted || sel.value;
    sel.replaceChildren(...layers.map(([v, t]) => el("option", { value: v, text: t })));
    if (layers.some(([v]) => v === keep)) sel.value = keep;
    else if (policies.length) sel.value = `${policies[0]}-changes`;
  }

  async function showLandscape(reset) {
    const mine = ++gen;
    const layer = $("layer").value, changes = layer.endsWith("-changes");
    $("land-use").hidden = $("block").hidden = !changes;
    const s = st.scenes.find(x => x.id === $("landscape").value);
    const policy = changes ? layer.slice(0, -8) : s.scenarios.find(x => x !== "baseline");
    try {
      const q = baseQuery();
      const meta = await api(`${basePath()}.json?${q}`);
      const summary = changes ? meta : (policy ? await api(`/api/v1/landscapes/${encodeURIComponent(s.id)}/maps/${encodeURIComponent(policy)}-changes.json`) : null);
      if (mine !== gen) return;
      st.meta = meta;
      $("error").hidden = true;
      if (reset || !st.extent || st.extent.join() !== meta.extent.join()) { st.extent = meta.extent; st.bbox = fit(meta.extent); clearComparators(); }
      $("map-title").textContent = `${s.region} ${s.name}: ${changes ? `${meta.land_use_label}, change to ${policy}` : `land use, ${layer}`}`;
      if (changes) {
        $("land-use").value = $("land-use").value || "";
        $("legend").replaceChildren(el("img", { src: meta.legend, width: 260, alt: `Legend: ${meta.classification.classes.map(c => c.label).join("; ")}` }),
          el("p", { class: "small muted", text: `Net change of ${meta.land_use_label.toLowerCase()} per block of ${meta.block * meta.cellsize} m, in % of the block: green gained, brown lost.` }));
      } else {
        $("legend").replaceChildren(el("ul", { class: "legend-list" }, meta.land_uses.map(l => el("li", {}, el("span", { class: "swatch", style: { background: l.rgb } }), " ", l.label))));
      }
      dataLandscape(summary, policy);
      syncUrl();
      moved(); refresh();
    } catch (err) { if (mine === gen) SIAT.showError($("error"), err, "This map cannot be drawn"); }
  }

  function dataLandscape(summary, policy) {
    $("data-title").textContent = summary ? `Land use, baseline \u2192 ${policy} (hectares)` : "Land use";
    if (!summary) { $("data").replaceChildren(el("p", { class: "muted", text: "This landscape has no policy case to compare." })); return; }
    const rows = st.meta.land_uses.map(l => {
      const s = summary.summary[l.key];
      const change = s.policy_ha - s.baseline_ha;
      const rel = s.baseline_ha ? change / s.baseline_ha * 100 : null;
      const label = `${l.label}: ${signed(change)} ha`;
      const tr = el("tr", { "data-land-use": l.key },
        el("td", {}, el("span", { class: "swatch", style: { background: l.rgb } }), " ", l.label),
        el("td", { text: `${num(s.baseline_ha)} ha` }),
        el("td", { text: `${num(s.policy_ha)} ha` }),
        el("td", { text: `${signed(change)} ha${rel === null ? "" : ` (${signed(rel, 3)} %)`}` }),
        el("td", {}, handle(Math.abs(change) * 1e4, label)));
      tr.addEventListener("mouseenter", () => $("inspector").replaceChildren(
        el("strong", { text: l.label }), el("dl", {},
          el("dt", { text: "baseline" }), el("dd", { text: `${num(s.baseline_ha)} ha` }),
          el("dt", { text: policy }), el("dd", { text: `${num(s.policy_ha)} ha` }),
          el("dt", { text: "gained" }), el("dd", { text: `${num(s.gained_ha)} ha` }),
          el("dt", { text: "lost" }), el("dd", { text: `${num(s.lost_ha)} ha` }))));
      return tr;
    });
    $("data").replaceChildren(el("table", {},
      el("thead", {}, el("tr", {}, ["Land use", "baseline", policy, "change", "area"].map(t => el("th", { text: t })))),
      el("tbody", {}, rows)));
  }

  // --- modes and controls ---------------------------------------------------------------------
  function setMode(mode, reset = true) {
    st.mode = mode;
    $("mode-indicator").setAttribute("aria-pressed", String(mode === "indicator"));
    $("mode-landscape").setAttribute("aria-pressed", String(mode === "landscape"));
    $("indicator-controls").hidden = $("division").hidden = mode !== "indicator";
    $("landscape-controls").hidden = mode !== "landscape";
    mimg.removeAttribute("src"); delete mimg.dataset.src; st.shown = null; mimg.style.transform = "";
    clearComparators();
    if (mode === "indicator") {
      st.extent = [2400000, 1300000, 6600000, 5450000];
      if (reset || !st.bbox) st.bbox = fit(st.extent);
      showIndicator();
    } else {
      showLandscape(true);
    }
  }

  function syncUrl() {
    const p = new URLSearchParams();
    if (SIAT.tableId() !== "builtin") p.set("table", SIAT.tableId());
    if (st.mode === "indicator") { p.set("indicator", $("indicator").value); p.set("scenario", $("scenario").value); p.set("value", $("value").value); }
    else { p.set("landscape", $("landscape").value); p.set("layer", $("layer").value); }
    history.replaceState(null, "", `/map?${p}`);
  }

  $("mode-indicator").addEventListener("click", () => setMode("indicator"));
  $("mode-landscape").addEventListener("click", () => setMode("landscape"));
  $("indicator").addEventListener("change", () => { fillScenarios(); clearComparators(); showIndicator(); });
  $("scenario").addEventListener("change", showIndicator);
  $("value").addEventListener("change", showIndicator);
  $("landscape").addEventListener("change", () => { fillLayers(); showLandscape(true); });
  $("layer").addEventListener("change", () => showLandscape(false));
  $("land-use").addEventListener("change", () => showLandscape(false));
  $("block").addEventListener("change", () => showLandscape(false));

  async function start() {
    const p = SIAT.params();
    for (const [k, v] of Object.entries(VALUE_KINDS)) $("value").append(el("option", { value: k, text: v.label }));
    if (p.get("value") && VALUE_KINDS[p.get("value")]) $("value").value = p.get("value");
    division = SIAT.divisionControls($("division"), () => { if (st.mode === "indicator") showIndicator(); });
    $("block").append(...[1, 2, 4, 8, 16, 32].map(b => el("option", { value: String(b), text: `per ${b * 20} m block` })));
    const [doc, scenes] = await Promise.all([SIAT.loadTable(), api("/api/v1/scenes")]);
    st.doc = doc; st.scenes = scenes.scenes;
    $("land-use").append(el("option", { value: "", text: "the most changed land use" }),
      ...scenes.legends.map.map(l => el("option", { value: l.key, text: l.label })));
    fillIndicators(p.get("indicator"));
    fillLandscapes(p.get("landscape"));
    setMode(p.get("landscape") && !p.get("indicator") ? "landscape" : "indicator");
  }
  start().catch(err => SIAT.showError($("error"), err, "The map could not be started"));
})();
