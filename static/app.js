// p2v sessions page: upload, capture, derive, follow progress, open the viewer, download.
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

function row(s) {
  const job = s.jobs.length ? s.jobs[s.jobs.length - 1] : null;
  const bar = el("progress", { max: "1", value: String(job ? job.progress : 0),
                               "data-session": s.id });
  const msg = el("span", { class: "message" }, job && job.state === "running" ? job.message : "");
  const actions = el("td", { class: "actions" });
  const busy = s.state === "deriving" || s.state === "capturing";
  if (s.kind === "capture") {
    // A multi-camera session: markerless capture first, derivation follows by itself.
    const capture = el("button", { type: "button", "data-action": "capture",
                                   onclick: () => startJob(s.id, "capture") }, "Capture");
    capture.disabled = busy;
    actions.append(capture);
  }
  if (s.kind !== "capture" || s.state === "derived" || s.state === "captured") {
    const derive = el("button", { type: "button", "data-action": "derive",
                                  onclick: () => startJob(s.id, "derive") }, "Derive");
    derive.disabled = busy;
    actions.append(derive);
  }
  if (s.has_vocabulary) {
    actions.append(el("a", { class: "button", href: withToken(s.viewer_url), target: "_blank",
                             "data-action": "viewer" }, "Open viewer"));
    actions.append(el("a", { class: "button secondary", "data-action": "download",
      href: withToken(`/api/sessions/${s.id}/vocabulary/download`) }, "Download"));
  }
  actions.append(el("button", { type: "button", class: "secondary",
                                onclick: () => remove(s.id) }, "Delete"));
  const state = el("span", { class: `state ${s.state}`, "data-state": s.state }, s.state);
  const stateCell = el("td", {}, state);
  if (s.error) stateCell.append(el("div", { class: "error" }, s.error));
  if (job && busy) follow(job.id);
  return el("tr", { "data-session": s.id }, el("td", {}, s.name),
            el("td", {}, s.inputs.join(", ")), stateCell, el("td", {}, bar, " ", msg), actions);
}

async function refresh() {
  const sessions = await api("/api/sessions");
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
