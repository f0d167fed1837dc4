/*
 * kfsem operator's console: one page, plain JavaScript, no libraries, nothing fetched but the
 * service's own API. It walks an operator through learning a task, answering the model's
 * questions, reproducing the task in a scene (with a small 3-D view of our own) and, when a scene
 * has no grouping, reading why and what would help.
 *
 * Files are sent to the service as the exact text read from disk, never re-serialised from a
 * JSON.parse: the service's checks then see what the file says (a key written twice, 1.0 where an
 * integer is wanted, a large integer id), and its messages point at the file's own lines.
 */
"use strict";

(function () {
  const TOKEN_KEY = "kfsem-console-token";
  // Above this many objects the 3-D view names only the chosen ones.
  const MAX_ID_LABELS = 60;

  // ------------------------------------------------------------------ state

  const state = {
    token: null,
    model: null,            // {name, version}: what steps 2-4 work with
    demos: null,            // {fileName, text}
    scene: null,            // {fileName, text, doc}: doc is JSON.parse(text), for drawing only
    solution: null,         // the last solve response's solution
    alternatives: [],       // groupings listed for the scene
    alternativesNext: null, // offset of the next page of groupings, or null
    shownAlternative: -1,   // index in alternatives shown in the view, -1 for the chosen one
    skipped: new Set(),     // questions skipped (their identity), hidden client-side
    sceneRun: 0,            // counts solves, so that an older solve's late answers are dropped
    busy: 0,
  };

  const $ = (id) => document.getElementById(id);

  function el(tag, attrs, ...children) {
    const node = document.createElement(tag);
    for (const [key, value] of Object.entries(attrs || {})) {
      if (value === undefined || value === null || value === false) continue;
      if (key === "class") node.className = value;
      else if (key === "text") node.textContent = value;
      else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
      else if (key.startsWith("data-") || key.startsWith("aria-") || key === "title" || key === "type") {
        node.setAttribute(key, value);
      } else node[key] = value;
    }
    for (const child of children) {
      if (child === null || child === undefined || child === false) continue;
      node.append(child instanceof Node ? child : document.createTextNode(String(child)));
    }
    return node;
  }

  // ------------------------------------------------------------------ talking to the service

  /** An error the service (or the console itself) reports, with the service's fields. */
  class ApiError extends Error {
    constructor(message, { status = 0, type = "console", place = null } = {}) {
      super(message);
      this.status = status;
      this.type = type;
      this.place = place;
    }
  }

  // The API lives next to the page (the service serves the page at its root).
  const apiRoot = new URL(".", window.location.href);

  /**
   * Call the service. `text` is sent verbatim (a file's content); `json` is serialised.
   * Resolves to the parsed JSON body (with `asText`, to {text, data}: the body's text too);
   * rejects with an ApiError carrying the service's {"error": {type, message, place}} for any
   * non-2xx answer.
   */
  async function api(method, path, { query = null, text = null, json = undefined, asText = false } = {}) {
    const url = new URL(path.replace(/^\//, ""), apiRoot);
    for (const [key, value] of Object.entries(query || {})) {
      if (value !== null && value !== undefined && value !== "") url.searchParams.set(key, String(value));
    }
    const headers = { Accept: "application/json" };
    if (state.token) headers.Authorization = `Bearer ${state.token}`;
    let body;
    if (text !== null) body = text;
    else if (json !== undefined) body = JSON.stringify(json);
    if (body !== undefined) headers["Content-Type"] = "application/json; charset=utf-8";

    setBusy(+1);
    let response;
    try {
      response = await fetch(url, { method, headers, body, cache: "no-store" });
    } catch (err) {
      throw new ApiError(`The service cannot be reached (${err.message}). Is it running?`,
        { type: "network" });
    } finally {
      setBusy(-1);
    }
    const raw = await response.text();
    let data = null;
    try {
      data = raw ? JSON.parse(raw) : null;
    } catch (err) {
      data = null;
    }
    if (!response.ok) {
      const error = data && data.error ? data.error : {};
      if (response.status === 401) askForToken(error.message);
      throw new ApiError(error.message || `The service answered ${response.status} ${response.statusText}.`,
        { status: response.status, type: error.type || "http", place: error.place || null });
    }
    if (data === null) throw new ApiError(`The service's answer to ${path} is not JSON.`);
    return asText ? { text: raw, data } : data;
  }

  function setBusy(delta) {
    state.busy += delta;
    $("busy").hidden = state.busy <= 0;
  }

  // ------------------------------------------------------------------ errors

  function showError(err) {
    const box = $("error");
    const message = err instanceof Error ? err.message : String(err);
    $("error-message").textContent = message;
    const detail = $("error-detail");
    detail.replaceChildren();
    if (err instanceof ApiError) {
      const bits = [];
      if (err.status) bits.push(`HTTP ${err.status}`);
      if (err.type && err.type !== "console") bits.push(err.type);
      if (bits.length) detail.append(el("span", { text: bits.join(" · ") }));
      const place = placeText(err.place);
      if (place) detail.append(" — where: ", el("code", { "data-testid": "error-place", text: place }));
    }
    box.hidden = false;
    box.scrollIntoView({ block: "nearest" });
  }

  /** The "place" object of an error, as "file: scene.json, object_id: O2". */
  function placeText(place) {
    if (!place || typeof place !== "object") return "";
    return Object.entries(place)
      .filter(([, value]) => value !== null && value !== undefined && value !== "" &&
        !(Array.isArray(value) && value.length === 0))
      // "parts" is a path into the document (["objects", "1", "pose"]): written as one.
      .map(([key, value]) => `${key}: ${Array.isArray(value) ? value.join("/") : value}`)
      .join(", ");
  }

  function clearError() {
    $("error").hidden = true;
    $("error-message").textContent = "";
    $("error-detail").replaceChildren();
  }

  /**
   * Run one operator action: clear the old message, disable the button while it runs, and show
   * whatever goes wrong. Errors never escape (an unhandled rejection would say nothing).
   */
  async function action(button, work) {
    clearError();
    if (button) button.disabled = true;
    try {
      await work();
    } catch (err) {
      showError(err);
    } finally {
      if (button) button.disabled = false;
    }
  }

  // ------------------------------------------------------------------ token

  function loadToken() {
    // A ?token=... in the address is taken once, kept for this tab only, and removed from the
    // address bar so that it is not left in the history or on a screenshot.
    const params = new URLSearchParams(window.location.search);
    if (params.has("token")) {
      const token = params.get("token").trim();
      if (token) sessionStorage.setItem(TOKEN_KEY, token);
      params.delete("token");
      const rest = params.toString();
      history.replaceState(null, "", window.location.pathname + (rest ? `?${rest}` : "") + window.location.hash);
    }
    state.token = sessionStorage.getItem(TOKEN_KEY);
  }

  function askForToken(message) {
    sessionStorage.removeItem(TOKEN_KEY);  // a refused token is of no use on the next load
    $("token-panel").hidden = false;
    $("token-reason").textContent = state.token
      ? `The service refused the token given${message ? `: ${message}` : ""}. Enter the right one.`
      : "This service needs an access token. Ask the person who runs it.";
    $("token-input").focus();
  }

  async function saveToken(event) {
    event.preventDefault();
    const token = $("token-input").value.trim();
    await action($("token-save"), async () => {
      if (!token) throw new ApiError("Enter the token first.");
      state.token = token;
      sessionStorage.setItem(TOKEN_KEY, token);
      $("token-input").value = "";
      await start();
    });
  }

  // ------------------------------------------------------------------ health and models

  async function start() {
    const health = $("health");
    try {
      const data = await api("GET", "api/health");
      $("token-panel").hidden = true;
      health.className = "health ok";
      const workers = data.workers === 1 ? "1 worker" : `${data.workers} workers`;
      health.textContent = `service ${data.status}, version ${data.version}, ${workers}`;
    } catch (err) {
      health.className = "health down";
      health.textContent = err.status === 401 ? "service needs a token" : "service not reachable";
      // Without a token a 401 only opens the token panel; a token refused is an error too.
      if (err.status !== 401 || state.token) throw err;
      return;  // start() runs again once a token is given
    }
    await refreshModels();
  }

  /** Fill the model picker from GET /api/models; keep the current choice when it still exists. */
  async function refreshModels() {
    const data = await api("GET", "api/models");
    const select = $("model-select");
    const previous = state.model ? state.model.name : select.value;
    select.replaceChildren();
    const models = data.models || [];
    if (!models.length) select.append(el("option", { value: "", text: "no model learned yet" }));
    for (const model of models) {
      select.append(el("option", { value: model.name, text: `${model.name} (${model.versions.length} `
        + `version${model.versions.length === 1 ? "" : "s"})` }));
    }
    select.dataset.models = JSON.stringify(models);
    if (models.some((m) => m.name === previous)) select.value = previous;
    fillVersions();
  }

  function fillVersions() {
    const select = $("model-select");
    const models = JSON.parse(select.dataset.models || "[]");
    const model = models.find((m) => m.name === select.value);
    const versions = $("version-select");
    versions.replaceChildren();
    if (!model) return;
    const newest = Math.max(...model.versions);
    for (const v of [...model.versions].sort((a, b) => b - a)) {
      versions.append(el("option", { value: String(v), text: v === newest ? `${v} (newest)` : String(v) }));
    }
    if (state.model && state.model.name === model.name && model.versions.includes(state.model.version)) {
      versions.value = String(state.model.version);
    }
  }

  /** Make (name, version) the model that steps 2-4 use, and show it everywhere. */
  function setModel(name, version) {
    state.model = { name, version: Number(version) };
    $("current-model").textContent = name;
    $("current-version").textContent = String(version);
    $("current-version-wrap").hidden = false;
    if (!$("model-name").value) $("model-name").value = name;
  }

  async function useChosenModel() {
    const name = $("model-select").value;
    const version = $("version-select").value;
    if (!name || !version) throw new ApiError("No model to use yet: learn one first (step 1).");
    setModel(name, version);
    const data = await api("GET", `api/models/${encodeURIComponent(name)}/report`, { query: { version } });
    showReport(data.report, data.name, data.version);
    $("learn-result").hidden = true;
    await afterModelChange();
  }

  /** Questions, and a scene already solved, belong to one version: refresh them. */
  async function afterModelChange() {
    await loadQuestions();
    if (state.scene && state.solution) await solveScene();
  }

  // ------------------------------------------------------------------ step 1: learn

  /**
   * Read a chosen file as text and hand it to `keep` at once (so that Learn or Solve can still
   * send it and show the service's own message about it), then check it with POST /api/validate.
   */
  async function readFile(input, summary, expectedFormat, keep) {
    const file = input.files && input.files[0];
    summary.textContent = "";
    summary.className = "summary";
    if (!file) return;
    const text = await file.text();
    let doc = null;
    try {
      doc = JSON.parse(text);
    } catch (err) {
      doc = null;  // the service words the syntax error, with line and column
    }
    keep({ fileName: file.name, text, doc });
    let checked;
    try {
      checked = await api("POST", "api/validate", { text });
    } catch (err) {
      summary.textContent = `${file.name}: not valid (see the message above)`;
      throw err;
    }
    if (checked.format && checked.format !== expectedFormat) {
      summary.textContent = `${file.name}: a ${checked.format} file`;
      throw new ApiError(`${file.name} is a ${checked.format} file; a ${expectedFormat} file is needed here.`);
    }
    const detail = checked.summary ? ` (${summaryText(checked.summary)})` : "";
    summary.textContent = `${file.name}: valid ${checked.format}${detail}`;
    summary.className = "summary good";
  }

  function summaryText(summary) {
    if (typeof summary === "string") return summary;
    if (summary && typeof summary === "object") {
      return Object.entries(summary).map(([k, v]) => `${k}: ${typeof v === "object" ? JSON.stringify(v) : v}`)
        .join(", ");
    }
    return String(summary);
  }

  async function chooseDemos() {
    state.demos = null;
    await readFile($("demos-file"), $("demos-summary"), "kfsem.demonstrations/1", (read) => {
      state.demos = read;
    });
  }

  async function learn() {
    if (!state.demos) throw new ApiError("Choose a demonstrations file first.");
    const name = $("model-name").value.trim();
    if (!name) throw new ApiError("Give the model a name first.");
    const query = $("learn-paper").checked ? { paper: "true" } : null;
    const data = await api("POST", `api/models/${encodeURIComponent(name)}/learn`,
      { query, text: state.demos.text });
    setModel(data.name, data.version);
    $("learn-name").textContent = data.name;
    $("learn-version").textContent = String(data.version);
    $("learn-result").hidden = false;
    showReport(data.report, data.name, data.version, data.doubtful);
    await refreshModels();
    await afterModelChange();
  }

  // What the learning report's fields are called for an operator; unknown fields are shown too.
  const REPORT_LABELS = {
    demonstrations: "Demonstrations learned from",
    doubtful: "Constraints that could be chance",
    warnings: "Warnings",
    suggestions: "To check",
    support: "Support of each constraint (demonstrations that showed it)",
    lines: "Summary",
    text: "Summary",
  };

  /** The learning report, readably: counts first, then warnings, doubts and suggestions. */
  function showReport(report, name, version, doubtfulList) {
    const body = $("report-body");
    body.replaceChildren();
    $("report-of").textContent = `(${name}, version ${version})`;
    $("report").hidden = false;
    if (!report || typeof report !== "object") {
      body.append(el("p", { text: String(report) }));
      return;
    }
    const shown = new Set();
    const total = report.demonstrations;
    const facts = el("dl", { "data-testid": "report-facts" });
    if (total !== undefined) {
      facts.append(el("dt", { text: REPORT_LABELS.demonstrations }), el("dd", { text: String(total) }));
      shown.add("demonstrations");
    }
    const doubts = report.doubtful !== undefined ? report.doubtful : doubtfulList;
    if (doubts !== undefined) {
      const count = Array.isArray(doubts) ? doubts.length : doubts;
      facts.append(el("dt", { text: REPORT_LABELS.doubtful }), el("dd", { "data-testid": "report-doubtful" },
        `${count}`, count ? " — answer them in step 2" : ""));
      shown.add("doubtful");
    }
    if (facts.childElementCount) body.append(facts);

    for (const key of ["lines", "text"]) {
      if (Array.isArray(report[key])) {
        body.append(el("h4", { text: REPORT_LABELS[key] }), linesList(report[key], "report-lines"));
        shown.add(key);
      }
    }
    if (Array.isArray(report.warnings)) {
      shown.add("warnings");
      if (report.warnings.length) {
        body.append(el("h4", { class: "warning", text: REPORT_LABELS.warnings }),
          el("ul", { "data-testid": "report-warnings" },
            ...report.warnings.map((w) => el("li", { class: "warning", text: w }))));
      }
    }
    if (report.support && typeof report.support === "object" && !Array.isArray(report.support)) {
      shown.add("support");
      body.append(supportView(report.support, total));
    }
    if (Array.isArray(report.suggestions)) {
      shown.add("suggestions");
      if (report.suggestions.length) {
        body.append(el("h4", { text: REPORT_LABELS.suggestions }),
          el("ul", { "data-testid": "report-suggestions" },
            ...report.suggestions.map((s) => el("li", { text: s }))));
      }
    }
    // Anything else the service adds is still shown, so nothing in the report is hidden.
    for (const [key, value] of Object.entries(report)) {
      if (shown.has(key)) continue;
      body.append(el("h4", { text: REPORT_LABELS[key] || key.replace(/_/g, " ") }), genericView(value));
    }
  }

  function supportView(support, total) {
    const entries = Object.entries(support);
    const partial = entries.filter(([, count]) => total !== undefined && count < total);
    const wrap = el("div", { "data-testid": "report-support" });
    if (!entries.length) return wrap;
    if (total !== undefined && !partial.length) {
      wrap.append(el("p", { text: `Every one of the ${entries.length} learned constraints is supported by `
        + `all ${total} demonstrations.` }));
    } else if (partial.length) {
      wrap.append(el("p", { class: "warning", text: `${partial.length} constraint(s) were shown by fewer than `
        + `all ${total} demonstrations (the others settled them by agreement):` }),
      el("ul", {}, ...partial.map(([id, count]) =>
        el("li", {}, el("code", { text: id }), ` — ${count} of ${total}`))));
    }
    const table = el("table", { class: "table mono" },
      el("thead", {}, el("tr", {}, el("th", { text: "constraint" }), el("th", { text: "demonstrations" }))),
      el("tbody", {}, ...entries.map(([id, count]) => el("tr", {}, el("td", { text: id }),
        el("td", { text: total !== undefined ? `${count} of ${total}` : String(count) })))));
    wrap.append(el("details", {}, el("summary", { text: REPORT_LABELS.support }), table));
    return wrap;
  }

  function genericView(value) {
    if (Array.isArray(value)) {
      if (!value.length) return el("p", { class: "muted", text: "none" });
      return el("ul", {}, ...value.map((item) =>
        el("li", {}, typeof item === "object" ? genericView(item) : String(item))));
    }
    if (value && typeof value === "object") {
      const list = el("dl");
      for (const [k, v] of Object.entries(value)) {
        list.append(el("dt", { text: k }),
          el("dd", {}, typeof v === "object" && v !== null ? genericView(v) : String(v)));
      }
      return list;
    }
    return el("p", { text: String(value) });
  }

  /** Lines of text as the service words them; leading spaces become indentation. */
  function linesList(lines, testid) {
    const box = el("div", { class: "lines", "data-testid": testid });
    fillLines(box, lines);
    return box;
  }

  function fillLines(box, lines) {
    box.replaceChildren();
    for (const line of lines || []) {
      const indent = line.length - line.trimStart().length;
      box.append(el("div", { "data-testid": "line", text: line.trimStart() }));
      box.lastChild.style.paddingLeft = `${indent / 2}em`;
    }
    if (!box.childElementCount) box.append(el("div", { class: "muted", text: "(nothing)" }));
  }

  // ------------------------------------------------------------------ step 2: questions

  /** What makes a question the same one when asked again (its words may change). */
  function questionKey(q) {
    return JSON.stringify([q.about, q.also || [], q.grouping || {}]);
  }

  function requireModel() {
    if (!state.model) throw new ApiError("Choose or learn a model first (step 1).");
    return state.model;
  }

  async function loadQuestions() {
    const model = requireModel();
    const data = await api("GET", `api/models/${encodeURIComponent(model.name)}/questions`,
      { query: { version: model.version } });
    renderQuestions(data.questions || [], data.version);
  }

  function renderQuestions(questions, version) {
    const list = $("questions-list");
    list.replaceChildren();
    list.dataset.version = String(version);  // which version the list is about
    const open = questions.filter((q) => !state.skipped.has(questionKey(q)));
    const skipped = questions.length - open.length;
    $("questions-status").textContent = questions.length
      ? `${open.length} open question${open.length === 1 ? "" : "s"} about version ${version}`
        + (skipped ? ` (${skipped} skipped)` : "") + "."
      : `Version ${version} has no open questions: the demonstrations leave nothing in doubt.`;
    $("questions-unskip").hidden = skipped === 0;
    for (const q of open) {
      const yes = el("button", { type: "button", class: "yes", "data-testid": "answer-yes",
        title: "Yes: it must be so (the constraint is kept)", text: "Yes" });
      const no = el("button", { type: "button", class: "no", "data-testid": "answer-no",
        title: "No: that was chance (the constraint is dropped)", text: "No" });
      const skip = el("button", { type: "button", class: "small", "data-testid": "answer-skip",
        title: "Hide this question for now", text: "Skip" });
      yes.addEventListener("click", () => action(yes, () => answer(q, "yes", no)));
      no.addEventListener("click", () => action(no, () => answer(q, "no", yes)));
      skip.addEventListener("click", () => {
        state.skipped.add(questionKey(q));
        renderQuestions(questions, version);
      });
      list.append(el("li", { "data-testid": "question", "data-about": q.about },
        el("div", { class: "sentence", text: q.question }),
        el("div", { class: "meta", text: questionMeta(q) }),
        el("div", { class: "buttons" }, yes, no, skip)));
    }
  }

  function questionMeta(q) {
    const bits = [];
    if (typeof q.chance === "number") bits.push(`chance ${formatNumber(q.chance)}`);
    if (typeof q.impact === "number" && q.impact) {
      bits.push(`changes ${q.impact} grouping${q.impact === 1 ? "" : "s"}`);
    }
    bits.push(`about ${[q.about, ...(q.also || [])].join(", ")}`);
    return bits.join(" · ");
  }

  /**
   * Send an answer: the question goes back exactly as the service sent it. The answer makes a
   * new version, which becomes the current one.
   */
  async function answer(question, yesOrNo, otherButton) {
    const model = requireModel();
    if (otherButton) otherButton.disabled = true;
    try {
      // The answer goes to the version the question was listed for, not to whatever is newest.
      const data = await api("POST", `api/models/${encodeURIComponent(model.name)}/answers`,
        { query: { version: model.version }, json: { question, answer: yesOrNo } });
      setModel(data.name || model.name, data.version);
      const result = question.grouping
        ? (yesOrNo === "yes" ? "the grouping is accepted" : "the grouping is rejected")
        : (data.kept ? "the constraint is kept" : "the constraint is dropped");
      const box = $("answer-result");
      box.textContent = `Answer "${yesOrNo}" recorded: version ${data.version} (${result}).`;
      box.hidden = false;
      await refreshModels();
      await afterModelChange();
    } finally {
      if (otherButton) otherButton.disabled = false;
    }
  }

  // ------------------------------------------------------------------ step 3: scene

  async function chooseScene() {
    resetSceneResults();
    state.scene = null;
    viewer.setScene(null);
    $("view-caption").textContent = "No scene loaded.";
    await readFile($("scene-file"), $("scene-summary"), "kfsem.scene/1", (read) => {
      state.scene = read;
      viewer.setScene(read.doc);
      $("view-caption").textContent = `${read.fileName}: not solved yet`;
    });
  }

  /**
   * The scene last solved against the current model (by the robot, say), as it was posted, and
   * solved again here: what the robot saw, and what the model makes of it.
   */
  async function useLastScene() {
    const model = requireModel();
    resetSceneResults();
    const answer = await api("GET", modelPath("scene"), { asText: true });
    state.scene = { fileName: `the last scene solved with ${model.name}`, text: answer.text, doc: answer.data };
    $("scene-file").value = "";
    const count = Array.isArray(answer.data.objects) ? answer.data.objects.length : 0;
    $("scene-summary").textContent = `the last scene solved with ${model.name} (${count} objects)`;
    $("scene-summary").className = "summary good";
    viewer.setScene(answer.data);
    await solveScene();
  }

  function resetSceneResults() {
    state.solution = null;
    state.alternatives = [];
    state.alternativesNext = null;
    state.shownAlternative = -1;
    $("solve-status").hidden = true;
    $("grouping-panel").hidden = true;
    $("alternatives-panel").hidden = true;
    $("step-failed").hidden = true;
  }

  function sceneQuery(extra) {
    const model = requireModel();
    return { version: model.version, ...(extra || {}) };
  }

  function modelPath(what) {
    return `api/models/${encodeURIComponent(requireModel().name)}/${what}`;
  }

  /** Solve the scene; then list alternatives and scene questions, or explain the failure. */
  async function solveScene() {
    requireModel();
    if (!state.scene) throw new ApiError("Choose a scene file first.");
    const run = ++state.sceneRun;
    const scene = state.scene;
    const limit = $("time-limit").value.trim();
    const data = await api("POST", modelPath("solve"),
      { query: sceneQuery({ plausibility: "true", time_limit: limit }), text: scene.text });
    if (run !== state.sceneRun) return;  // a newer solve has started
    resetSceneResults();
    const solution = data.solution;
    state.solution = solution;
    showStatus(solution, data.version, data.message);
    if (solution.status === "feasible") {
      showGrouping(solution, data.text || [], data.ros);
      showInView(-1);
      $("alternatives-panel").hidden = false;
      // Both lists at once; each shows its own error without hiding the other.
      const results = await Promise.allSettled([loadAlternatives(run, 0), loadSceneQuestions(run)]);
      const failed = results.find((r) => r.status === "rejected");
      if (failed) throw failed.reason;
    } else if (solution.status === "infeasible") {
      viewer.show({ assignment: {}, targets: [] });
      $("view-caption").textContent = `${scene.fileName}: no grouping exists`;
      await explainFailure(run, solution);
    } else {
      viewer.show({ assignment: {}, targets: [] });
      $("view-caption").textContent = `${scene.fileName}: status unknown`;
    }
  }

  function showStatus(solution, version, message) {
    const box = $("solve-status");
    box.dataset.status = solution.status;
    const model = state.model ? `${state.model.name}, version ${version}` : `version ${version}`;
    box.textContent = {
      feasible: `Solved with ${model}: a grouping was found.`,
      infeasible: `Solved with ${model}: no grouping exists in this scene. See step 4 below.`,
      unknown: `Status unknown: the time limit ran out before the search could decide (${model}). `
        + "This does not mean there is no grouping; try again with a longer time limit.",
    }[solution.status] || `Status: ${solution.status}`;
    if (message) box.append(el("div", { class: "muted", text: message }));
    box.hidden = false;
  }

  /** Scene object by id (ids may be integers in the file: they mean their decimal string). */
  function sceneObject(id) {
    const doc = state.scene && state.scene.doc;
    if (!doc || !Array.isArray(doc.objects)) return null;
    return doc.objects.find((o) => String(o.id) === String(id)) || null;
  }

  function describeObject(object) {
    if (!object) return "";
    const attrs = object.attributes || {};
    return Object.entries(attrs).map(([k, v]) => `${k} ${v}`).join(", ");
  }

  // "  c2 grasp    -> O1 {...}": the service's text names each group's role; used for labels.
  function rolesFrom(lines) {
    const roles = {};
    for (const line of lines || []) {
      const match = /^\s*(\S+)\s+(.+?)\s+->\s+\S+/.exec(line);
      if (match) roles[match[1]] = match[2];
    }
    return roles;
  }

  function showGrouping(solution, lines, ros) {
    state.roles = rolesFrom(lines);
    const body = $("assignment").querySelector("tbody");
    body.replaceChildren();
    for (const [group, objectId] of Object.entries(solution.assignment)) {
      const object = sceneObject(objectId);
      const colour = object && object.attributes ? viewer.cssColour(object.attributes.color) : null;
      body.append(el("tr", { "data-testid": "assignment-row", "data-group": group, "data-object": objectId },
        el("td", {}, el("strong", { text: group }),
          state.roles[group] ? el("div", { class: "muted", text: state.roles[group] }) : null),
        el("td", { class: "object", text: objectId }),
        el("td", {}, colour ? el("span", { class: "swatch" }) : null, describeObject(object))));
      if (colour) body.lastChild.querySelector(".swatch").style.background = colour;
    }
    $("plausibility-text").textContent = solution.plausibility
      ? `Plausibility: ${plausibilityText(solution.plausibility)}.` : "";
    const targets = $("targets").querySelector("tbody");
    targets.replaceChildren();
    for (const t of solution.targets || []) {
      const p = t.pose.position;
      const q = t.pose.orientation;
      targets.append(el("tr", { "data-testid": "target-row", "data-group": t.group },
        el("td", { text: t.group }), el("td", { text: t.gripper }),
        el("td", { text: [p.x, p.y, p.z].map((v) => v.toFixed(4)).join(", ") }),
        el("td", { text: [q.x, q.y, q.z, q.w].map((v) => v.toFixed(4)).join(", ") })));
    }
    if (solution.targets && solution.targets.length) {
      const t = solution.targets[0];
      targets.append(el("tr", {}, el("td", { class: "muted",
        text: `poses in frame ${t.frame}`
          + (t.tool_frame ? `, for tool frame ${t.tool_frame}` : ", tool frame not recorded") })));
      targets.lastChild.firstChild.colSpan = 4;
    }
    fillLines($("solution-text"), lines);
    $("ros-details").hidden = !ros;
    $("ros-json").textContent = ros ? JSON.stringify(ros, null, 2) : "";
    $("grouping-panel").hidden = false;
  }

  /** The library's own wording of a plausibility ("1 of 2 readings ... accept this (...)"). */
  function plausibilityText(p) {
    if (p.readings === 1) return "the demonstrations leave no doubt that matters here";
    if (p.accepting === p.readings) return `all ${p.readings} readings of the demonstrations accept this`;
    const which = [];
    if (p.needs && p.needs.length) which.push(`${p.needs.join(", ")} was chance`);
    for (const kept of p.together || []) which.push(`not all of ${kept.join(" and ")} are kept`);
    const why = which.length ? ` (those where ${which.join("; and ")})` : "";
    return `${p.accepting} of ${p.readings} readings of the demonstrations accept this${why}`;
  }

  function groupingText(assignment) {
    return Object.entries(assignment || {}).map(([g, o]) => `${g} → ${o}`).join(", ") || "(no objects)";
  }

  function sameGrouping(a, b) {
    return JSON.stringify(Object.entries(a || {}).sort()) === JSON.stringify(Object.entries(b || {}).sort());
  }

  async function loadAlternatives(run, offset) {
    const data = await api("POST", modelPath("groupings"),
      { query: sceneQuery({ plausible: "true", limit: 20, offset }), text: state.scene.text });
    if (run !== state.sceneRun) return;
    state.alternatives = state.alternatives.concat(data.groupings || []);
    state.alternativesNext = data.next === undefined ? null : data.next;
    $("alternatives-list").dataset.version = String(data.version);
    renderAlternatives(data.complete);
  }

  function renderAlternatives(complete) {
    const list = $("alternatives-list");
    list.replaceChildren();
    state.alternatives.forEach((g, index) => {
      const share = g.plausibility ? g.plausibility.share : null;
      const chosen = state.solution && sameGrouping(g.assignment, state.solution.assignment);
      const button = el("button", { type: "button", "data-testid": "alternative", "data-index": index,
        "aria-pressed": String(index === state.shownAlternative) },
        el("span", { class: "grouping", text: groupingText(g.assignment) }),
        chosen ? el("span", { class: "tag", text: "the chosen grouping" }) : null,
        g.plausibility ? el("span", { class: "plaus", "data-testid": "alternative-plausibility",
          text: `${Math.round(share * 100)} % — ${plausibilityText(g.plausibility)}` }) : null,
        share !== null ? el("span", { class: "bar" }, el("span", {})) : null);
      if (share !== null) button.querySelector(".bar span").style.width = `${Math.round(share * 100)}%`;
      if (index === state.shownAlternative) button.classList.add("shown");
      button.addEventListener("click", () => showInView(index));
      list.append(el("li", {}, button));
    });
    const status = $("alternatives-status");
    status.replaceChildren(state.alternatives.length
      ? `${state.alternatives.length} grouping${state.alternatives.length === 1 ? "" : "s"} listed`
        + (complete ? " (all of them)." : ".")
      : "No grouping is listed.");
    if (state.alternativesNext !== null) {
      const more = el("button", { type: "button", class: "small", "data-testid": "alternatives-more",
        text: "Show more" });
      more.addEventListener("click",
        () => action(more, () => loadAlternatives(state.sceneRun, state.alternativesNext)));
      status.append(" ", more);
    }
  }

  /** Show in the 3-D view the chosen grouping (-1) or alternative `index`. */
  function showInView(index) {
    state.shownAlternative = index;
    const grouping = index < 0 ? state.solution : state.alternatives[index];
    if (!grouping) return;
    viewer.show({ assignment: grouping.assignment, targets: grouping.targets || [], roles: state.roles });
    const what = index < 0 ? "the chosen grouping" : `grouping ${index + 1} of the list`;
    $("view-caption").textContent = `${state.scene.fileName}: ${what} — ${groupingText(grouping.assignment)}`;
    for (const button of document.querySelectorAll("#alternatives-list button")) {
      const mine = Number(button.dataset.index) === index;
      button.classList.toggle("shown", mine);
      button.setAttribute("aria-pressed", String(mine));
    }
  }

  async function loadSceneQuestions(run) {
    const data = await api("POST", modelPath("questions"), { query: sceneQuery(), text: state.scene.text });
    if (run !== state.sceneRun) return;
    const list = $("scene-questions-list");
    list.replaceChildren();
    list.dataset.version = String(data.version);
    const questions = (data.questions || []).filter((q) => !state.skipped.has(questionKey(q)));
    $("scene-questions-status").textContent = questions.length
      ? `${questions.length} question${questions.length === 1 ? "" : "s"} about this scene.`
      : "No questions about this scene: every reading of the demonstrations agrees here.";
    for (const q of questions) {
      const accept = el("button", { type: "button", class: "accept", "data-testid": "scene-accept",
        title: "It would do: the constraints that refuse it were chance", text: "Accept" });
      const reject = el("button", { type: "button", class: "reject", "data-testid": "scene-reject",
        title: "It would not do: keep what refuses it", text: "Reject" });
      const show = el("button", { type: "button", class: "small", "data-testid": "scene-show", text: "Show" });
      accept.addEventListener("click", () => action(accept, () => answer(q, "yes", reject)));
      reject.addEventListener("click", () => action(reject, () => answer(q, "no", accept)));
      show.addEventListener("click", () => {
        state.shownAlternative = -2;  // not one of the list
        viewer.show({ assignment: q.grouping || {}, targets: [], roles: state.roles });
        $("view-caption").textContent = `${state.scene.fileName}: asked about — ${groupingText(q.grouping)}`;
        for (const button of document.querySelectorAll("#alternatives-list button")) {
          button.classList.remove("shown");
          button.setAttribute("aria-pressed", "false");
        }
      });
      list.append(el("li", { "data-testid": "scene-question", "data-about": q.about },
        el("div", { class: "sentence", text: q.question }),
        el("div", { class: "meta", text: questionMeta(q) }),
        el("div", { class: "buttons" }, accept, reject, show)));
    }
  }

  // ------------------------------------------------------------------ step 4: a failed scene

  async function explainFailure(run, solution) {
    const reasons = $("failure-reasons");
    reasons.replaceChildren();
    const explanation = solution.explanation;
    for (const reason of (explanation && explanation.reasons) || []) {
      reasons.append(el("li", { "data-testid": "failure-reason", text: reason }));
    }
    if (!reasons.childElementCount) {
      reasons.append(el("li", { class: "muted", text: "(the service gave no reason)" }));
    }
    for (const id of ["explain-text", "corrections-text", "repairs-text"]) {
      $(id).replaceChildren(el("div", { class: "muted", text: "asking the service…" }));
    }
    $("step-failed").hidden = false;
    const body = { query: sceneQuery(), text: state.scene.text };
    // The three questions are independent: ask them together, show each as it comes.
    const asks = [["explain", "explain-text"], ["corrections", "corrections-text"], ["repairs", "repairs-text"]]
      .map(async ([what, target]) => {
        try {
          const data = await api("POST", modelPath(what), body);
          if (run === state.sceneRun) fillLines($(target), data.text || []);
        } catch (err) {
          if (run === state.sceneRun) {
            $(target).replaceChildren(el("div", { class: "muted", text: "(not available)" }));
          }
          throw err;
        }
      });
    const results = await Promise.allSettled(asks);
    const failed = results.find((r) => r.status === "rejected");
    if (failed) throw failed.reason;
  }

  // ------------------------------------------------------------------ the 3-D view

  /**
   * A small perspective renderer on a 2-D canvas: boxes drawn face by face, far to near
   * (painter's algorithm; good enough for a few separate objects), an orbit camera around the
   * scene's centre, z up as in the robot's base frame.
   */
  const viewer = (function () {
    const canvas = $("scene-canvas");
    const ctx = canvas.getContext("2d");
    const colourProbe = document.createElement("canvas").getContext("2d");
    const FOV = 45 * Math.PI / 180;
    const DEFAULT_EDGE = 0.05;  // formats.md: a cube of 0.05 m without extent or size
    const HIGHLIGHT = "#17324d";
    const view = { yaw: -2.2, pitch: 0.62, distance: 1, centre: [0, 0, 0], radius: 0.5 };
    let objects = [];   // {id, corners (world), centre, colour, top}
    let shown = { assignment: {}, targets: [], roles: {} };
    let drag = null;

    // -------- maths

    const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
    const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
    const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    const norm = (a) => { const n = Math.hypot(a[0], a[1], a[2]) || 1; return scale(a, 1 / n); };

    /** Rotate v by the unit quaternion q = (x, y, z, w): v + 2w(u×v) + 2u×(u×v). */
    function rotate(q, v) {
      const length = Math.hypot(q.x, q.y, q.z, q.w) || 1;
      const u = [q.x / length, q.y / length, q.z / length];
      const w = q.w / length;
      const t = scale(cross(u, v), 2);
      return add(add(v, scale(t, w)), cross(u, t));
    }

    function vec(p) { return [Number(p.x), Number(p.y), Number(p.z)]; }

    // Colour words recordings use that CSS has no name for (CSS "brown" is a dark red).
    const NAMED = { "light brown": "rgb(196, 164, 132)", "brown": "rgb(150, 105, 60)",
      "dark brown": "rgb(101, 67, 33)", "wood": "rgb(193, 154, 107)" };

    /** A CSS colour for an attribute value, or null: "red", "#f00", "light brown" (≈ brown). */
    function cssColour(name) {
      if (typeof name !== "string" || !name.trim()) return null;
      const known = NAMED[name.trim().toLowerCase()];
      if (known) return known;
      const tries = [name.trim(), name.replace(/\s+/g, "")];
      const words = name.trim().toLowerCase().split(/\s+/);
      if (words.length > 1) tries.push(words[words.length - 1]);
      for (const attempt of tries) {
        // Setting an invalid colour leaves fillStyle unchanged: probe with two sentinels.
        colourProbe.fillStyle = "#010203";
        colourProbe.fillStyle = attempt;
        const first = colourProbe.fillStyle;
        colourProbe.fillStyle = "#040506";
        colourProbe.fillStyle = attempt;
        if (first !== colourProbe.fillStyle) continue;
        let rgb = toRgb(first);
        if (attempt === words[words.length - 1] && words.length > 1) {
          // "light brown", "dark green": lighten or darken the colour the last word names
          if (/^(light|pale|bright)$/.test(words[0])) rgb = rgb.map((c) => c + (255 - c) * 0.45);
          if (/^(dark|deep)$/.test(words[0])) rgb = rgb.map((c) => c * 0.6);
        }
        return `rgb(${rgb.map(Math.round).join(", ")})`;
      }
      return null;
    }

    function toRgb(style) {
      if (style.startsWith("#")) {
        return [1, 3, 5].map((i) => parseInt(style.slice(i, i + 2), 16));
      }
      const m = /rgba?\(([^)]+)\)/.exec(style);
      return m ? m[1].split(",").slice(0, 3).map(Number) : [170, 170, 170];
    }

    function shade(rgb, light, alpha) {
      return `rgba(${rgb.map((c) => Math.round(Math.min(255, c * light))).join(", ")}, ${alpha})`;
    }

    // -------- scene

    function extentOf(object) {
      if (object.extent && typeof object.extent === "object") return vec(object.extent);
      const size = object.attributes && object.attributes.size;
      const edge = typeof size === "number" && size > 0 ? size : DEFAULT_EDGE;
      return [edge, edge, edge];
    }

    function setScene(doc) {
      objects = [];
      shown = { assignment: {}, targets: [], roles: {} };
      const list = doc && Array.isArray(doc.objects) ? doc.objects : [];
      for (const object of list) {
        try {
          const centre = vec(object.pose.position);
          const q = object.pose.orientation;
          const half = scale(extentOf(object), 0.5);
          const corners = [];
          for (const sx of [-1, 1]) for (const sy of [-1, 1]) for (const sz of [-1, 1]) {
            corners.push(add(centre, rotate(q, [sx * half[0], sy * half[1], sz * half[2]])));
          }
          if (corners.some((c) => c.some((v) => !Number.isFinite(v)))) continue;
          const colour = cssColour(object.attributes && object.attributes.color);
          objects.push({ id: String(object.id), centre, corners, colourName: colour,
            rgb: colour ? toRgb(colour) : [176, 182, 188] });
        } catch (err) {
          // An object the file gets wrong is not drawn; the service's check names the fault.
        }
      }
      for (const object of objects) {
        object.container = objects.some((other) => other !== object && inside(other.centre, object));
      }
      fit();
      draw();
    }

    /** Whether point p lies in the box of object (within its own axes). */
    function inside(p, object) {
      // corners 4, 2 and 1 differ from corner 0 along the box's own x, y and z edges
      const c0 = object.corners[0];
      const d = sub(p, c0);
      return [4, 2, 1].map((i) => object.corners[i]).every((corner) => {
        const edge = sub(corner, c0);
        const t = dot(d, edge) / (dot(edge, edge) || 1);
        return t > 0 && t < 1;
      });
    }

    /** Aim the camera at the objects' bounding box and back off until it fits. */
    function fit() {
      if (!objects.length) {
        view.centre = [0, 0, 0];
        view.radius = 0.5;
      } else {
        const all = objects.flatMap((o) => o.corners);
        const low = [0, 1, 2].map((i) => Math.min(...all.map((c) => c[i])));
        const high = [0, 1, 2].map((i) => Math.max(...all.map((c) => c[i])));
        view.centre = scale(add(low, high), 0.5);
        view.radius = Math.max(0.1, Math.hypot(...sub(high, low)) / 2);
        view.floor = low[2];
      }
      view.distance = view.radius / Math.sin(FOV / 2) * 1.0;
    }

    function resetView() {
      view.yaw = -2.2;
      view.pitch = 0.62;
      fit();
      draw();
    }

    function show(what) {
      shown = { assignment: what.assignment || {}, targets: what.targets || [], roles: what.roles || {} };
      draw();
    }

    // -------- camera

    function camera() {
      const cp = Math.cos(view.pitch);
      const eye = add(view.centre, scale([cp * Math.cos(view.yaw), cp * Math.sin(view.yaw), Math.sin(view.pitch)],
        view.distance));
      const forward = norm(sub(view.centre, eye));
      const right = norm(cross(forward, [0, 0, 1]));
      const up = cross(right, forward);
      const width = canvas.width;
      const height = canvas.height;
      const focal = (height / 2) / Math.tan(FOV / 2);
      return {
        eye, forward, right, up,
        /** World point -> [screen x, screen y, depth]; depth <= near means behind the camera. */
        project(p) {
          const d = sub(p, eye);
          const z = dot(d, forward);
          const zz = Math.max(z, 1e-6);
          return [width / 2 + focal * dot(d, right) / zz, height / 2 - focal * dot(d, up) / zz, z];
        },
      };
    }

    // Corner indices: bit 2 = x, bit 1 = y, bit 0 = z (the loop order in setScene).
    const FACES = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
    const LIGHT = norm([0.4, -0.3, 1]);

    // -------- drawing

    function draw() {
      // Match the canvas's pixels to its size on screen (sharp on high-density screens).
      const ratio = window.devicePixelRatio || 1;
      const w = Math.max(200, Math.round(canvas.clientWidth * ratio)) || 640;
      const h = Math.max(150, Math.round(canvas.clientHeight * ratio)) || 480;
      if (canvas.width !== w || canvas.height !== h) {
        canvas.width = w;
        canvas.height = h;
      }
      const px = ratio;  // one CSS pixel
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.fillStyle = "#f7f9fb";
      ctx.fillRect(0, 0, canvas.width, canvas.height);
      const cam = camera();
      const near = view.distance * 0.02;

      if (!objects.length) {
        ctx.fillStyle = "#5b6570";
        ctx.font = `${16 * px}px system-ui, sans-serif`;
        ctx.textAlign = "center";
        ctx.fillText("Load a scene file to see it here", canvas.width / 2, canvas.height / 2);
        publish();
        return;
      }
      drawFloor(cam, near, px);

      const chosen = new Map();  // object id -> groups that chose it
      for (const [group, id] of Object.entries(shown.assignment)) {
        if (!chosen.has(String(id))) chosen.set(String(id), []);
        chosen.get(String(id)).push(group);
      }
      const anyChosen = chosen.size > 0;

      // Every visible face of every box, sorted far to near.
      const faces = [];
      for (const object of objects) {
        const screen = object.corners.map((c) => cam.project(c));
        if (screen.some((s) => s[2] <= near)) continue;
        for (const face of FACES) {
          const [a, b, c] = face.map((i) => object.corners[i]);
          const normal = norm(cross(sub(b, a), sub(c, a)));
          const middle = scale(face.reduce((s, i) => add(s, object.corners[i]), [0, 0, 0]), 0.25);
          if (dot(normal, sub(cam.eye, middle)) <= 0) continue;  // facing away
          faces.push({ object, face, screen, depth: face.reduce((s, i) => s + screen[i][2], 0) / 4,
            light: 0.6 + 0.4 * Math.max(0, dot(normal, LIGHT)) });
        }
      }
      faces.sort((f, g) => g.depth - f.depth);
      for (const f of faces) {
        const isChosen = chosen.has(f.object.id);
        ctx.beginPath();
        f.face.forEach((i, k) => (k ? ctx.lineTo : ctx.moveTo).call(ctx, f.screen[i][0], f.screen[i][1]));
        ctx.closePath();
        // Objects not chosen fade when a grouping is shown, so the chosen ones stand out.
        // Containers (a box with fruit in it) are see-through, so that what is inside shows.
        const alpha = (anyChosen && !isChosen ? 0.45 : 1) * (f.object.container ? 0.55 : 1);
        ctx.fillStyle = shade(f.object.rgb, f.light, alpha);
        ctx.fill();
        ctx.strokeStyle = anyChosen && !isChosen ? "rgba(60, 70, 80, 0.35)" : "rgba(40, 45, 50, 0.8)";
        ctx.lineWidth = px;
        ctx.stroke();
      }

      // Outlines of the chosen objects (the edges of their faces in view) on top of everything,
      // so that no other object hides them.
      for (const object of objects) {
        if (!chosen.has(object.id)) continue;
        const visible = faces.filter((f) => f.object === object);
        if (!visible.length) continue;
        const screen = visible[0].screen;
        for (const [width, style] of [[5 * px, "rgba(255, 255, 255, 0.9)"], [2.5 * px, HIGHLIGHT]]) {
          ctx.beginPath();
          for (const f of visible) {
            f.face.forEach((i, k) => (k ? ctx.lineTo : ctx.moveTo).call(ctx, screen[i][0], screen[i][1]));
            ctx.closePath();
          }
          ctx.strokeStyle = style;
          ctx.lineWidth = width;
          ctx.stroke();
        }
      }

      for (const target of shown.targets) drawTarget(cam, near, target, px);

      // Labels last: group tags for the chosen objects, and the other objects' ids when
      // there are few enough to read (a robot's scene of thousands would be all ids). Tags of
      // objects close together would overlap: each is lifted above the ones already placed.
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      const tags = [];
      const idsReadable = objects.length <= MAX_ID_LABELS;
      for (const object of objects) {
        const topZ = Math.max(...object.corners.map((c) => c[2]));
        const [x, y, z] = cam.project([object.centre[0], object.centre[1], topZ]);
        if (z <= near) continue;
        const groups = chosen.get(object.id);
        if (groups) {
          tags.push({ x, y, text: `${groups.join(" + ")} → ${object.id}` });
        } else if (idsReadable) {
          ctx.font = `${12 * px}px system-ui, sans-serif`;
          haloText(object.id, x, y - 9 * px, px, "rgba(30, 35, 40, 0.85)");
        }
      }
      ctx.font = `600 ${13 * px}px system-ui, sans-serif`;
      const placed = [];
      for (const tag of tags.sort((a, b) => b.y - a.y)) {
        const width = ctx.measureText(tag.text).width + 10 * px;
        const height = 18 * px;
        let top = tag.y - 22 * px - height / 2;
        const overlaps = () => placed.some((r) => tag.x - width / 2 < r.x + r.width && r.x < tag.x + width / 2
          && top < r.y + r.height && r.y < top + height);
        while (overlaps()) top -= 2 * px;
        placed.push({ x: tag.x - width / 2, y: top, width, height });
        ctx.beginPath();
        ctx.moveTo(tag.x, top + height);
        ctx.lineTo(tag.x, tag.y);
        ctx.strokeStyle = HIGHLIGHT;
        ctx.lineWidth = 1.5 * px;
        ctx.stroke();
        label(tag.x, top + height / 2, tag.text, px, HIGHLIGHT, "#ffffff");
      }
      drawGizmo(cam, px);
      publish(chosen);
    }

    /** Text with a white halo, readable over boxes and grid lines alike. */
    function haloText(text, x, y, px, ink) {
      ctx.lineWidth = 3 * px;
      ctx.strokeStyle = "rgba(255, 255, 255, 0.9)";
      ctx.strokeText(text, x, y);
      ctx.fillStyle = ink;
      ctx.fillText(text, x, y);
    }

    function label(x, y, text, px, background, ink) {
      ctx.font = `600 ${13 * px}px system-ui, sans-serif`;
      const width = ctx.measureText(text).width + 10 * px;
      const height = 18 * px;
      ctx.fillStyle = background;
      ctx.fillRect(x - width / 2, y - height / 2, width, height);
      ctx.fillStyle = ink;
      ctx.fillText(text, x, y + px);
    }

    /** A grid on the floor (the lowest object bottom), 5 cm squares, to show depth. */
    function drawFloor(cam, near, px) {
      const step = view.radius > 1.5 ? 0.5 : (view.radius > 0.6 ? 0.1 : 0.05);
      const reach = view.radius * 1.3;
      const [cx, cy] = view.centre;
      const z = view.floor;
      const x0 = Math.floor((cx - reach) / step) * step;
      const y0 = Math.floor((cy - reach) / step) * step;
      ctx.strokeStyle = "rgba(120, 135, 150, 0.35)";
      ctx.lineWidth = px;
      ctx.beginPath();
      for (let x = x0; x <= cx + reach; x += step) line3(cam, near, [x, y0, z], [x, cy + reach, z]);
      for (let y = y0; y <= cy + reach; y += step) line3(cam, near, [x0, y, z], [cx + reach, y, z]);
      ctx.stroke();
    }

    function line3(cam, near, a, b) {
      const p = cam.project(a);
      const q = cam.project(b);
      if (p[2] <= near || q[2] <= near) return;
      ctx.moveTo(p[0], p[1]);
      ctx.lineTo(q[0], q[1]);
    }

    /** An end-effector target: its x, y, z axes (red, green, blue) and its group. */
    function drawTarget(cam, near, target, px) {
      const pose = target.pose;
      if (!pose) return;
      const origin = vec(pose.position);
      const length = Math.max(0.05, view.radius * 0.2);
      const o = cam.project(origin);
      if (o[2] <= near) return;
      const axes = [[[1, 0, 0], "#d7263d"], [[0, 1, 0], "#1b9e3e"], [[0, 0, 1], "#1f5fd1"]];
      for (const [axis, colour] of axes) {
        const end = cam.project(add(origin, scale(rotate(pose.orientation, axis), length)));
        if (end[2] <= near) continue;
        ctx.beginPath();
        ctx.moveTo(o[0], o[1]);
        ctx.lineTo(end[0], end[1]);
        ctx.strokeStyle = colour;
        ctx.lineWidth = 3 * px;
        ctx.stroke();
      }
      ctx.beginPath();
      ctx.arc(o[0], o[1], 3.5 * px, 0, 2 * Math.PI);
      ctx.fillStyle = "#111";
      ctx.fill();
      ctx.font = `${12 * px}px system-ui, sans-serif`;
      ctx.textAlign = "left";
      ctx.textBaseline = "middle";
      haloText(`${target.group}: ${target.gripper}`, o[0] + 8 * px, o[1] + 14 * px, px, "#111");
      ctx.textAlign = "center";
    }

    /** The base frame's axes in a corner, turning with the view. */
    function drawGizmo(cam, px) {
      const x0 = 42 * px;
      const y0 = canvas.height - 42 * px;
      const size = 26 * px;
      ctx.font = `600 ${12 * px}px system-ui, sans-serif`;
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      for (const [axis, colour, name] of [[[1, 0, 0], "#d7263d", "x"], [[0, 1, 0], "#1b9e3e", "y"],
        [[0, 0, 1], "#1f5fd1", "z"]]) {
        const dx = dot(axis, cam.right) * size;
        const dy = -dot(axis, cam.up) * size;
        ctx.beginPath();
        ctx.moveTo(x0, y0);
        ctx.lineTo(x0 + dx, y0 + dy);
        ctx.strokeStyle = colour;
        ctx.lineWidth = 2.5 * px;
        ctx.stroke();
        ctx.fillStyle = colour;
        ctx.fillText(name, x0 + dx * 1.3, y0 + dy * 1.3);
      }
    }

    /** What is drawn, on the canvas's data attributes (read by tests and by curious integrators). */
    function publish(chosen) {
      canvas.dataset.objects = String(objects.length);
      canvas.dataset.highlighted = chosen ? [...chosen.keys()].sort().join(",") : "";
      canvas.dataset.targets = String(objects.length ? shown.targets.length : 0);
      canvas.dataset.drawn = String(Number(canvas.dataset.drawn || 0) + 1);
    }

    // -------- mouse, wheel and keys

    canvas.addEventListener("pointerdown", (event) => {
      drag = { x: event.clientX, y: event.clientY };
      canvas.setPointerCapture(event.pointerId);
    });
    canvas.addEventListener("pointermove", (event) => {
      if (!drag) return;
      turn((event.clientX - drag.x) * 0.01, (event.clientY - drag.y) * 0.01);
      drag = { x: event.clientX, y: event.clientY };
    });
    const stop = () => { drag = null; };
    canvas.addEventListener("pointerup", stop);
    canvas.addEventListener("pointercancel", stop);
    canvas.addEventListener("wheel", (event) => {
      event.preventDefault();  // zoom the view, not scroll the page
      zoom(Math.exp(event.deltaY * 0.0015));
    }, { passive: false });
    canvas.addEventListener("dblclick", resetView);
    canvas.addEventListener("keydown", (event) => {
      const keys = { ArrowLeft: () => turn(-0.1, 0), ArrowRight: () => turn(0.1, 0),
        ArrowUp: () => turn(0, -0.1), ArrowDown: () => turn(0, 0.1),
        "+": () => zoom(0.9), "=": () => zoom(0.9), "-": () => zoom(1.1), "0": resetView };
      if (keys[event.key]) {
        event.preventDefault();
        keys[event.key]();
      }
    });

    function turn(dYaw, dPitch) {
      view.yaw -= dYaw;
      // Stay short of straight down or up, where "up" on screen is undefined.
      view.pitch = Math.min(1.5, Math.max(-0.2, view.pitch + dPitch));
      draw();
    }

    function zoom(factor) {
      view.distance = Math.min(view.radius * 40, Math.max(view.radius * 0.3, view.distance * factor));
      draw();
    }

    if (window.ResizeObserver) new ResizeObserver(() => draw()).observe(canvas);

    /** Where an object's centre is on the canvas, in canvas pixels (for tests and debugging). */
    function screenOf(id) {
      const object = objects.find((o) => o.id === String(id));
      if (!object) return null;
      const [x, y] = camera().project(object.centre);
      return [x, y];
    }

    return { setScene, show, draw, cssColour, screenOf, view };
  })();

  // ------------------------------------------------------------------ wiring

  function formatNumber(value) {
    return Math.abs(value) >= 0.01 || value === 0 ? String(Number(value.toPrecision(4))) : value.toExponential(2);
  }

  function wire() {
    $("error-close").addEventListener("click", clearError);
    $("token-form").addEventListener("submit", saveToken);
    $("demos-file").addEventListener("change", () => action(null, chooseDemos));
    $("learn-button").addEventListener("click", (e) => action(e.currentTarget, learn));
    $("models-refresh").addEventListener("click", (e) => action(e.currentTarget, refreshModels));
    $("model-select").addEventListener("change", fillVersions);
    $("model-use").addEventListener("click", (e) => action(e.currentTarget, useChosenModel));
    $("questions-refresh").addEventListener("click", (e) => action(e.currentTarget, loadQuestions));
    $("questions-unskip").addEventListener("click", (e) => {
      state.skipped.clear();
      action(e.currentTarget, loadQuestions);
    });
    $("scene-file").addEventListener("change", () => action(null, chooseScene));
    $("solve-button").addEventListener("click", (e) => action(e.currentTarget, solveScene));
    $("scene-last").addEventListener("click", (e) => action(e.currentTarget, useLastScene));
    $("show-chosen").addEventListener("click", () => showInView(-1));
  }

  loadToken();
  wire();
  viewer.setScene(null);
  // For debugging from the browser's console (and for tests): the view and the state.
  window.kfsemConsole = { state, viewer };
  action(null, start);
})();
