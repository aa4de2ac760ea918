// SIAT landscapes: what the three dialogues share. Plain ES2020, no libraries, no external requests.
"use strict";

const SIAT = (() => {
  const CREDIT = "Colours from www.ColorBrewer.org by Cynthia A. Brewer, Geography, Pennsylvania State University";

  /** JSON from the service; an Error carrying the service's problems otherwise. */
  async function api(path, options = {}) {
    const res = await fetch(path, options);
    const text = await res.text();
    let body = null;
    try { body = text ? JSON.parse(text) : null; } catch (e) { body = null; }
    if (!res.ok) {
      const err = new Error((body && body.message) || `${res.status} ${res.statusText}`);
      err.problems = (body && body.problems) || [];
      err.status = res.status;
      throw err;
    }
    return body;
  }

  function params() { return new URLSearchParams(location.search); }

  /** The indicator table in use: ?table=, else the last one loaded here, else the built-in one. */
  function tableId() {
    const p = params().get("table");
    if (p) { localStorage.setItem("siat.table", p); return p; }
    return localStorage.getItem("siat.table") || "builtin";
  }

  function setTable(id) {
    localStorage.setItem("siat.table", id);
    const p = params();
    if (id === "builtin") p.delete("table"); else p.set("table", id);
    history.replaceState(null, "", `${location.pathname}${p.toString() ? "?" + p : ""}`);
    linkNav();
  }

  function tablePath(id) { return id === "builtin" ? "/api/v1/indicators" : `/api/v1/indicators/${encodeURIComponent(id)}`; }

  /** The table, falling back to the built-in one when a remembered upload is gone. */
  async function loadTable() {
    const id = tableId();
    try { return await api(tablePath(id)); }
    catch (e) {
      if (id !== "builtin" && e.status === 404) { setTable("builtin"); return api(tablePath("builtin")); }
      throw e;
    }
  }

  /** Carry the table to the other dialogues. */
  function linkNav() {
    const id = tableId();
    document.querySelectorAll("a[data-nav]").forEach(a => {
      const url = new URL(a.getAttribute("href"), location.origin);
      if (id !== "builtin") url.searchParams.set("table", id); else url.searchParams.delete("table");
      a.setAttribute("href", url.pathname + url.search);
    });
  }

  function el(tag, attrs = {}, ...children) {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) {
      if (v === null || v === undefined || v === false) continue;
      if (k === "class") node.className = v;
      else if (k === "text") node.textContent = v;
      else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
      else if (k === "style" && typeof v === "object") Object.assign(node.style, v);
      else node.setAttribute(k, v === true ? "" : v);
    }
    for (const c of children.flat()) if (c !== null && c !== undefined) node.append(c);
    return node;
  }

  /** A number for people: four significant digits, a real minus sign, thousands grouped. */
  function num(x, digits = 4) {
    if (x === null || x === undefined || Number.isNaN(x)) return "n/a";
    if (x === 0) return "0";
    const mag = Math.floor(Math.log10(Math.abs(x)));
    const decimals = Math.max(0, Math.min(6, digits - 1 - mag));
    return x.toLocaleString("en-GB", { maximumFractionDigits: decimals, minimumFractionDigits: 0 }).replace("-", "\u2212");
  }
  function signed(x, digits) { return x === null || x === undefined ? "n/a" : (x > 0 ? "+" : "") + num(x, digits); }

  const VALUE_KINDS = {
    relative: { label: "relative change (%)", unit: () => "%" },
    change: { label: "absolute change", unit: ind => ind.unit },
    policy: { label: "policy value (2025 with the scenario)", unit: ind => ind.unit },
    baseline: { label: "baseline value (2025 without)", unit: ind => ind.unit },
  };

  function valueOf(v, kind) { return v ? v[kind] : null; }

  /** The scale-division controls (5.3.7), shared by the matrix and the map; onChange() on any edit. */
  function divisionControls(host, onChange, { classes = true } = {}) {
    const method = el("select", { id: "division-method", "aria-label": "Scale division" },
      el("option", { value: "equal", text: "equal classes" }),
      el("option", { value: "clamped", text: "equal classes in a range, open ends" }),
      el("option", { value: "sd", text: "standard deviations around the mean" }),
      el("option", { value: "percentile", text: "percentiles around the median" }),
      el("option", { value: "damage", text: "equal classes of damage f(x)" }),
      el("option", { value: "manual", text: "manual breaks" }));
    const size = el("select", { id: "division-classes", "aria-label": "Number of classes" },
      el("option", { value: "9", text: "9 (5) classes" }), el("option", { value: "11", text: "11 (6) classes" }));
    const low = el("input", { type: "number", step: "any", id: "division-low", "aria-label": "Range, low end", placeholder: "low" });
    const high = el("input", { type: "number", step: "any", id: "division-high", "aria-label": "Range, high end", placeholder: "high" });
    const step = el("input", { type: "number", step: "any", min: "0", id: "division-step", "aria-label": "Step per class", placeholder: "step" });
    const breaks = el("input", { type: "text", id: "division-breaks", "aria-label": "Class breaks, comma-separated", placeholder: "breaks: -10,-2,2,10", size: 16 });
    const threshold = el("input", { type: "number", step: "any", id: "division-threshold", "aria-label": "Threshold", placeholder: "threshold" });
    const jump = el("input", { type: "checkbox", id: "division-jump" });
    const fn = el("input", { type: "text", id: "division-function", "aria-label": "Damage function of x", placeholder: "1 - exp(-x / 50)", size: 14 });
    const rangeBox = el("span", { class: "param" }, "range ", low, " to ", high);
    const stepBox = el("span", { class: "param" }, "step ", step);
    const manualBox = el("span", { class: "param" }, breaks, " threshold ", threshold, el("label", {}, jump, " jump"));
    const fnBox = el("span", { class: "param" }, "f(x) = ", fn);
    const box = el("fieldset", { "data-help": "Scale division (report 5.3.7): how the values are divided into the colour classes. Classes are centred at 0 (or the threshold); one-signed data use half the scheme." },
      el("legend", { text: "Classes" }), method, classes ? size : null, rangeBox, stepBox, manualBox, fnBox);
    host.append(box);
    function show() {
      const m = method.value;
      rangeBox.hidden = !(m === "equal" || m === "clamped" || m === "damage");
      stepBox.hidden = !(m === "sd" || m === "percentile");
      manualBox.hidden = m !== "manual";
      fnBox.hidden = m !== "damage";
    }
    show();
    let timer = null;
    const changed = () => { show(); clearTimeout(timer); timer = setTimeout(onChange, 250); };
    [method, size, jump].forEach(x => x.addEventListener("change", changed));
    [low, high, step, breaks, threshold, fn].forEach(x => x.addEventListener("input", changed));
    return {
      classes: () => size.value,
      /** The classify body's division fields. */
      value() {
        const d = { method: method.value };
        const m = method.value;
        if ((m === "equal" || m === "clamped" || m === "damage") && low.value !== "" && high.value !== "") d.range = [Number(low.value), Number(high.value)];
        if ((m === "sd" || m === "percentile") && step.value !== "") d.step = Number(step.value);
        if (m === "manual") {
          d.breaks = breaks.value.split(/[,;\s]+/).filter(Boolean).map(Number);
          if (threshold.value !== "") d.threshold = Number(threshold.value);
          if (jump.checked) d.jump = true;
        }
        if (m === "damage") d.function = fn.value || "x";
        return d;
      },
    };
  }

  /** POST /api/v1/classify; null values stay unclassified. */
  function classify(values, division, scheme, units, title) {
    return api("/api/v1/classify", {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ values, scheme, units, title, ...division }),
    });
  }

  /** Show a request's problems (field: rule) in an alert box. */
  function showError(box, err, what) {
    box.hidden = false;
    box.replaceChildren(el("strong", { text: `${what}: ${err.message}` }));
    if (err.problems && err.problems.length) {
      box.append(el("ul", {}, err.problems.map(p => el("li", { text: p.field ? `${p.field}: ${p.rule}` : p.rule }))));
    }
  }

  /** Slide-outs point away from the nearer window edge, so the full title never leaves the window. */
  function placeSlides(root = document) {
    root.querySelectorAll(".slide-host").forEach(host => {
      const r = host.getBoundingClientRect();
      host.classList.toggle("to-left", r.left + r.width / 2 > window.innerWidth / 2);
    });
  }
  function fitSlide(host) {
    const slide = host.querySelector(".slide");
    if (!slide) return;
    slide.style.maxWidth = "";
    const r = slide.getBoundingClientRect();
    if (r.right > window.innerWidth - 4 || r.left < 4) {
      host.classList.toggle("to-left");
      const r2 = slide.getBoundingClientRect();
      if (r2.right > window.innerWidth - 4 || r2.left < 4) {
        const hr = host.getBoundingClientRect();
        const room = host.classList.contains("to-left") ? hr.left - 10 : window.innerWidth - hr.right - 10;
        slide.style.maxWidth = `${Math.max(120, room)}px`;
      }
    }
  }
  document.addEventListener("mouseover", e => { const h = e.target.closest && e.target.closest(".slide-host"); if (h) fitSlide(h); });
  document.addEventListener("focusin", e => { const h = e.target.closest && e.target.closest(".slide-host"); if (h) fitSlide(h); });
  window.addEventListener("resize", () => placeSlides());

  /** The data inspector (6.2.2): one indicator value of one region. */
  function inspect(box, ind, region, v, colour) {
    if (!ind) { box.replaceChildren(el("p", { class: "muted", text: "Point at a coloured field to see its numbers." })); return; }
    const unit = ind.unit || "";
    const rel = v ? v.relative : null;
    box.replaceChildren(...[
      el("div", {}, el("span", { class: "swatch", style: { background: colour || "transparent" } }), " ",
        el("strong", { text: `${ind.id}` }), " ", el("span", { class: "unit-badge", title: "unit", text: unit || "no unit" })),
      el("div", { class: "small", text: ind.name }),
      el("div", { class: "small muted", text: `${region ? region.region + (region.name ? " " + region.name : "") : ""}${v ? " \u00b7 " + v.scenario : ""}` }),
      v ? el("div", { class: "big", text: rel === null ? "new" : `${signed(rel, 3)} %` }) : el("div", { class: "big muted", text: "no value for this scenario" }),
      v ? el("dl", {},
        el("dt", { text: "relative change" }), el("dd", { text: rel === null ? "from 0 (baseline is 0)" : `${signed(rel)} % (2025 with vs without the scenario)` }),
        el("dt", { text: "absolute value" }), el("dd", { text: `${num(v.policy)} ${unit}` }),
        el("dt", { text: "baseline" }), el("dd", { text: `${num(v.baseline)} ${unit}` }),
        el("dt", { text: "change" }), el("dd", { text: `${signed(v.change)} ${unit}` }),
        ind.threshold !== null && ind.threshold !== undefined ? [el("dt", { text: "threshold" }), el("dd", { text: `${num(ind.threshold)} ${unit}${v.policy > ind.threshold ? " (exceeded)" : ""}` })] : null,
        v.fact_sheet ? [el("dt", { text: "fact sheet" }), el("dd", {}, el("a", { href: v.fact_sheet, target: "_blank", rel: "noopener", text: "open" }))] : null,
      ) : null].filter(Boolean));
  }

  // --- explanatory overlay (6.5): a white layer with a note beside every interactive element --
  function overlay(intro) {
    const button = document.getElementById("help");
    const layer = el("div", { class: "overlay", id: "overlay", hidden: true, role: "dialog", "aria-modal": "true", "aria-label": "Explanations of this page" });
    const close = el("button", { class: "close", id: "overlay-close", text: "\u00d7 Close explanations" });
    document.body.append(layer);
    function open() {
      const bar = el("div", { class: "top" }, el("div", { class: "intro", text: intro }), close);
      layer.replaceChildren(bar);
      layer.hidden = false;
      const placed = [{ x: 0, y: window.scrollY, w: window.innerWidth, h: bar.offsetHeight + 10 }];
      let n = 0;
      const targets = [...document.querySelectorAll("[data-help]")].filter(t => {
        const r = t.getBoundingClientRect();
        return r.width && r.height && !t.closest(".overlay");
      });
      targets.sort((a, b) => a.getBoundingClientRect().top - b.getBoundingClientRect().top);
      targets.forEach(target => {
        const r = target.getBoundingClientRect();
        n += 1;
        const top = r.top + window.scrollY, left = r.left + window.scrollX;
        layer.append(el("div", { class: "mark", style: { top: `${top - 3}px`, left: `${left - 3}px`, width: `${r.width + 6}px`, height: `${r.height + 6}px` } }));
        const note = el("div", { class: "note" }, el("b", { text: String(n) }), target.getAttribute("data-help"));
        layer.append(note);
        const w = note.offsetWidth;
        let x = Math.min(Math.max(8, left), window.scrollX + window.innerWidth - w - 8);
        let y = top + r.height + 6;
        if (r.height > 220) y = top + 8;  // a big element: its note inside it
        for (let guard = 0; guard < 40; guard++) {
          const hit = placed.find(p => x < p.x + p.w && x + w > p.x && y < p.y + p.h && y + note.offsetHeight > p.y);
          if (!hit) break;
          y = hit.y + hit.h + 4;
        }
        note.style.left = `${x}px`; note.style.top = `${y}px`;
        placed.push({ x, y, w, h: note.offsetHeight });
        target.dataset.helpNumber = String(n);
      });
      layer.hidden = false;
      button.setAttribute("aria-expanded", "true");
      close.focus();
    }
    function shut() {
      layer.hidden = true;
      button.setAttribute("aria-expanded", "false");
      button.focus();
    }
    button.addEventListener("click", () => (layer.hidden ? open() : shut()));
    close.addEventListener("click", shut);
    layer.addEventListener("click", e => { if (e.target === layer) shut(); });
    document.addEventListener("keydown", e => { if (e.key === "Escape" && !layer.hidden) shut(); });
    return { open, shut, layer };
  }

  /** Regions in the order the country order selector asks for (6.2.1). */
  function orderRegions(regions, states, order) {
    const stateOf = r => states[r.country] || null;
    const key = {
      alphabetical: r => [(stateOf(r) || {}).name || r.region, r.region],
      eu_entry: r => [(stateOf(r) || {}).joined || 9999, r.region],
      north_south: r => [-(r.y !== null ? r.y : ((stateOf(r) || {}).centroid_y || 0)), r.region],
      west_east: r => [r.x !== null ? r.x : ((stateOf(r) || {}).centroid_x || 0), r.region],
      population: r => [-((stateOf(r) || {}).population || 0), r.region],
      area: r => [-((stateOf(r) || {}).area_km2 || 0), r.region],
    }[order];
    return [...regions].sort((a, b) => {
      const ka = key(a), kb = key(b);
      for (let i = 0; i < ka.length; i++) {
        if (ka[i] < kb[i]) return -1;
        if (ka[i] > kb[i]) return 1;
      }
      return 0;
    });
  }

  function header(active) {
    linkNav();
    document.querySelectorAll("a[data-nav]").forEach(a => { if (a.dataset.nav === active) a.setAttribute("aria-current", "page"); });
  }

  return { CREDIT, api, params, tableId, setTable, loadTable, linkNav, el, num, signed, VALUE_KINDS, valueOf,
           divisionControls, classify, showError, placeSlides, inspect, overlay, orderRegions, header };
})();
