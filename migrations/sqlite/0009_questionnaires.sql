-- The questionnaire of any shape (`[questionnaire]`, or the source's 18
-- statements and comment): one row per answered questionnaire, with the
-- attention checks it failed, and one row per value answered (a multiple
-- choice has one per option chosen, `choice` 0, 1, ...). `position` is the
-- item's place in the questionnaire, `page` its page (1-based). The default
-- questionnaire also keeps its row of `surveys`, as before.
CREATE TABLE questionnaires (
    session_id       TEXT PRIMARY KEY REFERENCES sessions (id) ON DELETE CASCADE,
    submitted_at     TEXT NOT NULL,
    attention_failed BIGINT NOT NULL DEFAULT 0
);

CREATE TABLE survey_answers (
    session_id TEXT NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    item       TEXT NOT NULL,
    choice     BIGINT NOT NULL,
    position   BIGINT NOT NULL,
    page       BIGINT NOT NULL,
    kind       TEXT NOT NULL,
    answer     TEXT NOT NULL,
    PRIMARY KEY (session_id, item, choice)
);
CREATE INDEX survey_answers_in_order ON survey_answers (session_id, position, choice);

-- The questionnaires answered before this migration, in the same form.
INSERT INTO questionnaires (session_id, submitted_at, attention_failed)
    SELECT session_id, submitted_at, 0 FROM surveys;
INSERT INTO survey_answers (session_id, item, choice, position, page, kind, answer)
              SELECT session_id, 'q1',  0, 0,  1, 'likert', CAST(q1  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q2',  0, 1,  1, 'likert', CAST(q2  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q3',  0, 2,  1, 'likert', CAST(q3  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q4',  0, 3,  1, 'likert', CAST(q4  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q5',  0, 4,  1, 'likert', CAST(q5  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q6',  0, 5,  1, 'likert', CAST(q6  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q7',  0, 6,  1, 'likert', CAST(q7  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q8',  0, 7,  1, 'likert', CAST(q8  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q9',  0, 8,  1, 'likert', CAST(q9  AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q10', 0, 9,  1, 'likert', CAST(q10 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q11', 0, 10, 1, 'likert', CAST(q11 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q12', 0, 11, 1, 'likert', CAST(q12 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q13', 0, 12, 1, 'likert', CAST(q13 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q14', 0, 13, 1, 'likert', CAST(q14 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q15', 0, 14, 1, 'likert', CAST(q15 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q16', 0, 15, 1, 'likert', CAST(q16 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q17', 0, 16, 1, 'likert', CAST(q17 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'q18', 0, 17, 1, 'likert', CAST(q18 AS TEXT) FROM surveys
    UNION ALL SELECT session_id, 'comment', 0, 18, 1, 'text', comment FROM surveys WHERE comment <> '';
