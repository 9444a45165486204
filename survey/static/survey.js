// The survey page: asks /api/next for an episode, plays it, sends the form to /api/responses.
// Quality checks on this side: submit stays disabled until the video's `ended` event,
// and the canonical label must be one of the ticked labels (or "nothing").
"use strict";
(function () {
  const params = new URLSearchParams(location.search);
  const participant = params.get("workerId") || params.get("PROLIFIC_PID") || params.get("participant");
  const $ = (id) => document.getElementById(id);
  const video = $("video"), form = $("form"), submit = $("submit"), message = $("message");
  let current = null, startedAt = 0, ended = false;

  function setState(state) { document.body.dataset.state = state; }
  function say(text) { message.textContent = text || ""; }

  function choice(name) {
    const el = form.querySelector(`input[name="${name}"]:checked`);
    return el ? el.value : null;
  }

  function buildLabels(labels) {
    for (const [id, type] of [["valid", "checkbox"], ["canonical", "radio"]]) {
      const box = $(id);
      box.querySelectorAll("label").forEach((el) => el.remove());
      for (const lb of labels) {
        const label = document.createElement("label");
        const input = document.createElement("input");
        input.type = type; input.name = id; input.value = lb.label_id;
        label.append(input, " " + lb.sentence);
        box.append(label);
      }
    }
  }

  function prefill(demo) {
    if (!demo) return;
    for (const [name, value] of Object.entries(demo)) {
      const el = form.querySelector(`input[name="${name}"][value="${String(value)}"]`);
      if (el) el.checked = true;
    }
  }

  async function loadNext() {
    setState("loading");
    const res = await fetch(`/api/next?participant=${encodeURIComponent(participant)}`);
    const next = await res.json();
    if (!res.ok) { say("Could not load the next video."); return; }
    if (next.done) { $("task").hidden = true; $("done").hidden = false; setState("done"); return; }
    current = next;
    buildLabels(next.labels);
    form.reset();
    prefill(next.demographics);
    $("progress").textContent = `Video ${next.answered + 1} of at most ${next.max_responses}`;
    ended = false; submit.disabled = true; say("");
    $("task").hidden = false;
    video.src = next.video_url;
    video.load();
    startedAt = performance.now();
    setState("watching");
    video.play().catch(() => say("Press play to start the video."));
  }

  video.addEventListener("ended", () => { ended = true; submit.disabled = false; setState("ready"); });

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    if (!ended) { say("Please watch the video to its end first."); return; }
    const valid = [...form.querySelectorAll('input[name="valid"]:checked')].map((el) => el.value);
    const body = {
      episode_id: current.episode_id,
      participant_id: participant,
      freeform: $("freeform").value.trim(),
      valid_labels: valid,
      canonical_label: choice("canonical"),
      robot_familiarity: choice("robot_familiarity"),
      sex: choice("sex"),
      english_first: choice("english_first") === null ? null : choice("english_first") === "true",
      work_time_s: (performance.now() - startedAt) / 1000,
      video_ended: ended,
    };
    if (!body.freeform) { say("Please complete the sentence."); return; }
    if (!body.canonical_label) { say("Please select the single most specific description."); return; }
    if (body.canonical_label !== "nothing" && !valid.includes(body.canonical_label)) {
      say("The most specific description must be one of the statements you ticked."); return;
    }
    for (const name of ["robot_familiarity", "sex", "english_first"]) {
      if (body[name] === null) { say("Please answer the questions about you."); return; }
    }
    submit.disabled = true; setState("sending");
    const res = await fetch("/api/responses", {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
    });
    if (res.status === 201 || res.status === 409) { setState("submitted"); await loadNext(); return; }
    if (res.status === 403) { $("task").hidden = true; $("done").hidden = false; setState("done"); return; }
    const problem = await res.json().catch(() => ({}));
    say(`Please check ${problem.field || "the form"}: ${(problem.detail && problem.detail[0] && problem.detail[0].msg) || res.status}`);
    submit.disabled = false; setState("ready");
  });

  if (!participant) {
    say("This link is missing your worker id (?workerId=...).");
    setState("no-participant");
  } else {
    loadNext();
  }
})();
