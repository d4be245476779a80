// The annotation page: draw every COCO mask over the image, toggle objects, submit with retries.
"use strict";

(function () {
  const app = document.getElementById("app");
  if (!app) return;
  const SVG = "http://www.w3.org/2000/svg";
  const csrf = document.querySelector('meta[name="csrf-token"]').content;
  const el = (id) => document.getElementById(id);
  const review = app.dataset.reviewTask
    ? { task: Number(app.dataset.reviewTask), image: Number(app.dataset.reviewImage) }
    : null;

  let job = null;
  let selected = new Set();
  let history = [];
  let focus = -1;
  let busy = false;

  function message(text) {
    el("message").textContent = text || "";
  }

  async function call(url, options, attempts) {
    // Submissions are idempotent on the server, so a timed-out request can be repeated safely.
    for (let attempt = 1; ; attempt++) {
      try {
        const response = await fetch(url, Object.assign({ credentials: "same-origin" }, options));
        if (response.status === 401) {
          window.location.href = "/login";
          throw new Error("login required");
        }
        const body = await response.json().catch(() => ({}));
        if (!response.ok) {
          // 5xx may be a passing failure; every 4xx is an answer that will not change on retry
          const error = new Error(body.error || response.statusText);
          error.status = response.status;
          if (response.status < 500) error.fatal = true;
          throw error;
        }
        return body;
      } catch (error) {
        if (error.fatal || attempt >= attempts) throw error;
        message("Connection problem, retrying…");
        await new Promise((resolve) => setTimeout(resolve, 500 * attempt));
      }
    }
  }

  function post(url, payload, attempts) {
    return call(url, {
      method: "POST",
      headers: { "Content-Type": "application/json", "X-CSRFToken": csrf },
      body: JSON.stringify(payload || {}),
    }, attempts);
  }

  function selectable() {
    return job ? job.objects.filter((o) => !o.crowd) : [];
  }

  function points(flat) {
    const out = [];
    for (let i = 0; i < flat.length; i += 2) out.push(flat[i] + "," + flat[i + 1]);
    return out.join(" ");
  }

  function area(object) {
    let total = 0;
    for (const flat of object.polygons) {
      let twice = 0;
      for (let i = 0; i < flat.length; i += 2) {
        const j = (i + 2) % flat.length;
        twice += flat[i] * flat[j + 1] - flat[j] * flat[i + 1];
      }
      total += Math.abs(twice) / 2;
    }
    return total;
  }

  function render() {
    const svg = el("canvas");
    const { width, height, id } = job.image;
    svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
    const photo = el("photo");
    photo.setAttribute("width", width);
    photo.setAttribute("height", height);
    photo.setAttribute("href", app.dataset.imageUrl + id);
    const shapes = el("shapes");
    const crowds = el("crowds");
    shapes.replaceChildren();
    crowds.replaceChildren();
    const list = el("object-list");
    list.replaceChildren();
    // largest first, so a small object lying on a big one stays on top and clickable
    const drawOrder = [...job.objects].sort((a, b) => area(b) - area(a));
    for (const object of drawOrder) {
      const group = document.createElementNS(SVG, "g");
      group.dataset.ann = object.id;
      group.setAttribute("class", object.crowd ? "crowd" : "object");
      for (const flat of object.polygons) {
        const polygon = document.createElementNS(SVG, "polygon");
        polygon.setAttribute("points", points(flat));
        group.appendChild(polygon);
      }
      const title = document.createElementNS(SVG, "title");
      title.textContent = object.crowd ? object.category + " (crowd, not selectable)" : object.category;
      group.appendChild(title);
      if (object.crowd) {
        crowds.appendChild(group);
        continue;
      }
      group.addEventListener("mouseenter", () => hover(object.id, true));
      group.addEventListener("mouseleave", () => hover(object.id, false));
      group.addEventListener("click", () => toggle(object.id));
      shapes.appendChild(group);
    }
    for (const object of selectable()) {
      const row = document.createElement("li");
      row.dataset.ann = object.id;
      row.textContent = object.category;
      row.addEventListener("mouseenter", () => hover(object.id, true));
      row.addEventListener("mouseleave", () => hover(object.id, false));
      row.addEventListener("click", () => toggle(object.id));
      list.appendChild(row);
    }
    el("task-name").textContent = `Task ${job.task.number}: ${job.task.name}`;
    el("task-prompt").textContent = job.task.prompt;
    el("mode").textContent = job.submitted ? "You finished this job before; changes replace your earlier choice." : "";
    paint();
  }

  function nodes(annId) {
    return document.querySelectorAll(`[data-ann="${annId}"]`);
  }

  function hover(annId, on) {
    for (const node of nodes(annId)) node.classList.toggle("hover", on);
  }

  function paint() {
    const objects = selectable();
    objects.forEach((object, index) => {
      for (const node of nodes(object.id)) {
        node.classList.toggle("selected", selected.has(object.id));
        node.classList.toggle("focus", index === focus);
      }
    });
    el("submit").disabled = busy || !job;
    el("none").disabled = busy || !job;
    el("undo").disabled = busy || history.length === 0;
  }

  function toggle(annId) {
    if (!job || busy) return;
    history.push(new Set(selected));
    if (selected.has(annId)) selected.delete(annId);
    else selected.add(annId);
    message("");
    paint();
  }

  function undo() {
    if (history.length === 0) return;
    selected = history.pop();
    paint();
  }

  function cycle(step) {
    const objects = selectable();
    if (objects.length === 0) return;
    focus = (focus + step + objects.length) % objects.length;
    paint();
  }

  function showProgress(progress) {
    if (!progress) return;
    const total = progress.done + progress.remaining;
    const fraction = total ? progress.done / total : 1;
    el("progress-fill").style.width = (100 * fraction).toFixed(1) + "%";
    el("progress-text").textContent = `${progress.done} done · ${progress.remaining} to go`;
  }

  function load(newJob) {
    job = newJob;
    selected = new Set(job.submitted ? job.submitted.selected : []);
    history = [];
    focus = -1;
    render();
    showProgress(job.progress);
  }

  async function next() {
    busy = true;
    paint();
    try {
      const body = await post(app.dataset.nextUrl, {}, 3);
      if (!body.job) {
        job = null;
        el("task-name").textContent = "All done";
        el("task-prompt").textContent = "There is no job left for you. Thank you!";
        el("shapes").replaceChildren();
        el("crowds").replaceChildren();
        el("object-list").replaceChildren();
        el("photo").removeAttribute("href");
        showProgress(body.progress);
      } else {
        load(body.job);
      }
    } catch (error) {
      message("Could not load the next job: " + error.message);
    } finally {
      busy = false;
      paint();
    }
  }

  async function submit(none) {
    if (!job || busy) return;
    if (!none && selected.size === 0) {
      message("Nothing selected. Press N (None suitable) if no object fits the task.");
      return;
    }
    busy = true;
    paint();
    const payload = { task: job.task.number, image_id: job.image.id, selected: none ? [] : [...selected], none: none };
    try {
      await post(app.dataset.submitUrl, payload, 4);
      message("Saved.");
      if (review) window.location.href = app.dataset.jobsUrl;
      else {
        busy = false;
        await next();
      }
    } catch (error) {
      message("Not saved: " + error.message);
      if (error.status === 409 && !review) {
        // the lease ran out and the image went to others: move on
        busy = false;
        await next();
        message("That image was completed by others while you were away; here is a new one.");
      }
    } finally {
      busy = false;
      paint();
    }
  }

  function togglePolicy() {
    const policy = el("policy");
    policy.hidden = !policy.hidden;
  }

  document.addEventListener("keydown", (event) => {
    if (event.target.closest("input, textarea, select")) return;
    const key = event.key;
    if ((event.ctrlKey || event.metaKey) && key.toLowerCase() === "z") undo();
    else if (event.ctrlKey || event.metaKey || event.altKey) return;
    else if (key === "ArrowRight" || key === "j") cycle(1);
    else if (key === "ArrowLeft" || key === "k") cycle(-1);
    else if (key === " " || key === "x") {
      const objects = selectable();
      if (focus >= 0 && focus < objects.length) toggle(objects[focus].id);
    } else if (key === "Enter") submit(false);
    else if (key === "n" || key === "N") submit(true);
    else if (key === "u" || key === "U") undo();
    else if (key === "p" || key === "P" || key === "?") togglePolicy();
    else return;
    event.preventDefault();
  });

  el("submit").addEventListener("click", () => submit(false));
  el("none").addEventListener("click", () => submit(true));
  el("undo").addEventListener("click", undo);
  el("policy-toggle").addEventListener("click", togglePolicy);

  if (review) {
    call(app.dataset.jobUrl + `${review.task}/${review.image}`, {}, 3)
      .then((body) => load(body.job))
      .catch((error) => message("Could not load the job: " + error.message));
  } else {
    next();
  }
})();
