// p2v sessions page: upload, capture, derive, follow progress, open the viewer, synthesise,
// download (the vocabulary, its labels, the motion and the synthesised motions).
"use strict";

const token = new URLSearchParams(location.search).get("token") ||
  localStorage.getItem("p2v-token") || "";
if (token) localStorage.setItem("p2v-token", token);
const auth = token ? { Authorization: `Bearer ${token}` } : {};
const withToken = (url) => token ? `${url}${url.includes("?") ? "&" : "?"}token=${encodeURIComponent(token)}` : url;
const streams = new Map();  // job id -> EventSource

async function api(path, options = {}) {
  const res = await fetch(path, { ...options, headers: { ...auth, ...(options.headers || {}) } });
  if (!res.ok) {
    let detail = res.statusText;
    try { detail = (await res.json()).detail; } catch (e) { /* not JSON */ }
    throw new Error(detail);
  }
  return res.status === 204 ? null : res.json();
}

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k.startsWith("on")) e.addEventListener(k.slice(2), v); else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}

const openLists = new Set();  // sessions whose list of synthesised motions is open
let shown = "";  // the sessions as last drawn: unchanged, the table is left alone

function fmt(x, digits) { return String(Number(x.toFixed(digits))); }

function link(url, text, kind) {
  return el("a", { class: "button secondary small", href: withToken(url), download: "",
                   "data-download": kind }, text);
}

const vocabularies = new Map();  // session id -> [version key, promise of its vocabulary]

function vocabularyOf(s) {
  // Fetched once per derivation (the job list changes when it is derived again).
  const key = JSON.stringify(s.jobs.map((j) => [j.id, j.state]));
  const hit = vocabularies.get(s.id);
  if (hit && hit[0] === key) return hit[1];
  const p = api(`/api/sessions/${s.id}/vocabulary`);
  vocabularies.set(s.id, [key, p]);
  return p;
}

const colour = (b) => b < 0 ? "#d6dae3" : `hsl(${(b * 137.5) % 360} 55% 55%)`;

function timeline(s, m, index) {
  // One motion of a collection as a strip, each segment coloured by its behaviour; the
  // strips' lengths are in proportion to the motions' durations.
  const longest = Math.max(...s.motions.map((x) => x.duration));
  const strip = el("div", { class: "timeline", "data-timeline": m.name,
                            title: `${m.name}: ${m.frames} frames`,
                            style: `width:${100 * m.duration / longest}%` });
  if (!s.has_vocabulary) return strip;
  vocabularyOf(s).then((v) => {
    const segs = v.segments.filter((g) => g.file === index);
    strip.replaceChildren(...segs.map((g) => el("span", {
      class: "segment", "data-behavior": String(g.behavior),
      title: `segment ${g.id}: frames ${g.file_start}–${g.file_end} · P${g.primitive} · ` +
             `B${g.behavior}`,
      style: `left:${100 * g.file_start / m.frames}%;` +
             `width:${100 * (g.file_end - g.file_start) / m.frames}%;` +
             `background:${colour(g.behavior)}` })));
  }).catch(() => { /* the session's own row says what is wrong */ });
  return strip;
}

function describeMotions(s, cell) {
  // A collection: its motions as a list, each with its timeline and its labels.
  const list = el("ol", { class: "motions", "data-field": "motions" });
  s.motions.forEach((m, i) => {
    const labels = s.downloads && s.downloads.labels ?
      link(`${s.downloads.labels}?file=${encodeURIComponent(m.name)}`, "Labels",
           "labels-file") : "";
    list.append(el("li", { "data-motion": m.name },
      el("div", { class: "motion-head" }, el("span", { class: "motion-name" }, m.name),
         el("span", { class: "facts" },
            ` ${fmt(m.duration, 1)} s · ${m.frames} frames · ${fmt(m.fps, 2)} fps `), labels),
      timeline(s, m, i)));
  });
  cell.append(list);
  for (const note of s.notes || []) cell.append(el("div", { class: "hint" }, note));
}

function describeMotion(s) {
  const cell = el("td", { class: "motion" });
  cell.append(el("div", { class: "inputs" }, s.inputs.join(", ")));
  if (s.frames != null) {
    const many = s.motions && s.motions.length > 1;
    cell.append(el("div", { class: "facts", "data-field": "motion" },
      (many ? `${s.motions.length} motions · ` : "") +
      `${fmt(s.duration, 1)} s · ${s.frames} frames · ${fmt(s.fps, 2)} fps`));
    if (many) describeMotions(s, cell);
  } else if (s.kind === "capture") {
    cell.append(el("div", { class: "facts" }, "multi-camera session, not captured yet"));
  }
  return cell;
}

