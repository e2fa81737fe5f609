-- The language a session consented in (`crate::locale`): the tag of a
-- shipped language. Sessions from before languages were English.
ALTER TABLE sessions ADD COLUMN language TEXT NOT NULL DEFAULT 'en';
