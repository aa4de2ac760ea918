// The 3D Scene Dialogue (report 6.3): a landscape's views from the service's REST view endpoint.
"use strict";
(() => {
  const { api, el, num, signed } = SIAT;
  const $ = id => document.getElementById(id);
  const FULL = [1024, 768], SMALL = [512, 384], LOW = [256, 192];
  const st = {
    scenes: [], legends: {}, scene: null, style: "realistic", policyCase: false, policy: null, highlight: false,
    yaw: 0, pitch: 20, zoom: 1, doc: null, values: new Map(),
  };

  SIAT.header("scene");
  SIAT.overlay("The 3D Scene Dialogue shows a generated landscape of a region, baseline or policy case, realistic or schematic (report 6.3). Esc closes this layer.");

  // --- the view: a full render when still, a quick low-resolution one while moving ----------
  const view = $("view"), img = $("view-img"), status = $("view-status");
  let shown = null, inflight = null, moving = false, idle = null, retry = null;

  function framing(extent, pitch, aov) {
    // engine/render/camera.py framing_distance: the distance the service uses when none is given
    const p = pitch * Math.PI / 180, half = aov * Math.PI / 360;
    const whole = 0.55 * extent / Math.tan(half);
    if (p + half >= 89 * Math.PI / 180) return whole;
    const fill = Math.cos(p) - Math.sin(p) / Math.tan(p + half);
    return fill > 0.05 ? Math.min(0.5 * extent / fill, whole) : whole;
  }

  function viewUrl(kind) {
    const s = st.scene;
    const scenario = st.policyCase && st.policy ? st.policy : "baseline";
    const [w, h] = kind === "low" ? LOW : (view.clientWidth >= 600 ? FULL : SMALL);
    const q = new URLSearchParams({ style: st.style, yaw: String(Math.round(((st.yaw % 360) + 360) % 360 * 10) / 10),
                                    pitch: String(Math.round(st.pitch * 10) / 10), width: String(w), height: String(h) });
    if (Math.abs(st.zoom - 1) > 1e-6) q.set("distance", String(Math.round(framing(s.extent_m, st.pitch, 45) * st.zoom)));
    if (kind === "low") q.set("quality", "60");
    if (st.highlight) q.set("highlight", "true");
    return `/api/v1/landscapes/${encodeURIComponent(s.id)}/views/${encodeURIComponent(scenario)}.jpg?${q}`;
  }

  function pump() {
    if (!st.scene || inflight) return;
    const url = viewUrl(moving ? "low" : "full");
    if (url === shown) { status.textContent = describe(); return; }
    inflight = url;
    status.textContent = moving ? "moving: quick low-resolution view" : "rendering…";
    const probe = new Image();
    probe.onload = () => {
      img.src = url;
      shown = url;
      inflight = null;
      img.alt = `${st.scene.region} ${st.scene.name}, ${st.policyCase ? st.policy : "baseline"}, ${st.style}, looking ${compass(st.yaw)}`;
      view.dataset.src = url;
      pump();
      if (url === shown && !moving) status.textContent = describe();
    };
    probe.onerror = () => {  // a view still rendering (503): the retry is a hit
      inflight = null;
      status.textContent = "still rendering, retrying…";
      clearTimeout(retry);
      retry = setTimeout(pump, 1500);
    };
    probe.src = url;
  }

  function describe() {
    return `${st.style} · ${st.policyCase ? st.policy : "baseline"} · looking ${compass(st.yaw)} · pitch ${Math.round(st.pitch)}\u00b0`;
  }
  function compass(yaw) {
    return ["north", "north-east", "east", "south-east", "south", "south-west", "west", "north-west"][Math.round((((yaw % 360) + 360) % 360) / 45) % 8];
  }

  function moved() {
    moving = true;
    clearTimeout(idle);
    idle = setTimeout(() => { moving = false; pump(); }, 350);
    pump();
  }
  function changed() { moving = false; clearTimeout(idle); syncUrl(); pump(); }

  let drag = null;
  view.addEventListener("pointerdown", e => {
    drag = { x: e.clientX, y: e.clientY, yaw: st.yaw, pitch: st.pitch };
    view.setPointerCapture(e.pointerId);
    view.classList.add("dragging");
  });
  view.addEventListener("pointermove", e => {
    if (!drag) return;
    st.yaw = drag.yaw - (e.clientX - drag.x) * 0.4;
    st.pitch = Math.min(89, Math.max(2, drag.pitch + (e.clientY - drag.y) * 0.25));
    moved();
  });
  const release = () => { if (drag) { drag = null; view.classList.remove("dragging"); syncUrl(); } };
  view.addEventListener("pointerup", release);
  view.addEventListener("pointercancel", release);
  view.addEventListener("wheel", e => {
    e.preventDefault();
    st.zoom = Math.min(4, Math.max(0.15, st.zoom * Math.exp(e.deltaY * 0.0015)));
    moved();
  }, { passive: false });
  view.addEventListener("keydown", e => {
    const k = e.key;
    if (k === "ArrowLeft") st.yaw += 15; else if (k === "ArrowRight") st.yaw -= 15;
    else if (k === "ArrowUp") st.pitch = Math.min(89, st.pitch + 5); else if (k === "ArrowDown") st.pitch = Math.max(2, st.pitch - 5);
    else if (k === "+" || k === "=") st.zoom = Math.max(0.15, st.zoom / 1.25); else if (k === "-") st.zoom = Math.min(4, st.zoom * 1.25);
    else if (k === "0") { st.yaw = 0; st.pitch = 20; st.zoom = 1; } else return;
    e.preventDefault();
    moved();
  });

  // --- switches -------------------------------------------------------------------------------
  const styleSwitch = $("style-switch"), caseSwitch = $("case-switch"), policySel = $("policy");
  styleSwitch.addEventListener("click", () => {
    st.style = st.style === "realistic" ? "schematic" : "realistic";
    styleSwitch.setAttribute("aria-checked", String(st.style === "schematic"));
    legend(); changed();
  });
  caseSwitch.addEventListener("click", () => {
    if (!st.policy) return;
    st.policyCase = !st.policyCase;
    caseSwitch.setAttribute("aria-checked", String(st.policyCase));
    changed(); widgets();
  });
  policySel.addEventListener("change", () => { st.policy = policySel.value; changed(); widgets(); });
  $("highlight").addEventListener("change", e => { st.highlight = e.target.checked; changed(); });

  function syncUrl() {
    if (!st.scene) return;
    const p = SIAT.params();
    p.set("landscape", st.scene.id);
    p.delete("region");
    st.policy ? p.set("scenario", st.policy) : p.delete("scenario");
    p.set("case", st.policyCase ? "policy" : "baseline");
    p.set("style", st.style);
    p.set("yaw", String(Math.round(((st.yaw % 360) + 360) % 360)));
    p.set("pitch", String(Math.round(st.pitch)));
    history.replaceState(null, "", `/scene?${p}`);
  }

  // --- regions, scenes, legend ----------------------------------------------------------------
  function pick(scene, keepCamera = true) {
    st.scene = scene;
    const policies = scene.scenarios.filter(s => s !== "baseline");
    if (!policies.includes(st.policy)) st.policy = policies[0] || null;
    policySel.replaceChildren(...policies.map(p => el("option", { value: p, text: p })));
    if (st.policy) policySel.value = st.policy;
    policySel.disabled = caseSwitch.disabled = !st.policy;
    if (!st.policy) { st.policyCase = false; caseSwitch.setAttribute("aria-checked", "false"); }
    if (!keepCamera) { st.yaw = 0; st.pitch = 20; st.zoom = 1; }
    $("scene-title").textContent = `${scene.region} ${scene.name}`;
    document.title = `3D scenes: ${scene.region} ${scene.name} · SIAT landscapes`;
    bars(); widgets(); changed();
  }

  function bars() {
    const regions = [...new Set(st.scenes.map(s => s.region))].sort();
    $("regions").replaceChildren(...regions.map(r => {
      const first = st.scenes.find(s => s.region === r && s.preset) || st.scenes.find(s => s.region === r);
      const b = el("button", { type: "button", "aria-pressed": String(r === st.scene.region), "data-region": r, text: `${r} ${first.name}` });
      b.addEventListener("click", () => pick(first));
      return b;
    }));
    const mine = st.scenes.filter(s => s.region === st.scene.region);
    $("scenes").replaceChildren(el("span", { class: "muted small", text: `Scenes of ${st.scene.region}:` }),
      ...mine.map(s => {
        const b = el("button", { type: "button", "aria-pressed": String(s.id === st.scene.id), "data-landscape": s.id,
                                 text: s.preset ? `preset (n=${s.n}, seed ${s.seed})` : `${s.name || "posted"} ${s.id.slice(0, 8)}` });
        b.addEventListener("click", () => pick(s));
        return b;
      }));
  }

  function legend() {
    $("legend").replaceChildren(...(st.legends[st.style] || []).map(e =>
      el("li", {}, el("span", { class: "swatch", style: { background: e.rgb } }), " ", e.label)));
  }

  // --- indicator widgets: the shares the landscape was made from, and the region's others -------
  const key = (r, i, s) => `${r}|${i}|${s}`;
  let wgen = 0;

  async function widgets() {
    const s = st.scene, mine = ++wgen;
    if (!s || !st.doc) return;
    const policy = st.policy;
    const regions = st.doc.regions.map(r => r.region);
    if (!regions.includes(s.region)) regions.push(s.region);
    const used = st.doc.indicators.filter(i => i.source === "landscape");
    const others = st.doc.indicators.filter(i => i.source !== "landscape" && st.values.has(key(s.region, i.id, policy)));
    const value = (ind, region) => {
      if (ind.source === "landscape" && region === s.region) {  // this scene's own shares
        const b = (s.shares.baseline || {})[ind.id], p = policy ? (s.shares[policy] || {})[ind.id] : undefined;
        if (b === undefined || p === undefined) return null;
        return { region, indicator: ind.id, scenario: policy, baseline: b, policy: p, change: p - b,
                 relative: b === 0 ? (p === 0 ? 0 : null) : (p - b) / Math.abs(b) * 100, fact_sheet: null };
      }
      return st.values.get(key(region, ind.id, policy)) || null;
    };
    const build = async inds => Promise.all(inds.map(async ind => {
      const vals = regions.map(r => value(ind, r));
      let colour = null;
      try {
        const res = await SIAT.classify(vals.map(v => v ? v.relative : null), { method: "equal" }, ind.scheme + "9", "%", ind.id);
        colour = res.colour_of[regions.indexOf(s.region)];
      } catch (e) { colour = null; }
      const v = vals[regions.indexOf(s.region)];
      const region = st.doc.regions.find(r => r.region === s.region) || { region: s.region, name: s.name };
      const button = el("button", { type: "button", class: "widget", "data-indicator": ind.id,
                                    "aria-label": `${ind.id}: ${ind.name}: ${v ? (v.relative === null ? "new" : signed(v.relative, 3) + " %") : "no value"}` },
        el("span", { class: "swatch", style: { background: colour || "transparent" } }), ind.id);
      const host = el("span", { class: "slide-host" }, button,
        el("span", { class: "slide", role: "tooltip", text: `${ind.name}: ${v ? `${num(v.baseline)} \u2192 ${num(v.policy)} ${ind.unit}` : "no value"}` }));
      const show = () => SIAT.inspect($("inspector"), ind, region, v, colour);
      button.addEventListener("mouseenter", show);
      button.addEventListener("focus", show);
      button.addEventListener("click", show);
      return host;
    }));
    const [a, b] = await Promise.all([build(used), build(others)]);
    if (mine !== wgen) return;
    $("widgets-used").replaceChildren(...(policy ? a : [el("span", { class: "muted small", text: "This landscape has no policy case." })]));
    $("others-title").textContent = `Other indicators of ${s.region}${policy ? " (" + policy + ")" : ""}`;
    $("widgets-other").replaceChildren(...(b.length ? b : [el("span", { class: "muted small", text: `The loaded indicator table has no other indicators of ${s.region} for ${policy || "this landscape"}: load one in the Visualisation matrix.` })]));
    SIAT.placeSlides(document);
    SIAT.inspect($("inspector"), null);
  }

  // --- start: the view first (it is what the page is for), the indicators after -----------------
  async function start() {
    const p = SIAT.params();
    const scenes = await api("/api/v1/scenes");
    st.scenes = scenes.scenes.map(s => ({ ...s, extent_m: s.extent_m }));
    st.legends = scenes.legends;
    st.style = p.get("style") === "schematic" ? "schematic" : "realistic";
    styleSwitch.setAttribute("aria-checked", String(st.style === "schematic"));
    st.yaw = Number(p.get("yaw")) || 0;
    st.pitch = p.has("pitch") ? Math.min(89, Math.max(2, Number(p.get("pitch")) || 20)) : 20;
    st.policy = p.get("scenario");
    st.policyCase = p.get("case") === "policy";
    caseSwitch.setAttribute("aria-checked", String(st.policyCase));
    const wanted = p.get("landscape"), region = p.get("region");
    const scene = st.scenes.find(s => s.id === wanted) || st.scenes.find(s => s.region === region && s.preset)
      || st.scenes.find(s => s.region === region) || st.scenes[0];
    legend();
    pick(scene);
    SIAT.loadTable().then(doc => {
      st.doc = doc;
      st.values = new Map(doc.values.map(v => [key(v.region, v.indicator, v.scenario), v]));
      widgets();
    }).catch(err => SIAT.showError($("error"), err, "The indicators could not be loaded"));
  }
  start().catch(err => SIAT.showError($("error"), err, "The scenes could not be loaded"));
})();