function describeVocabulary(s) {
  if (s.primitives == null) return el("td", { class: "facts" }, "—");
  return el("td", { class: "facts", "data-field": "vocabulary" },
    `${s.primitives} primitive${s.primitives === 1 ? "" : "s"} · ` +
    `${s.behaviors} behaviour${s.behaviors === 1 ? "" : "s"}`);
}

function row(s) {
  const job = s.jobs.length ? s.jobs[s.jobs.length - 1] : null;
  const busy = s.state === "deriving" || s.state === "capturing" ||
    (job !== null && (job.state === "queued" || job.state === "running"));
  const stateCell = el("td", { class: "state-cell" },
    el("span", { class: `state ${s.state}`, "data-state": s.state }, s.state));
  if (busy) {  // a progress bar only while something runs
    stateCell.append(el("div", { class: "progress" },
      el("progress", { max: "1", value: String(job ? job.progress : 0), "data-session": s.id }),
      " ", el("span", { class: "message" }, job ? job.message || "" : "")));
  }
  if (s.error) stateCell.append(el("div", { class: "error", "data-field": "error" }, s.error));
  if (s.hint) stateCell.append(el("div", { class: "hint", "data-field": "hint" }, s.hint));

  const actions = el("div", { class: "buttons" });
  if (s.kind === "capture") {
    // A multi-camera session: markerless capture first, derivation follows by itself.
    const capture = el("button", { type: "button", "data-action": "capture",
                                   onclick: () => startJob(s.id, "capture") },
                       s.has_motion ? "Capture again" : "Capture");
    capture.disabled = busy;
    actions.append(capture);
  }
  if (s.has_motion) {  // uploaded or captured: derive again, also after a failure
    const derive = el("button", { type: "button", "data-action": "derive",
                                  onclick: () => startJob(s.id, "derive") }, "Derive");
    derive.disabled = busy;
    actions.append(derive);
  }
  if (s.has_vocabulary || s.has_capture) {
    actions.append(el("a", { class: "button", href: withToken(s.viewer_url), target: "_blank",
                             "data-action": "viewer" }, "Open viewer"));
  }
  actions.append(el("button", { type: "button", class: "secondary",
                                onclick: () => remove(s.id) }, "Delete"));

  const d = s.downloads || {};
  const files = el("div", { class: "buttons" });
  if (d.vocabulary) {
    // The .npz is the whole vocabulary: the one file p2v synthesize/predict/classify read.
    const voc = link(d.vocabulary, "Vocabulary", "vocabulary");
    voc.setAttribute("data-action", "download");
    voc.title = "the whole vocabulary in one .npz: p2v synthesize, predict and classify read it";
    files.append(voc, link(d.vocabulary_json, "JSON", "vocabulary_json"),
                 link(d.labels, "Labels CSV", "labels"));
  }
  if (d.motion) {
    files.append(link(d.motion, s.kind === "capture" ? "Captured BVH" : "Motion BVH", "motion"));
  }
  if (s.has_vocabulary || s.synthesized > 0) files.append(synthesized(s));
  if (job && busy) follow(job.id);
  return el("tr", { "data-session": s.id },
            el("td", {}, el("div", { class: "name" }, s.name),
               el("div", { class: "facts" }, new Date(s.created * 1000).toLocaleString())),
            describeMotion(s), describeVocabulary(s), stateCell,
            el("td", { class: "actions" }, actions), el("td", { class: "downloads" }, files));
}

function synthesized(s) {
  const list = el("ul", { class: "synthesized" });
  const form = el("form", { class: "synthesize" });
  const details = el("details", { "data-list": "synthesized" },
                     el("summary", {}, `Synthesised (${s.synthesized})`), form, list);
  details.addEventListener("toggle", () => {
    if (!details.open) { openLists.delete(s.id); return; }
    openLists.add(s.id);
    fillSynthesized(s, form, list);
  });
  if (openLists.has(s.id)) details.open = true;  // kept open across redraws
  return details;
}

