// The mask overlay: one image with its COCO objects drawn as SVG outlines, zoom and pan, number badges.
//
// A classic script (no build step, allowed by the app's `script-src 'self'`); it defines
// `window.CocoOverlay`. Load it before the page script that uses it:
//
//   const overlay = CocoOverlay.create(svg, { onHover(id, on), onClick(id), onImage(url), onView(scale) });
//     svg      an empty <svg> element; the overlay fills it and owns its viewBox. Give it a size in CSS
//              (e.g. width: 100%); its aspect ratio is set to the image's on each show().
//     onHover  called with (object id, true|false) when the pointer enters or leaves a shape or badge
//     onClick  called with the object id on a click (not a drag) on a shape or badge; without it
//              nothing is clickable (a read-only viewer)
//     onImage  called with the image URL once the picture has loaded (for timing and tests)
//     onView   called with the zoom factor after every zoom, pan or reset
//
//   overlay.show(image, objects) -> numbered objects
//     image    {url, width, height} in image pixels
//     objects  [{id, category, crowd, polygons: [[x0, y0, x1, y1, ...], ...]}]: the server's job objects.
//              Non-crowd objects are numbered 1, 2, ... in the given order, a badge with the number is
//              drawn at each one's top-left corner, and the list of them is returned. Crowd regions are
//              drawn grey and dashed, with no number, and never react to the pointer.
//              The view is reset (whole image) on each show().
//   overlay.clear()                  remove image and shapes
//   overlay.mark(id, name, on)       toggle the CSS class `name` on the object's shape, halo and badge;
//                                    the style sheet knows "hover", "focus" and "selected"
//   overlay.zoomBy(factor, x, y)     zoom by `factor` around the client point (x, y), or the centre
//   overlay.panBy(dx, dy)            move the picture by (dx, dy) screen pixels
//   overlay.reset()                  back to the whole image
//   overlay.scale                    the zoom factor (1: the whole image)
//   overlay.setOpacity(v)            mask fill opacity, 0 to 1
//   overlay.cycleOutline() -> name   next outline colour scheme: "light" (light line on a dark halo),
//                                    "dark" (dark line on a light halo), "signal" (magenta on black)
//   overlay.toggleSolo() -> on       show only the objects marked "hover" or "focus", or all again
//   overlay.handleKey(event) -> bool the view keys: + or = zoom in, - zoom out, 0 reset,
//                                    Shift+arrows pan; true when the key was one of them
//   overlay.toImage(x, y) -> {x, y}  a client point in image pixels
//
// Pointer: the wheel (and a touchpad pinch) zooms around the pointer, two-finger touch pinches,
// dragging pans; a drag never counts as a click. Everything lives in the image's coordinate system,
// so outlines, badges and the picture stay aligned at every zoom.
"use strict";

