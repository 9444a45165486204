-- label_frequencies: how often each label was given (the paper's Fig. 5 a, b, c).
--
-- One row per (kind, label), kinds in the order of the figure:
--   'freeform'   Fig. 5a: the freeform answers ("The robot ___ the object"),
--                normalised to a label by freeform_label() (the lemma of the
--                first verb, as `affordlake labels derive`: "Knocked over" ->
--                knock; an answer with no verb is kept as written, in lower
--                case); labels given fewer than $min_count times are grouped as
--                'other' (last row). Most frequent first. Only responses of
--                source $freeform_source ('any' = every source; the paper's
--                Fig. 5a is 'in_the_wild').
--   'canonical'  Fig. 5b: the canonical (single best) label of each response,
--                every label of the vocabulary, 0 when nobody chose it.
--   'valid'      Fig. 5c: valid (ticked) labels, counted over responses with at
--                least $min_labels valid labels (the figure excludes
--                single-label responses); every label of the vocabulary.
-- count = responses giving that label; share = count / responses of that kind
-- (for 'valid' the denominator is the responses counted, so shares sum > 1).
--
-- @param min_labels INTEGER = 2 : 'valid' counts only responses with at least this many valid labels
-- @param min_count INTEGER = 2 : freeform answers given fewer times are grouped as 'other'
-- @param freeform_source VARCHAR = 'any' : source of the freeform answers ('any' or a source)
-- @param passed_only BOOLEAN = true : only responses the quality policy keeps
-- @param quality_policy VARCHAR = 'paper' : which answers pass: paper (Sec. IV-C) or strict (_quality.sql)
WITH included AS (
    SELECT response_id, source, freeform, canonical_label
    FROM judged_responses($quality_policy)
    WHERE passes OR NOT $passed_only
),
vocab AS (
    SELECT label_id, rank + 1 AS ord FROM label_rank
),
answers AS (
    SELECT regexp_replace(lower(trim(freeform)), '\s+', ' ', 'g') AS answer, count(*) AS n
    FROM included
    WHERE nullif(trim(freeform), '') IS NOT NULL
      AND ($freeform_source = 'any' OR source = $freeform_source)
    GROUP BY answer
),
freeform AS (
    -- the (Python) normaliser runs once per distinct answer, not per response
    SELECT coalesce(freeform_label(answer), answer) AS answer, sum(n) AS n
    FROM answers
    GROUP BY ALL
),
freeform_grouped AS (
    SELECT CASE WHEN n >= $min_count THEN answer ELSE 'other' END AS label, sum(n) AS n
    FROM freeform
    GROUP BY ALL
),
canonical AS (
    SELECT v.label_id AS label, v.ord, count(i.response_id) AS n
    FROM vocab AS v
    LEFT JOIN included AS i ON i.canonical_label = v.label_id
    GROUP BY ALL
),
labelled AS (
    SELECT rl.response_id, rl.label
    FROM response_labels AS rl
    SEMI JOIN included AS i ON i.response_id = rl.response_id
    SEMI JOIN vocab AS v ON v.label_id = rl.label
),
counted AS (
    SELECT response_id FROM labelled GROUP BY response_id HAVING count(DISTINCT label) >= $min_labels
),
valid AS (
    SELECT v.label_id AS label, v.ord, count(DISTINCT l.response_id) AS n
    FROM vocab AS v
    LEFT JOIN (SELECT * FROM labelled SEMI JOIN counted USING (response_id)) AS l
        ON l.label = v.label_id
    GROUP BY ALL
),
rows AS (
    SELECT 'freeform' AS kind, 1 AS kind_ord, label, n,
           (SELECT sum(n) FROM freeform_grouped) AS total,
           row_number() OVER (ORDER BY label = 'other', n DESC, label) AS ord
    FROM freeform_grouped
    UNION ALL
    SELECT 'canonical', 2, label, n, (SELECT count(*) FROM included WHERE canonical_label IN (SELECT label_id FROM vocab)), ord
    FROM canonical
    UNION ALL
    SELECT 'valid', 3, label, n, (SELECT count(*) FROM counted), ord
    FROM valid
)
SELECT kind, label, n::BIGINT AS count,
       CASE WHEN total > 0 THEN n / total END::DOUBLE AS share
FROM rows
ORDER BY kind_ord, ord