async function fillSynthesized(s, form, list) {
  try {
    const [items, vocab] = await Promise.all([
      api(`/api/sessions/${s.id}/synthesized`),
      s.has_vocabulary ? api(`/api/sessions/${s.id}/vocabulary`) : null]);
    list.replaceChildren(...items.map((it) => el("li", {},
      el("a", { href: withToken(it.download), download: "", "data-download": "synthesized" },
         it.label != null ? `${it.primitive != null ? "P" + it.primitive : "B" + it.behavior} ` +
                            `${it.label}` : it.name),
      el("span", { class: "facts" }, it.frames != null ? ` ${it.frames} frames` : ""))));
    if (!items.length) list.append(el("li", { class: "facts" }, "none yet"));
    if (vocab) {
      const choice = el("select", { name: "what", "aria-label": "what to synthesise" });
      for (const p of vocab.primitives) {
        choice.append(el("option", { value: `primitive:${p.id}` }, `P${p.id} ${p.name}`));
      }
      for (const b of vocab.behaviors) {
        choice.append(el("option", { value: `behavior:${b.id}` }, `B${b.id} ${b.name}`));
      }
      const go = el("button", { type: "submit", class: "small", "data-action": "synthesize" },
                    "Synthesize");
      form.replaceChildren(choice, go);
      form.onsubmit = async (ev) => {
        ev.preventDefault();
        const [kind, id] = choice.value.split(":");
        go.disabled = true;
        try {
          await api(`/api/sessions/${s.id}/synthesize`, {
            method: "POST", headers: { "Content-Type": "application/json" },
            body: JSON.stringify({ [kind]: Number(id) }) });
          await refresh();
        } catch (e) { alert(e.message); go.disabled = false; }
      };
    }
  } catch (e) {
    list.replaceChildren(el("li", { class: "error" }, e.message));
  }
}

async function refresh() {
  const sessions = await api("/api/sessions");
  const text = JSON.stringify(sessions);
  if (text === shown) return;  // redrawing would close menus and reset choices
  shown = text;
  const body = document.querySelector("#sessions tbody");
  body.replaceChildren(...sessions.map(row));
  document.getElementById("empty").hidden = sessions.length > 0;
}

function follow(jobId) {
  if (streams.has(jobId)) return;
  const es = new EventSource(withToken(`/api/jobs/${jobId}/events`));
  streams.set(jobId, es);
  es.onmessage = (ev) => {
    const job = JSON.parse(ev.data);
    const bar = document.querySelector(`progress[data-session="${job.session}"]`);
    if (bar) {
      bar.value = job.progress;
      bar.parentElement.querySelector(".message").textContent = job.message || "";
    }
    if (job.state === "done" || job.state === "failed") {
      es.close(); streams.delete(jobId); refresh();
    }
  };
  es.onerror = () => { es.close(); streams.delete(jobId); setTimeout(refresh, 1000); };
}

async function startJob(id, kind) {
  try {
    const { job_id } = await api(`/api/sessions/${id}/${kind}`, { method: "POST" });
    await refresh();
    follow(job_id);
  } catch (e) { alert(e.message); }
}

async function remove(id) {
  if (!confirm("Delete this session and its vocabulary?")) return;
  try { await api(`/api/sessions/${id}`, { method: "DELETE" }); } catch (e) { alert(e.message); }
  refresh();
}

document.getElementById("upload-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  const files = document.getElementById("files").files;
  const form = new FormData();
  for (const f of files) form.append("files", f, f.name);
  const name = document.getElementById("name").value;
  if (name) form.append("name", name);
  const bar = document.getElementById("upload-progress");
  const status = document.getElementById("upload-status");
  const button = document.getElementById("upload-button");
  const xhr = new XMLHttpRequest();  // fetch has no upload progress
  xhr.open("POST", "/api/sessions");
  if (token) xhr.setRequestHeader("Authorization", `Bearer ${token}`);
  xhr.upload.onprogress = (e) => { if (e.lengthComputable) bar.value = e.loaded / e.total; };
  xhr.onload = () => {
    button.disabled = false; bar.hidden = true;
    if (xhr.status === 201) {
      status.textContent = "Uploaded.";
      document.getElementById("upload-form").reset();
    } else {
      let detail = xhr.statusText;
      try { detail = JSON.parse(xhr.responseText).detail; } catch (e) { /* keep */ }
      status.textContent = `Refused: ${detail}`;
    }
    refresh();
  };
  xhr.onerror = () => { button.disabled = false; status.textContent = "Upload failed."; };
  button.disabled = true; bar.hidden = false; bar.value = 0; status.textContent = "Uploading…";
  xhr.send(form);
});

refresh();
setInterval(() => { if (!streams.size) refresh(); }, 5000);
