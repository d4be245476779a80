// The viewer page: filters, keyboard stepping and deep links over the annotation app's overlay (overlay.js).
"use strict";

(function () {
  const app = document.getElementById("app");
  if (!app) return;
  const node = CocoOverlay.node;
  const el = (id) => document.getElementById(id);
  const FILTERS = ["task", "category", "agreement", "outcome"];
  const svg = el("canvas");
  const overlay = CocoOverlay.create(svg, {
    onHover: (id, on) => hover(id, on),
    onView: (scale) => { el("zoom-level").textContent = `${Math.round(scale * 100)} %`; },
  });
  let items = [];
  let index = -1;
  let current = null;
  let request = 0;

  async function getJson(url) {
    const response = await fetch(url);
    const body = await response.json().catch(() => ({}));
    if (!response.ok) throw new Error(body.error || response.statusText);
    return body;
  }

  function option(select, value, label) {
    const o = document.createElement("option");
    o.value = String(value);
    o.textContent = label;
    select.appendChild(o);
  }

  function params() {
    return new URLSearchParams(window.location.search);
  }

  function filterQuery() {
    const query = new URLSearchParams();
    for (const name of FILTERS) {
      const value = el(`f-${name}`).value;
      if (value) query.set(name, value);
    }
    return query;
  }

  function writeUrl() {
    const query = filterQuery();
    if (current) {
      query.set("task", current.task.number);
      query.set("image", current.image.id);
    }
    const url = `${window.location.pathname}?${query}`;
    window.history.replaceState(null, "", url);
    el("permalink").href = url;
  }

  async function loadFacets() {
    const facets = await getJson(app.dataset.facetsUrl);
    el("split").textContent = `${facets.split} split`;
    for (const t of facets.tasks) option(el("f-task"), t.number, `${t.number}: ${t.name} (${t.images})`);
    for (const c of facets.classes) option(el("f-category"), c.id, c.name);
    for (const a of facets.agreements) option(el("f-agreement"), a, a === "split" ? "split on some object" : "unanimous");
    for (const o of facets.outcomes) option(el("f-outcome"), o.key, o.label);
    el("agreement-filter").hidden = facets.agreements.length === 0;
    el("outcome-filter").hidden = facets.outcomes.length === 0;
    const given = params();
    for (const name of FILTERS) if (given.get(name)) el(`f-${name}`).value = given.get(name);
  }

  async function refresh(wanted) {
    const mine = ++request;
    const found = await getJson(`${app.dataset.itemsUrl}?${filterQuery()}`);
    if (mine !== request) return; // the filters changed again meanwhile
    items = found;
    let at = items.findIndex((i) => wanted && i.task === wanted.task && i.image === wanted.image);
    if (at < 0 && wanted && wanted.task && wanted.image) {
      await show(wanted, -1);  // a deep link outside the filters still opens
      return;
    }
    if (at < 0) at = 0;
    if (items.length === 0) {
      current = null;
      overlay.clear();
      svg.querySelector(".boxes")?.remove();
      el("title").textContent = "No image matches the filters";
      el("title").dataset.image = "";
      el("summary").textContent = "";
      el("object-list").replaceChildren();
      el("prediction-list").hidden = true;
      el("position").textContent = "0 / 0";
      writeUrl();
      return;
    }
    await show(items[at], at);
  }

  async function show(target, at) {
    const mine = ++request;
    const data = await getJson(`${app.dataset.itemUrl}${target.task}/${target.image}`);
    if (mine !== request) return; // a later step or filter has been asked for
    current = data;
    index = at;
    const image = { url: app.dataset.imageUrl + data.image.id, width: data.image.width, height: data.image.height };
    overlay.show(image, data.objects);
    for (const o of data.objects) {
      if (o.chosen) overlay.mark(o.id, "selected", true);
      if (o.missed) overlay.mark(o.id, "missed", true);
    }
    drawBoxes(data);
    listObjects(data);
    el("title").textContent = `Task ${data.task.number}: ${data.task.name} — image ${data.image.id}`;
    el("title").dataset.task = data.task.number;
    el("title").dataset.image = data.image.id;
    el("position").textContent = at >= 0 ? `${at + 1} / ${items.length}` : `– / ${items.length}`;
    writeUrl();
  }

  function drawBoxes(data) {
    svg.querySelector(".boxes")?.remove();
    if (!data.predictions) return;
    const layer = node("g", { class: "boxes" }, svg);
    const font = Math.max(data.image.width, data.image.height) / 40;
    for (const p of data.predictions) {
      const [x, y, w, h] = p.bbox;
      const group = node("g", { class: p.outcome }, layer);
      node("rect", { x, y, width: w, height: h }, group);
      node("text", { x: x + font * 0.2, y: y + font, "font-size": font }, group).textContent = p.score.toFixed(2);
    }
  }

  function listObjects(data) {
    const list = el("object-list");
    list.replaceChildren();
    let number = 0;
    for (const o of data.objects) {
      const row = document.createElement("li");
      row.dataset.ann = o.id;
      if (o.chosen) row.classList.add("chosen");
      if (o.missed) row.classList.add("missed");
      const label = o.crowd ? `${o.category} (crowd)` : `${++number}. ${o.category}`;
      row.textContent = label + (o.chosen ? " ✓ chosen" : "") + (o.missed ? " — missed" : "");
      if (o.votes) {
        const votes = document.createElement("span");
        votes.className = "votes";
        votes.textContent = `${o.votes[0]}/${o.votes[1]} votes`;
        row.appendChild(votes);
      }
      row.addEventListener("mouseenter", () => hover(o.id, true));
      row.addEventListener("mouseleave", () => hover(o.id, false));
      list.appendChild(row);
    }
    const chosen = data.objects.filter((o) => o.chosen).length;
    let summary = `${data.objects.length} objects, ${chosen} chosen by the majority`;
    const predictions = el("prediction-list");
    predictions.replaceChildren();
    predictions.hidden = !data.predictions;
    if (data.predictions) {
      const count = (k) => data.predictions.filter((p) => p.outcome === k).length;
      const missed = data.objects.filter((o) => o.missed).length;
      summary += `; model (${data.shown}): ${count("tp")} TP, ${count("fp")} FP, ${missed} missed`;
      for (const p of data.predictions) {
        const row = document.createElement("li");
        row.className = p.outcome;
        row.textContent = `${p.score.toFixed(2)} ${p.outcome.toUpperCase()}`;
        predictions.appendChild(row);
      }
    }
    el("summary").textContent = summary;
  }

  function hover(id, on) {
    overlay.mark(id, "hover", on);
    for (const row of el("object-list").querySelectorAll(`[data-ann="${id}"]`)) row.classList.toggle("hover", on);
  }

  function step(delta) {
    if (items.length === 0) return;
    const at = index < 0 ? 0 : Math.min(Math.max(index + delta, 0), items.length - 1);
    if (at !== index) show(items[at], at);
  }

  el("filters").addEventListener("change", () => { current = null; refresh(null); });
  el("prev").addEventListener("click", () => step(-1));
  el("next").addEventListener("click", () => step(1));
  const tools = overlay.bindTools(el);

  document.addEventListener("keydown", (event) => {
    if (event.target instanceof HTMLSelectElement || event.target instanceof HTMLInputElement) return;
    if (overlay.handleKey(event)) { event.preventDefault(); return; }
    if (event.ctrlKey || event.metaKey || event.altKey) return;
    const keys = { ArrowRight: 1, j: 1, ArrowLeft: -1, k: -1, Home: -Infinity, End: Infinity };
    if (event.key in keys) {
      event.preventDefault();
      const delta = keys[event.key];
      if (Number.isFinite(delta)) step(delta);
      else step(delta < 0 ? -items.length : items.length);
    } else if (event.key === "o" || event.key === "O") {
      tools.cycleOutline();
    } else if (event.key === "h" || event.key === "H") {
      tools.toggleSolo();
    }
  });

  (async function start() {
    try {
      await loadFacets();
      const given = params();
      const wanted = given.get("image") ? { task: Number(given.get("task")), image: Number(given.get("image")) } : null;
      await refresh(wanted);
    } catch (error) {
      el("title").textContent = `Error: ${error.message}`;
    }
  })();
})();