(function () {
  const SVG = "http://www.w3.org/2000/svg";
  const MAX_SCALE = 20;
  const KEY_ZOOM = 1.25;
  const KEY_PAN = 60; // screen pixels per Shift+arrow
  const DRAG_THRESHOLD = 4; // pixels a press may move and still be a click
  const BADGE_FONT = 12; // badge text size in screen pixels, at every zoom
  const HATCH = 8; // selection stripes' period in screen pixels
  const SCHEMES = ["light", "dark", "signal"];

  function node(name, attributes, parent) {
    const element = document.createElementNS(SVG, name);
    for (const [key, value] of Object.entries(attributes || {})) element.setAttribute(key, value);
    if (parent) parent.appendChild(element);
    return element;
  }

  function points(flat) {
    const out = [];
    for (let i = 0; i < flat.length; i += 2) out.push(flat[i] + "," + flat[i + 1]);
    return out.join(" ");
  }

  function polygonArea(flat) {
    let twice = 0;
    for (let i = 0; i < flat.length; i += 2) {
      const j = (i + 2) % flat.length;
      twice += flat[i] * flat[j + 1] - flat[j] * flat[i + 1];
    }
    return Math.abs(twice) / 2;
  }

  function area(object) {
    return object.polygons.reduce((total, flat) => total + polygonArea(flat), 0);
  }

  function corner(object) {
    // top-left of the bounding box of the object's largest part: a badge there sits beside the object
    let best = object.polygons[0];
    for (const flat of object.polygons) if (polygonArea(flat) > polygonArea(best)) best = flat;
    let x = Infinity;
    let y = Infinity;
    for (let i = 0; i < best.length; i += 2) {
      x = Math.min(x, best[i]);
      y = Math.min(y, best[i + 1]);
    }
    return { x, y };
  }

  function clamp(value, low, high) {
    return Math.min(Math.max(value, low), high);
  }

  let instances = 0;

  function create(svg, options) {
    const opts = options || {};
    const defs = node("defs", {}, svg);
    const hatchId = `overlay-hatch-${++instances}`;
    const hatch = node("pattern", { id: hatchId, patternUnits: "userSpaceOnUse", width: HATCH, height: HATCH }, defs);
    svg.style.setProperty("--hatch", `url(#${hatchId})`);
    node("rect", { class: "hatch-ground", width: "100%", height: "100%" }, hatch);
    const stripe = node("path", { class: "hatch-stripe", d: "" }, hatch);
    const photo = node("image", { x: 0, y: 0, preserveAspectRatio: "none" }, svg);
    const crowds = node("g", { class: "crowds" }, svg);
    const halos = node("g", { class: "halos" }, svg);
    const shapes = node("g", { class: "shapes" }, svg);
    const badges = node("g", { class: "badges" }, svg);
    svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
    svg.dataset.outline = SCHEMES[0];
    svg.classList.add("overlay");
    if (opts.onClick) svg.classList.add("clickable");

    let size = { width: 1, height: 1 };
    let view = { scale: 1, cx: 0.5, cy: 0.5 };
    let badgeList = []; // [{group, x, y}]
    let suppressClick = false;

    function pixelsPerUnit() {
      const ctm = svg.getScreenCTM();
      return ctm && ctm.a > 0 ? ctm.a : 1;
    }

    function applyView() {
      const w = size.width / view.scale;
      const h = size.height / view.scale;
      view.cx = clamp(view.cx, w / 2, size.width - w / 2);
      view.cy = clamp(view.cy, h / 2, size.height - h / 2);
      svg.setAttribute("viewBox", `${view.cx - w / 2} ${view.cy - h / 2} ${w} ${h}`);
      refreshSizes();
      if (opts.onView) opts.onView(view.scale);
    }

    function refreshSizes() {
      // badges and stripes keep their size on screen whatever the zoom
      const unit = 1 / pixelsPerUnit();
      const half = (BADGE_FONT * unit) / 2;
      for (const badge of badgeList) {
        const x = clamp(badge.x, half * 1.6, size.width - half * 1.6);
        const y = clamp(badge.y, half * 1.4, size.height - half * 1.4);
        badge.group.setAttribute("transform", `translate(${x} ${y}) scale(${unit})`);
      }
      const period = HATCH * unit;
      hatch.setAttribute("width", period);
      hatch.setAttribute("height", period);
      stripe.setAttribute("d", `M0 ${period} L${period} 0 M${-period / 2} ${period / 2} L${period / 2} ${-period / 2} ` +
        `M${period / 2} ${period * 1.5} L${period * 1.5} ${period / 2}`);
      stripe.style.strokeWidth = String(period / 3);
    }

    function toImage(x, y) {
      const ctm = svg.getScreenCTM();
      if (!ctm) return { x: view.cx, y: view.cy };
      const p = new DOMPoint(x, y).matrixTransform(ctm.inverse());
      return { x: p.x, y: p.y };
    }

    function zoomBy(factor, x, y) {
      const rect = svg.getBoundingClientRect();
      const cx = x === undefined ? rect.left + rect.width / 2 : x;
      const cy = y === undefined ? rect.top + rect.height / 2 : y;
      const before = toImage(cx, cy);
      view.scale = clamp(view.scale * factor, 1, MAX_SCALE);
      applyView();
      const after = toImage(cx, cy);
      view.cx += before.x - after.x;
      view.cy += before.y - after.y;
      applyView();
    }

    function panBy(dx, dy) {
      const unit = 1 / pixelsPerUnit();
      view.cx -= dx * unit;
      view.cy -= dy * unit;
      applyView();
    }

    function reset() {
      view = { scale: 1, cx: size.width / 2, cy: size.height / 2 };
      applyView();
    }

    function listen(element, id) {
      if (opts.onHover) {
        element.addEventListener("mouseenter", () => opts.onHover(id, true));
        element.addEventListener("mouseleave", () => opts.onHover(id, false));
      }
      if (opts.onClick) element.addEventListener("click", () => opts.onClick(id));
    }

    function clear() {
      for (const layer of [crowds, halos, shapes, badges]) layer.replaceChildren();
      badgeList = [];
      photo.removeAttribute("href");
    }

    function show(image, objects) {
      clear();
      size = { width: image.width, height: image.height };
      svg.style.aspectRatio = `${image.width} / ${image.height}`;
      photo.setAttribute("width", image.width);
      photo.setAttribute("height", image.height);
      photo.setAttribute("href", image.url);
      const numbered = objects.filter((o) => !o.crowd);
      const number = new Map(numbered.map((o, index) => [o.id, index + 1]));
      // largest first, so a small object lying on a big one stays on top and clickable
      const drawOrder = [...objects].sort((a, b) => area(b) - area(a));
      for (const object of drawOrder) {
        const label = object.crowd ? `${object.category} (crowd, not selectable)` : `${number.get(object.id)}. ${object.category}`;
        const group = node("g", { class: object.crowd ? "crowd" : "object" }, object.crowd ? crowds : shapes);
        group.dataset.ann = object.id;
        for (const flat of object.polygons) node("polygon", { points: points(flat) }, group);
        node("title", {}, group).textContent = label;
        if (object.crowd) continue;
        const halo = node("g", { class: "halo" }, halos);
        halo.dataset.ann = object.id;
        for (const flat of object.polygons) node("polygon", { points: points(flat) }, halo);
        listen(group, object.id);
      }
      for (const object of numbered) {
        const at = corner(object);
        const group = node("g", { class: "badge" }, badges);
        group.dataset.ann = object.id;
        const text = String(number.get(object.id));
        const width = BADGE_FONT * (0.5 + 0.62 * text.length);
        node("rect", { x: -width / 2, y: -BADGE_FONT * 0.7, width, height: BADGE_FONT * 1.4, rx: 3 }, group);
        node("text", { x: 0, y: 0, "text-anchor": "middle", "dominant-baseline": "central", "font-size": BADGE_FONT }, group)
          .textContent = text;
        node("title", {}, group).textContent = `${text}. ${object.category}`;
        listen(group, object.id);
        badgeList.push({ group, x: at.x, y: at.y });
      }
      reset();
      return numbered;
    }

    function mark(id, name, on) {
      for (const element of svg.querySelectorAll(`[data-ann="${id}"]`)) element.classList.toggle(name, on);
    }

    function cycleOutline() {
      const next = SCHEMES[(SCHEMES.indexOf(svg.dataset.outline) + 1) % SCHEMES.length];
      svg.dataset.outline = next;
      return next;
    }

    function handleKey(event) {
      if (event.ctrlKey || event.metaKey || event.altKey) return false;
      const arrows = { ArrowLeft: [1, 0], ArrowRight: [-1, 0], ArrowUp: [0, 1], ArrowDown: [0, -1] };
      if (event.shiftKey && arrows[event.key]) {
        const [dx, dy] = arrows[event.key];
        panBy(dx * KEY_PAN, dy * KEY_PAN);
      } else if (event.key === "+" || event.key === "=") zoomBy(KEY_ZOOM);
      else if (event.key === "-" || event.key === "_") zoomBy(1 / KEY_ZOOM);
      else if (event.key === "0") reset();
      else return false;
      return true;
    }

    // -- pointer: wheel and pinch zoom, drag pans ------------------------------------------
    const pointers = new Map(); // pointerId -> {x, y}
    let press = null; // {x, y, dragging}

    svg.addEventListener("wheel", (event) => {
      event.preventDefault();
      const speed = event.ctrlKey ? 0.01 : 0.0015; // a touchpad pinch comes as a wheel with Ctrl
      const delta = event.deltaMode === 1 ? event.deltaY * 16 : event.deltaY;
      zoomBy(Math.exp(-delta * speed), event.clientX, event.clientY);
    }, { passive: false });

    svg.addEventListener("pointerdown", (event) => {
      if (event.button !== 0) return;
      pointers.set(event.pointerId, { x: event.clientX, y: event.clientY });
      if (pointers.size === 1) press = { x: event.clientX, y: event.clientY, dragging: false };
    });

    svg.addEventListener("pointermove", (event) => {
      const last = pointers.get(event.pointerId);
      if (!last) return;
      if (pointers.size === 2) {
        const [a, b] = [...pointers.values()];
        const other = a === last ? b : a;
        const before = Math.hypot(last.x - other.x, last.y - other.y);
        const after = Math.hypot(event.clientX - other.x, event.clientY - other.y);
        if (before > 0) zoomBy(after / before, (event.clientX + other.x) / 2, (event.clientY + other.y) / 2);
        if (press) press.dragging = true;
      } else if (press) {
        if (!press.dragging && Math.hypot(event.clientX - press.x, event.clientY - press.y) > DRAG_THRESHOLD) {
          press.dragging = true;
          svg.setPointerCapture(event.pointerId);
          svg.classList.add("dragging");
        }
        if (press.dragging) panBy(event.clientX - last.x, event.clientY - last.y);
      }
      pointers.set(event.pointerId, { x: event.clientX, y: event.clientY });
    });

    function release(event) {
      pointers.delete(event.pointerId);
      if (pointers.size === 0 && press) {
        suppressClick = press.dragging;
        press = null;
        svg.classList.remove("dragging");
        setTimeout(() => { suppressClick = false; }, 0);
      }
    }
    svg.addEventListener("pointerup", release);
    svg.addEventListener("pointercancel", release);
    svg.addEventListener("click", (event) => {
      if (suppressClick) {
        event.stopPropagation();
        suppressClick = false;
      }
    }, true);

    photo.addEventListener("load", () => {
      if (opts.onImage) opts.onImage(photo.getAttribute("href"));
    });
    new ResizeObserver(refreshSizes).observe(svg);

    function setOpacity(value) { svg.style.setProperty("--mask-opacity", String(clamp(value, 0, 1))); }
    function toggleSolo() { return svg.classList.toggle("solo"); }

    // the view tools of _overlay_stage.html (found by id); returns the two that keys also press
    function bindTools(byId) {
      const outline = byId("outline"), solo = byId("solo"), opacity = byId("opacity");
      const tools = {
        cycleOutline() { outline.title = `Outline colours: ${cycleOutline()} (O)`; },
        toggleSolo() { solo.setAttribute("aria-pressed", String(toggleSolo())); },
      };
      byId("zoom-in").addEventListener("click", () => zoomBy(KEY_ZOOM));
      byId("zoom-out").addEventListener("click", () => zoomBy(1 / KEY_ZOOM));
      byId("zoom-reset").addEventListener("click", reset);
      outline.addEventListener("click", tools.cycleOutline);
      solo.addEventListener("click", tools.toggleSolo);
      const readOpacity = () => setOpacity(Number(opacity.value) / 100);
      opacity.addEventListener("input", readOpacity);
      readOpacity();
      return tools;
    }

    return {
      show, clear, mark, zoomBy, panBy, reset, cycleOutline, handleKey, toImage, setOpacity, toggleSolo, bindTools,
      get scale() { return view.scale; },
    };
  }

  window.CocoOverlay = { create, node };
})();
