-- _quality: the quality policy (schemas/quality_policy.py), applied in this one place;
-- connect() creates it, every query that counts answers reads it.
--
-- judged_responses(policy) (table macro): every row of responses, with
--   dropped_by  NULL when the answer is kept under the policy, else the first
--               rule that drops it, read from the reasons ingest wrote in
--               quality_reason ('; '-separated):
--               'flagged'  a reason other than the two below: the source's own
--                          flag (a file's passed_quality_checks, the web
--                          survey's video and attention checks);
--               'cap'      the participant's answers after their 10th
--                          (Sec. IV-C: "a maximum of 10 surveys"; ingest flags
--                          them, by submitted_at, earlier batches first);
--               'canonical_outside_valid'  policy 'strict' only: the canonical
--                          label not among the ticked labels (the project's rule);
--   passes      dropped_by IS NULL.
-- policy: 'paper' | 'strict' (anything else is an error). The reasons are
-- written in by connect() from schemas/quality_policy.py.
CREATE MACRO judged_responses(policy) AS TABLE
WITH judged AS (
    SELECT r.*,
        CASE
            WHEN policy NOT IN ('paper', 'strict')
                THEN error('unknown quality policy ' || policy || ' (choose paper or strict)')
            WHEN r.passed_quality_checks THEN NULL
            WHEN len(list_filter(string_split(coalesce(r.quality_reason, ''), '; '),
                                 reason -> reason NOT IN ('{over_cap}', '{canonical_outside_valid}'))) > 0
                THEN 'flagged'
            WHEN list_contains(string_split(r.quality_reason, '; '), '{over_cap}') THEN 'cap'
            WHEN policy = 'strict' THEN 'canonical_outside_valid'
        END AS dropped_by
    FROM responses AS r
)
SELECT *, dropped_by IS NULL AS passes FROM judged;
