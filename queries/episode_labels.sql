-- episode_labels: the labels of each episode, aggregated over its responses by majority vote.
--
-- One row per episode with at least $min_responses included responses:
--   responses        how many included responses rated the episode
--   labels           the valid labels ticked by more than $majority of those
--                    responses (strictly more: 2 of 4 is not a majority), in
--                    label_order; an empty list when none is
--   canonical_label  the most chosen canonical label (ties: the earlier in
--                    label_order); canonical_votes how many chose it
--   object_id        from episodes (NULL when the episode is not in the lake)
-- Responses with no valid labels count in the denominator.
--
-- @param majority DOUBLE = 0.5 : a label is kept when its share of the responses is above this
-- @param min_responses INTEGER = 1 : only episodes with at least this many responses
-- @param passed_only BOOLEAN = true : only responses the quality policy keeps
-- @param quality_policy VARCHAR = 'paper' : which answers pass: paper (Sec. IV-C) or strict (_quality.sql)
WITH included AS (
    SELECT response_id, episode_id, canonical_label
    FROM judged_responses($quality_policy)
    WHERE episode_id IS NOT NULL AND (passes OR NOT $passed_only)
),
vocab AS (
    SELECT label_id, rank + 1 AS ord FROM label_rank
),
per_episode AS (
    SELECT episode_id, count(*) AS responses FROM included GROUP BY episode_id
),
ticks AS (
    SELECT i.episode_id, v.label_id, v.ord, count(DISTINCT rl.response_id) AS votes
    FROM response_labels AS rl
    JOIN included AS i ON i.response_id = rl.response_id
    JOIN vocab AS v ON v.label_id = rl.label
    GROUP BY ALL
),
majority_labels AS (
    SELECT t.episode_id, list(t.label_id ORDER BY t.ord) AS labels
    FROM ticks AS t
    JOIN per_episode AS e USING (episode_id)
    WHERE t.votes > $majority * e.responses
    GROUP BY t.episode_id
),
canonical AS (
    SELECT i.episode_id, i.canonical_label, count(*) AS votes,
           row_number() OVER (
               PARTITION BY i.episode_id ORDER BY count(*) DESC, min(v.ord), i.canonical_label
           ) AS rank
    FROM included AS i
    LEFT JOIN vocab AS v ON v.label_id = i.canonical_label
    WHERE i.canonical_label IS NOT NULL
    GROUP BY i.episode_id, i.canonical_label
)
SELECT
    e.episode_id,
    ep.object_id,
    e.responses::BIGINT AS responses,
    coalesce(m.labels, []::VARCHAR[]) AS labels,
    c.canonical_label,
    coalesce(c.votes, 0)::BIGINT AS canonical_votes
FROM per_episode AS e
LEFT JOIN episodes AS ep ON ep.episode_id = e.episode_id
LEFT JOIN majority_labels AS m ON m.episode_id = e.episode_id
LEFT JOIN canonical AS c ON c.episode_id = e.episode_id AND c.rank = 1
WHERE e.responses >= $min_responses
ORDER BY e.episode_id
