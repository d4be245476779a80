// The annotation page: the job's masks (through overlay.js), the object list, choosing, submitting with
// retries, and the unsaved choice kept in the browser until the server has acknowledged it.
"use strict";

(function () {
  const app = document.getElementById("app");
  if (!app) return;
  const csrf = document.querySelector('meta[name="csrf-token"]').content;
  const el = (id) => document.getElementById(id);
  const review = app.dataset.reviewTask
    ? { task: Number(app.dataset.reviewTask), image: Number(app.dataset.reviewImage) }
    : null;
  const LIVING = new Set(["person", "animal"]); // COCO supercategories the policy rules out
  const DRAFT = "cocotasks:draft:"; // sessionStorage key prefix of an unsaved choice, per job

  let job = null;
  let objects = []; // the selectable objects, in list (badge number) order
  let selected = new Set();
  let history = [];
  let focus = -1;
  let busy = false;
  let askedNone = false; // N cleared a selection and waits for a second N
  let upcoming = null; // the picture of the job most likely next (the server's hint), fetched once this one shows
  let preloaded = null; // its Image, kept so the browser keeps it at hand

  const overlay = CocoOverlay.create(el("canvas"), {
    onHover: (id, on) => hover(id, on),
    onClick: (id) => toggle(id),
    onImage: () => { performance.mark("cocotasks:image"); preload(); },
    onView: (scale) => { el("zoom-level").textContent = Math.round(scale * 100) + " %"; },
  });

  function message(text, kind) {
    const box = el("message");
    box.textContent = text || "";
    box.className = "message" + (text && kind ? " " + kind : "");
  }

  // -- the unsaved choice, kept per job until the server acknowledged it ---------------------

  function draftKey() {
    return job ? `${DRAFT}${job.task.number}:${job.image.id}` : null;
  }

  function keepDraft(none) {
    if (!job) return;
    try {
      sessionStorage.setItem(draftKey(), JSON.stringify({ selected: [...selected], none: Boolean(none) }));
    } catch (error) {
      // storage full or disabled: the choice then lives only in this page
    }
  }

  function readDraft() {
    try {
      const draft = JSON.parse(sessionStorage.getItem(draftKey()) || "null");
      return draft && Array.isArray(draft.selected) ? draft : null;
    } catch (error) {
      return null;
    }
  }

  function dropDraft(key) {
    try {
      sessionStorage.removeItem(key);
    } catch (error) {
      // nothing kept, nothing to drop
    }
  }

  // -- talking to the server ------------------------------------------------------------

  function loginUrl(body) {
    const target = body && typeof body.login === "string" ? body.login : "";
    if (target.startsWith("/") && !target.startsWith("//")) return target;
    return app.dataset.loginUrl + "?next=" + encodeURIComponent(location.pathname + location.search);
  }

  async function call(url, options, attempts) {
    // Submissions are idempotent on the server, so a timed-out request can be repeated safely.
    for (let attempt = 1; ; attempt++) {
      try {
        const response = await fetch(url, Object.assign({ credentials: "same-origin" }, options));
        const body = await response.json().catch(() => ({}));
        if (response.status === 401) {
          // the session is gone: log in again and come back here; the choice waits in sessionStorage
          location.assign(loginUrl(body));
          const error = new Error("session expired, logging in again");
          error.fatal = true;
          throw error;
        }
        if (!response.ok) {
          // 503 says the database is down: the annotator retries. Other 5xx may pass; 4xx will not change.
          const error = new Error(body.error || response.statusText);
          error.status = response.status;
          if (response.status < 500 || response.status === 503) error.fatal = true;
          throw error;
        }
        return body;
      } catch (error) {
        if (error.fatal || attempt >= attempts) throw error;
        message("Connection problem, retrying…", "error");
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

  // -- drawing --------------------------------------------------------------------------

  function render() {
    objects = overlay.show(
      { url: app.dataset.imageUrl + job.image.id, width: job.image.width, height: job.image.height },
      job.objects,
    );
    const list = el("object-list");
    list.replaceChildren();
    objects.forEach((object, index) => {
      const row = document.createElement("li");
      row.dataset.ann = object.id;
      const number = document.createElement("span");
      number.className = "num";
      number.textContent = String(index + 1);
      row.append(number, object.category);
      row.addEventListener("mouseenter", () => hover(object.id, true));
      row.addEventListener("mouseleave", () => hover(object.id, false));
      row.addEventListener("click", () => toggle(object.id));
      list.appendChild(row);
    });
    el("task-name").textContent = `Task ${job.task.number}: ${job.task.name}`;
    el("task-prompt").textContent = job.task.prompt;
    el("mode").textContent = job.submitted ? "You finished this job before; changes replace your earlier choice." : "";
    paint();
  }

  function rows(annId) {
    return el("object-list").querySelectorAll(`[data-ann="${annId}"]`);
  }

  function hover(annId, on) {
    overlay.mark(annId, "hover", on);
    for (const row of rows(annId)) row.classList.toggle("hover", on);
  }

  function paint() {
    objects.forEach((object, index) => {
      const isSelected = selected.has(object.id);
      overlay.mark(object.id, "selected", isSelected);
      overlay.mark(object.id, "focus", index === focus);
      for (const row of rows(object.id)) {
        row.classList.toggle("selected", isSelected);
        row.classList.toggle("focus", index === focus);
        row.setAttribute("aria-selected", String(isSelected));
      }
    });
    warn();
    el("submit").disabled = busy || !job;
    el("none").disabled = busy || !job;
    el("undo").disabled = busy || history.length === 0;
  }

  function warn() {
    // the policy's rule, said when it matters; submitting stays possible
    const living = objects
      .map((object, index) => ({ object, number: index + 1 }))
      .filter(({ object }) => selected.has(object.id) && LIVING.has(object.supercategory));
    const box = el("warning");
    box.hidden = living.length === 0;
    if (box.hidden) return;
    const names = living.map(({ object, number }) => `${number} (${object.category})`).join(", ");
    box.textContent = `The policy says: never people or animals, and not clothes someone is wearing. ` +
      `You chose ${names}. Submit anyway if you are sure; your choice is recorded as given.`;
  }

  // -- choosing -------------------------------------------------------------------------

  function change(next) {
    history.push(new Set(selected));
    selected = next;
    askedNone = false;
    keepDraft(false);
    message("");
    paint();
  }

  function toggle(annId) {
    if (!job || busy) return;
    const next = new Set(selected);
    if (next.has(annId)) next.delete(annId);
    else next.add(annId);
    change(next);
  }

  function undo() {
    if (history.length === 0 || busy) return;
    selected = history.pop();
    askedNone = false;
    keepDraft(false);
    message("");
    paint();
  }

  function cycle(step) {
    if (objects.length === 0) return;
    const n = objects.length;
    focus = focus < 0 ? (step > 0 ? 0 : n - 1) : (focus + step + n) % n;
    paint();
    const row = rows(objects[focus].id)[0];
    if (row) row.scrollIntoView({ block: "nearest" });
  }

  function showProgress(progress) {
    if (!progress) return;
    const total = progress.done + progress.remaining;
    const fraction = total ? progress.done / total : 1;
    el("progress-fill").style.width = (100 * fraction).toFixed(1) + "%";
    el("progress-text").textContent = `${progress.done} done · ${progress.remaining} to go`;
  }

  function preload() {
    if (!upcoming) return;
    preloaded = new Image();
    preloaded.src = upcoming;
    upcoming = null;
  }

  function load(newJob) {
    job = newJob;
    upcoming = job.next_image || null;
    selected = new Set(job.submitted ? job.submitted.selected : []);
    history = [];
    focus = -1;
    askedNone = false;
    message("");
    render();
    showProgress(job.progress);
    const draft = readDraft();
    if (draft) {
      const known = new Set(objects.map((o) => o.id));
      selected = new Set(draft.selected.filter((id) => known.has(id)));
      message(draft.none
        ? "Your unsaved choice “None suitable” is back; press N to send it."
        : "Your unsaved choice is back; press Enter to send it.", "ask");
      paint();
    }
  }

  function finished(progress) {
    job = null;
    objects = [];
    overlay.clear();
    el("task-name").textContent = "All done";
    el("task-prompt").textContent = "There is no job left for you. Thank you!";
    el("object-list").replaceChildren();
    el("warning").hidden = true;
    showProgress(progress);
  }

  async function next() {
    busy = true;
    paint();
    try {
      const body = await post(app.dataset.nextUrl, {}, 3);
      if (body.job) load(body.job);
      else finished(body.progress);
    } catch (error) {
      message("Could not load the next job: " + error.message, "error");
    } finally {
      busy = false;
      paint();
    }
  }

  function none() {
    if (!job || busy) return;
    if (selected.size > 0 && !askedNone) {
      const count = selected.size;
      change(new Set());
      askedNone = true;
      message(`${count} chosen object${count === 1 ? "" : "s"} cleared. Press N again to submit “None suitable”, ` +
        `or U to undo.`, "ask");
      return;
    }
    submit(true);
  }

  async function submit(isNone) {
    if (!job || busy) return;
    if (!isNone && selected.size === 0) {
      message("Nothing selected. Press N (None suitable) if no object fits the task.", "error");
      return;
    }
    busy = true;
    paint();
    const key = draftKey();
    keepDraft(isNone);
    const payload = { task: job.task.number, image_id: job.image.id, selected: isNone ? [] : [...selected], none: isNone };
    try {
      // outside review, the answer brings the next job too (one request a job)
      const answer = await post(app.dataset.submitUrl, review ? payload : { ...payload, next: true }, 4);
      dropDraft(key);
      if (review) location.assign(app.dataset.jobsUrl);
      else if (!("job" in answer)) {
        // saved, but the next job could not be leased with it: ask for it on its own
        message("Saved.", "ok");
        busy = false;
        await next();
      } else {
        if (answer.job) load(answer.job);
        else finished(answer.progress);
        // said on the next job until the first choice there (unless that job has a message of its own)
        if (!el("message").textContent) message("Saved.", "ok");
      }
    } catch (error) {
      if (error.status === 503) {
        message("Not saved: the database is unavailable. Your choice is kept in this browser; " +
          `press ${isNone ? "N" : "Enter"} to try again.`, "error");
      } else message("Not saved: " + error.message, "error");
      if (error.status === 409 && !review) {
        // the lease ran out and the image went to others: move on
        dropDraft(key);
        busy = false;
        await next();
        message("That image was completed by others while you were away; here is a new one.", "error");
      }
    } finally {
      busy = false;
      paint();
    }
  }

  // -- policy, view controls, keys -------------------------------------------------------

  function togglePolicy() {
    const dialog = el("policy");
    if (dialog.open) dialog.close();
    else dialog.showModal();
  }

  const tools = overlay.bindTools(el);

  document.addEventListener("keydown", (event) => {
    const dialog = el("policy");
    if (dialog.open) {
      if (["p", "P", "?"].includes(event.key)) {
        dialog.close();
        event.preventDefault();
      }
      return; // Escape closes it natively
    }
    if (event.target.closest("input:not([type=range]), textarea, select")) return;
    const key = event.key;
    if (event.target.matches("input[type=range]") && key.startsWith("Arrow")) return;
    if ((event.ctrlKey || event.metaKey) && key.toLowerCase() === "z") undo();
    else if (overlay.handleKey(event)) {
      // zoom and pan keys
    } else if (event.ctrlKey || event.metaKey || event.altKey) return;
    else if (key === "ArrowRight" || key === "j" || key === "J") cycle(1);
    else if (key === "ArrowLeft" || key === "k" || key === "K") cycle(-1);
    else if (key === " " || key === "x" || key === "X") {
      if (focus >= 0 && focus < objects.length) toggle(objects[focus].id);
    } else if (key === "Enter") submit(false);
    else if (key === "n" || key === "N") none();
    else if (key === "u" || key === "U") undo();
    else if (key === "p" || key === "P" || key === "?") togglePolicy();
    else if (key === "o" || key === "O") tools.cycleOutline();
    else if (key === "h" || key === "H") tools.toggleSolo();
    else return;
    event.preventDefault();
  });

  el("submit").addEventListener("click", () => submit(false));
  el("none").addEventListener("click", none);
  el("undo").addEventListener("click", undo);
  el("policy-toggle").addEventListener("click", togglePolicy);
  if (app.dataset.showPolicy) el("policy").showModal();

  if (review) {
    call(app.dataset.jobUrl + `${review.task}/${review.image}`, {}, 3)
      .then((body) => load(body.job))
      .catch((error) => message("Could not load the job: " + error.message, "error"));
  } else {
    next();
  }
})();
