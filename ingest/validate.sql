-- The responses validator's steps, run in order by ingest/validate.py on an
-- in-memory DuckDB holding: raw (the reader's rows), known (episode ids),
-- existing (the lake's responses), old_people (participant ids), and after
-- `normalised`, pmap (participant_raw, psource, pid). Each `-- step: NAME`
-- starts one statement. Parameters: $vocab (label ids), $default_source,
-- $true_words, $false_words, $dup_name (what a duplicate id is called),
-- $batch_id, $canonical_outside_reason, $over_cap_reason, $cap. {rule_fields} / {rule_reasons}: the CASE arms built from
-- validate.RULES (enum values written in as lists from schemas/, which runs
-- faster than list parameters); {raw_json}: the rejected row as JSON.

-- step: normalised
CREATE TEMP TABLE n AS
WITH t AS (
  SELECT
    r._line AS line,
    nullif(trim(r.response_id), '') AS response_id_given,
    nullif(trim(r.episode_id), '') AS episode_id,
    nullif(trim(r.participant_id), '') AS participant_raw,
    lower(coalesce(nullif(trim(r.source), ''), $default_source)) AS source,
    list_distinct(list_filter(
      list_transform(string_split(lower(coalesce(r.valid_labels, '')), ';'),
                     lambda x: trim(x)),
      lambda x: x <> '')) AS labels,
    lower(nullif(trim(r.canonical_label), '')) AS canonical_label,
    nullif(trim(r.freeform), '') AS freeform,
    lower(nullif(trim(r.robot_familiarity), '')) AS robot_familiarity,
    lower(nullif(trim(r.sex), '')) AS sex,
    lower(nullif(trim(r.english_first), '')) AS english_first_text,
    nullif(trim(r.submitted_at), '') AS submitted_text,
    nullif(trim(r.work_time_s), '') AS work_time_text,
    lower(nullif(trim(r.passed_quality_checks), '')) AS quality_text,
    nullif(trim(r.quality_reason), '') AS quality_reason,
    lower(nullif(trim(r.crowd_version), '')) AS crowd_version,
    r._id_raw AS id_raw
  FROM raw r
)
SELECT t.*,
  k.episode_id IS NOT NULL AS known_episode,
  list_filter(t.labels, lambda x: NOT list_contains($vocab, x)) AS unknown_labels,
  CASE WHEN list_contains($true_words, english_first_text) THEN true
       WHEN list_contains($false_words, english_first_text) THEN false END AS english_first,
  try_cast(submitted_text AS TIMESTAMPTZ) AS submitted,
  try_cast(work_time_text AS DOUBLE) AS work_time,
  CASE WHEN quality_text IS NULL OR list_contains($true_words, quality_text) THEN true
       WHEN list_contains($false_words, quality_text) THEN false END AS passed
FROM t LEFT JOIN (SELECT DISTINCT episode_id FROM known) k USING (episode_id);

-- step: judged
-- The first rule a row breaks gives its field and reason.
CREATE TEMP TABLE j AS
SELECT *, CASE {rule_fields} END AS bad_field, CASE {rule_reasons} END AS reason FROM n;

-- step: pseudonyms_given
-- The reader already pseudonymised: the pseudonym is the id.
CREATE TEMP TABLE pmap AS
SELECT DISTINCT participant_raw, source AS psource, participant_raw AS pid
FROM j WHERE participant_raw IS NOT NULL;

-- step: workers
SELECT DISTINCT participant_raw, source FROM j WHERE participant_raw IS NOT NULL;

-- step: with_pseudonyms
CREATE TEMP TABLE jp AS
SELECT j.*, m.pid FROM j LEFT JOIN pmap m
  ON m.participant_raw = j.participant_raw AND m.psource = j.source;

-- step: duplicates
-- Rows that pass every rule: a response id seen before (in the lake or
-- earlier in the batch), or a participant answering an episode twice.
CREATE TEMP TABLE d AS
WITH ided AS (
  SELECT jp.*,
    response_id_given IS NOT NULL AS id_given,
    coalesce(response_id_given, source || '-' || substr(sha256(concat_ws(chr(31),
      source, pid, coalesce(episode_id, ''),
      CASE WHEN source = 'in_the_wild'
           THEN coalesce(CAST(epoch_us(submitted) AS VARCHAR), '') || chr(31)
                || coalesce(freeform, '')
           ELSE '' END)), 1, 20)) AS response_id
  FROM jp
),
clean AS (
  SELECT ided.*, e.batch_id AS old_batch, ep.batch_id AS old_pair_batch,
    min(line) OVER (PARTITION BY response_id) AS first_line,
    CASE WHEN ided.episode_id IS NOT NULL AND ided.source <> 'in_the_wild'
         THEN min(line) OVER (PARTITION BY ided.pid, ided.episode_id,
                              ided.source = 'in_the_wild')
    END AS first_pair_line
  FROM ided
  LEFT JOIN (SELECT DISTINCT ON (response_id) response_id, batch_id FROM existing) e
    USING (response_id)
  LEFT JOIN (SELECT DISTINCT ON (participant_id, episode_id) participant_id AS old_pid,
               episode_id AS old_episode, batch_id FROM existing
             WHERE episode_id IS NOT NULL AND source <> 'in_the_wild') ep
    ON ep.old_pid = ided.pid AND ep.old_episode = ided.episode_id
       AND ided.source <> 'in_the_wild'
  WHERE reason IS NULL
)
SELECT line, response_id,
  CASE WHEN (old_batch IS NOT NULL OR line > first_line) AND id_given
         THEN $dup_name
       WHEN old_batch IS NOT NULL OR line > first_line OR old_pair_batch IS NOT NULL
            OR line > first_pair_line THEN 'participant_id' END AS dup_field,
  CASE
    WHEN old_batch IS NOT NULL AND id_given THEN
      'duplicate ' || $dup_name || ' ' || printf('''%s''', coalesce(id_raw, response_id))
      || ' (already in the lake, batch ' || old_batch || ')'
    WHEN line > first_line AND id_given THEN
      'duplicate ' || $dup_name || ' ' || printf('''%s''', coalesce(id_raw, response_id))
      || ' (first at line ' || first_line || ')'
    WHEN old_pair_batch IS NOT NULL OR old_batch IS NOT NULL THEN
      'duplicate answer: participant ' || pid || ' already answered episode '
      || coalesce(episode_id, '(none)') || ' (already in the lake, batch '
      || coalesce(old_pair_batch, old_batch) || ')'
    WHEN line > first_pair_line OR line > first_line THEN
      'duplicate answer: participant ' || pid || ' already answered episode '
      || coalesce(episode_id, '(none)') || ' (first at line '
      || coalesce(CASE WHEN line > first_pair_line THEN first_pair_line END, first_line)
      || ')'
  END AS dup_reason
FROM clean;

-- step: verdict
CREATE TEMP TABLE v AS
SELECT jp.*, d.response_id,
  coalesce(jp.bad_field, d.dup_field) AS final_field,
  coalesce(jp.reason, d.dup_reason) AS final_reason
FROM jp LEFT JOIN d USING (line);

-- step: responses
-- Two quality flags keep the row, failing its quality checks with the reason:
-- {canonical_outside}, validate.py's (the canonical label not among the valid
-- labels), and the paper's cap (Sec. IV-C: a participant's answers after their
-- $cap th, counting the lake's earlier answers first, then this batch's by
-- submitted_at and line; in_the_wild answers are no surveys and do not count).
WITH kept AS (
  SELECT * FROM v WHERE final_reason IS NULL
),
earlier AS (
  SELECT participant_id, count(*) AS answers FROM existing
  WHERE source <> 'in_the_wild' GROUP BY participant_id
),
numbered AS (
  SELECT kept.*,
    CASE WHEN kept.source <> 'in_the_wild' THEN coalesce(earlier.answers, 0)
      + row_number() OVER (PARTITION BY kept.pid, kept.source = 'in_the_wild'
                           ORDER BY kept.submitted, kept.line) END AS answer_number
  FROM kept LEFT JOIN earlier ON earlier.participant_id = kept.pid
)
SELECT response_id, episode_id, pid AS participant_id, source, freeform,
  canonical_label, list_sort(labels) AS valid_labels,
  submitted AS submitted_at, work_time AS work_time_s,
  passed AND NOT coalesce({canonical_outside}, false)
    AND coalesce(answer_number <= $cap, true) AS passed_quality_checks,
  nullif(concat_ws('; ', quality_reason,
    CASE WHEN {canonical_outside} THEN $canonical_outside_reason END,
    CASE WHEN answer_number > $cap THEN $over_cap_reason END), '') AS quality_reason,
  crowd_version,
  $batch_id AS batch_id
FROM numbered ORDER BY line;

-- step: response_labels
SELECT response_id, unnest(labels) AS label FROM v
WHERE final_reason IS NULL AND len(labels) > 0 ORDER BY line;

-- step: participants
SELECT pid AS participant_id,
  arg_min(robot_familiarity, line) AS robot_familiarity,
  arg_min(sex, line) AS sex,
  arg_min(english_first, line) AS english_first
FROM v WHERE final_reason IS NULL
  AND pid NOT IN (SELECT participant_id FROM old_people)
GROUP BY pid ORDER BY min(line);

-- step: rejected
SELECT v.line, v.final_field AS field, v.final_reason AS reason, {raw_json} AS raw
FROM v JOIN raw r ON r._line = v.line
WHERE v.final_reason IS NOT NULL ORDER BY v.line;
