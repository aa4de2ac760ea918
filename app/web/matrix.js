// The Visualisation Matrix (report 6.1, 6.2): indicators x regions, coloured by class.
"use strict";
(() => {
  const { api, el, num, signed, VALUE_KINDS } = SIAT;
  const $ = id => document.getElementById(id);
  const state = { doc: null, states: {}, scenes: {}, order: "alphabetical", colours: {}, pinned: null };
  let division;
  let generation = 0;

  SIAT.header("matrix");
  SIAT.overlay("The Visualisation Matrix gives an overview of every indicator for every region at once (report 6.1). " +
    "Tab moves through the fields; Esc closes this layer.");

  const valueSelect = $("value");
  for (const [k, v] of Object.entries(VALUE_KINDS)) valueSelect.append(el("option", { value: k, text: v.label }));
  division = SIAT.divisionControls($("division"), () => colour());

  const key = (r, i, s) => `${r}|${i}|${s}`;

  async function load() {
    const [doc, states, scenes] = await Promise.all([
      SIAT.loadTable(), api("/api/v1/member-states"), api("/api/v1/scenes")]);
    state.doc = doc;
    state.states = Object.fromEntries(states.states.map(s => [s.code, s]));
    state.scenes = Object.fromEntries(scenes.scenes.map(s => [s.id, s]));
    state.values = new Map(doc.values.map(v => [key(v.region, v.indicator, v.scenario), v]));
    $("table-name").textContent = doc.table === "builtin" ? "built-in land-use shares" : `table ${doc.table.slice(0, 8)}… + built-in`;
    $("builtin").hidden = doc.table === "builtin";
    const sel = $("scenario");
    const keep = sel.value || SIAT.params().get("scenario");
    sel.replaceChildren(...doc.scenarios.map(s => el("option", { value: s, text: s })));
    if (keep && doc.scenarios.includes(keep)) sel.value = keep;
    else {  // an uploaded table: open on the scenario most of its own values have
      const uploaded = new Set(doc.indicators.filter(i => i.source === "upload").map(i => i.id));
      const counts = {};
      doc.values.filter(v => uploaded.has(v.indicator)).forEach(v => { counts[v.scenario] = (counts[v.scenario] || 0) + 1; });
      const best = Object.keys(counts).sort((a, b) => counts[b] - counts[a] || (a < b ? -1 : 1))[0];
      if (best) sel.value = best;
    }
    await colour();
  }

  function regions() {
    return SIAT.orderRegions(state.doc.regions, state.states, state.order);
  }

  /** Classify every indicator's row (one classify request per indicator), then draw. */
  async function colour() {
    if (!state.doc) return;
    const mine = ++generation;
    const scenario = $("scenario").value, kind = valueSelect.value;
    const regs = state.doc.regions;
    const d = division.value();
    const jobs = state.doc.indicators.map(async ind => {
      const vals = regs.map(r => SIAT.valueOf(state.values.get(key(r.region, ind.id, scenario)), kind));
      const unit = VALUE_KINDS[kind].unit(ind);
      const res = await SIAT.classify(vals, d, ind.scheme + division.classes(), unit, ind.id);
      return [ind.id, { res, byRegion: Object.fromEntries(regs.map((r, i) => [r.region, res.colour_of[i]])) }];
    });
    try {
      const results = await Promise.all(jobs);
      if (mine !== generation) return;
      state.colours = Object.fromEntries(results);
      $("error").hidden = true;
    } catch (err) {
      if (mine !== generation) return;
      SIAT.showError($("error"), err, "These classes cannot be made");
      state.colours = {};
    }
    draw();
  }

  function draw() {
    const doc = state.doc, scenario = $("scenario").value;
    const regs = regions();
    const table = $("matrix");
    const head = el("tr", {},
      el("th", { class: "sticky", scope: "col" }, el("span", { class: "visually-hidden", text: "Dimension" })),
      el("th", { class: "sticky2", scope: "col", text: "Indicator" }),
      regs.map(r => el("th", { class: "col-head", scope: "col", "data-region": r.region, title: [r.name, r.country_name].filter(Boolean).join(", ") },
        el("b", { text: r.region }), el("span", { text: r.name || r.country_name || "" }))));
    const rows = [head];
    rows.push(el("tr", { class: "row-3d" },
      el("th", { class: "sticky", scope: "row" }, el("span", { class: "visually-hidden", text: "3D" })),
      el("th", { class: "sticky2 ind", scope: "row", "data-help": "The 3D row: one small square per generated landscape of the region; click one to open the 3D Scene Dialogue." }, "3D scenes"),
      regs.map(r => el("td", { "data-region": r.region },
        r.landscapes.map(id => {
          const s = state.scenes[id] || { name: "", preset: false };
          return el("a", { class: "scene-square", href: `/scene?landscape=${encodeURIComponent(id)}${scenario ? "&scenario=" + encodeURIComponent(scenario) : ""}`,
                           "aria-label": `3D scene of ${r.region}${s.name ? " " + s.name : ""}${s.preset ? " (preset)" : " (" + id.slice(0, 8) + ")"}`,
                           title: `${r.region} ${s.name || ""}${s.preset ? " (preset)" : ""}` });
        })))));
    for (const dim of doc.dimensions) {
      const inds = doc.indicators.filter(i => i.dimension === dim);
      if (!inds.length) {
        rows.push(el("tr", { class: "empty-dim" }, el("th", { class: "dim sticky", scope: "rowgroup", text: dim }),
          el("td", { colspan: regs.length + 1, text: `No ${dim} indicators in this table: load one (Load table…).` })));
        continue;
      }
      inds.forEach((ind, n) => {
        const tr = el("tr", { "data-indicator": ind.id });
        if (n === 0) tr.append(el("th", { class: "dim sticky", scope: "rowgroup", rowspan: inds.length, text: dim }));
        const sheet = doc.values.find(v => v.indicator === ind.id && v.fact_sheet);
        tr.append(el("th", { class: "ind sticky2", scope: "row" },
          el("span", { class: "slide-host" },
            el("a", { class: "ind-label", href: `/map?indicator=${encodeURIComponent(ind.id)}${scenario ? "&scenario=" + encodeURIComponent(scenario) : ""}`,
                      "aria-label": `${ind.id}: ${ind.name}; open its thematic map` }, ind.id),
            el("span", { class: "slide", role: "tooltip" }, `${ind.name}${ind.unit ? " (" + ind.unit + ")" : ""}`,
              sheet ? [" \u00b7 ", el("a", { href: sheet.fact_sheet, target: "_blank", rel: "noopener", text: "fact sheet" })] : null))));
        const colours = (state.colours[ind.id] || {}).byRegion || {};
        for (const r of regs) {
          const v = state.values.get(key(r.region, ind.id, scenario));
          const c = colours[r.region];
          const td = el("td", { class: `cell${c ? "" : " nodata"}`, tabindex: "0", "data-indicator": ind.id, "data-region": r.region,
                                "aria-label": `${r.region}, ${ind.id}: ${v ? describe(v, ind) : "no value"}`,
                                style: c ? { background: c } : null });
          if (state.pinned === `${ind.id}|${r.region}`) td.classList.add("hot");
          td.addEventListener("mouseenter", () => show(ind, r, v, c));
          td.addEventListener("focus", () => show(ind, r, v, c));
          td.addEventListener("click", () => pin(td, ind, r, v, c));
          td.addEventListener("keydown", e => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); pin(td, ind, r, v, c); } });
          tr.append(td);
        }
        rows.push(tr);
      });
    }
    table.replaceChildren(el("tbody", {}, rows));
    SIAT.placeSlides(table);
    if (!state.pinned) {
      const first = doc.indicators[0];
      if (first) ramp(first);
      SIAT.inspect($("inspector"), null);
    }
  }

  function describe(v, ind) {
    return `${v.relative === null ? "new" : signed(v.relative, 3) + " %"}, ${num(v.policy)} ${ind.unit} (baseline ${num(v.baseline)})`;
  }

  function show(ind, r, v, c) {
    if (state.pinned) return;
    SIAT.inspect($("inspector"), ind, r, v, c);
    ramp(ind);
  }

  function pin(td, ind, r, v, c) {
    const id = `${ind.id}|${r.region}`;
    document.querySelectorAll("td.cell.hot").forEach(x => x.classList.remove("hot"));
    if (state.pinned === id) { state.pinned = null; return; }
    state.pinned = id;
    td.classList.add("hot");
    SIAT.inspect($("inspector"), ind, r, v, c);
    ramp(ind);
  }

  function ramp(ind) {
    const got = state.colours[ind.id];
    const box = $("ramp");
    if (!got) { box.replaceChildren(el("p", { class: "muted small", text: "No classes." })); return; }
    const src = got.res.legend.svg;
    if (!src) { box.replaceChildren(el("p", { class: "muted small", text: `${ind.id} has no values for this scenario.` })); return; }
    const img = box.querySelector("img");
    if (img && img.getAttribute("src") === src) return;
    box.replaceChildren(el("img", { src, alt: `Colour ramp of ${ind.id}: ${got.res.classes.map(c => c.label).join("; ")}`, width: 260 }),
      el("div", { class: "small muted", text: `${ind.id} · ${got.res.method} classes · ${got.res.scheme}` }));
  }

  $("order").addEventListener("change", () => { state.order = $("order").value; draw(); });
  $("scenario").addEventListener("change", colour);
  valueSelect.addEventListener("change", colour);
  $("builtin").addEventListener("click", () => { SIAT.setTable("builtin"); load().catch(fail); });
  $("upload").addEventListener("change", async e => {
    const file = e.target.files[0];
    if (!file) return;
    const text = await file.text();
    const json = /\.json$/i.test(file.name) || file.type === "application/json";
    try {
      const res = await api("/api/v1/indicators", { method: "POST", headers: { "content-type": json ? "application/json" : "text/csv" }, body: text });
      SIAT.setTable(res.id);
      $("error").hidden = true;
      $("scenario").replaceChildren();  // open on the new table's own scenario
      await load();
    } catch (err) {
      SIAT.showError($("error"), err, `${file.name} was not loaded`);
    }
    e.target.value = "";
  });

  function fail(err) { SIAT.showError($("error"), err, "The indicators could not be loaded"); }
  load().catch(fail);
})();
