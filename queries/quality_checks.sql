-- quality_checks: how many answers each quality policy keeps, and which rule drops the others.
--
-- One row per (policy, rule) for both policies (schemas/quality_policy.py),
-- policy 'paper' first: rule 'kept' (the answers the policy keeps), then the
-- rules of _quality.sql's judged_responses in the order it applies them:
-- 'flagged' (the source flagged it), 'cap' (after the participant's 10th
-- answer, Sec. IV-C), 'canonical_outside_valid' (strict only: the canonical
-- label not among the ticked labels). Every rule appears, 0 where it dropped
-- nothing; answers = responses of that rule, share = answers / all responses.
-- in_the_wild answers count (the cap leaves them alone).
WITH policies AS (
    SELECT * FROM (VALUES ('paper', 1), ('strict', 2)) AS t(policy, policy_ord)
),
rules AS (
    SELECT * FROM (VALUES ('kept', 0), ('flagged', 1), ('cap', 2),
                          ('canonical_outside_valid', 3)) AS t(rule, rule_ord)
),
judged AS (
    SELECT 'paper' AS policy, coalesce(dropped_by, 'kept') AS rule FROM judged_responses('paper')
    UNION ALL
    SELECT 'strict', coalesce(dropped_by, 'kept') FROM judged_responses('strict')
),
counted AS (
    SELECT policy, rule, count(*) AS n FROM judged GROUP BY ALL
)
SELECT p.policy, r.rule, coalesce(c.n, 0)::BIGINT AS answers,
       (coalesce(c.n, 0) / nullif((SELECT count(*) FROM responses), 0))::DOUBLE AS share
FROM policies AS p
CROSS JOIN rules AS r
LEFT JOIN counted AS c ON c.policy = p.policy AND c.rule = r.rule
ORDER BY p.policy_ord, r.rule_ord
