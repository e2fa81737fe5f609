//! The server's clock, behind one type so that tests can set the time
//! (abandoned sessions, "active now") instead of waiting for it.

use std::sync::{Arc, Mutex};

use time::format_description::FormatItem;
use time::macros::format_description;
use time::{Duration, OffsetDateTime};

/// UTC, ISO 8601, milliseconds: sorts as text, so SQL compares it directly.
const TIMESTAMP: &[FormatItem<'static>] =
    format_description!("[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:3]Z");
const DAY: &[FormatItem<'static>] = format_description!("[year]-[month]-[day]");

#[derive(Debug, Clone, Default)]
pub enum Clock {
    /// The real time.
    #[default]
    System,
    /// A time that only moves when told (tests).
    Manual(Arc<Mutex<OffsetDateTime>>),
}

impl Clock {
    pub fn manual(start: OffsetDateTime) -> Clock {
        Clock::Manual(Arc::new(Mutex::new(start)))
    }

    pub fn now(&self) -> OffsetDateTime {
        match self {
            Clock::System => OffsetDateTime::now_utc(),
            Clock::Manual(t) => *t.lock().expect("clock lock"),
        }
    }

    /// Moves a manual clock forward; the system clock ignores it.
    pub fn advance(&self, by: Duration) {
        if let Clock::Manual(t) = self {
            let mut t = t.lock().expect("clock lock");
            *t += by;
        }
    }

    /// Now, as stored.
    pub fn timestamp(&self) -> Timestamp {
        Timestamp::new(self.now())
    }

    /// `minutes` ago, as stored (for "seen since" comparisons).
    pub fn minutes_ago(&self, minutes: u32) -> Timestamp {
        Timestamp::new(self.now() - Duration::minutes(i64::from(minutes)))
    }

    /// Today's date, the finest time a raffle entry keeps.
    pub fn today(&self) -> String {
        self.now()
            .to_offset(time::UtcOffset::UTC)
            .format(DAY)
            .expect("a date formats")
    }
}

/// A time as the database and the exports hold it: UTC, to the millisecond
/// (finer parts are dropped, as the text drops them). Its text
/// ([`Display`](std::fmt::Display)) is ISO 8601 with milliseconds and `Z`,
/// `2026-12-15T08:20:30.123Z`, the stored form; since every stored time has
/// that form, times compare in SQL as text exactly as they do here as values.
/// (The store reads and writes it as that text: `store::types`.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Timestamp(OffsetDateTime);

impl Timestamp {
    /// `t` in UTC, to the millisecond.
    pub fn new(t: OffsetDateTime) -> Timestamp {
        let t = t.to_offset(time::UtcOffset::UTC);
        let millis = t.millisecond();
        Timestamp(
            t.replace_nanosecond(u32::from(millis) * 1_000_000)
                .expect("whole milliseconds are a valid nanosecond"),
        )
    }

    /// A stored time read back (any RFC 3339 time; the stored form is one).
    pub fn parse(text: &str) -> Option<Timestamp> {
        OffsetDateTime::parse(text, &time::format_description::well_known::Rfc3339)
            .ok()
            .map(Timestamp::new)
    }

    pub fn time(self) -> OffsetDateTime {
        self.0
    }
}

impl std::fmt::Display for Timestamp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let text = self.0.format(TIMESTAMP).map_err(|_| std::fmt::Error)?;
        f.write_str(&text)
    }
}

crate::text::from_str_by!(Timestamp, "a stored time (UTC, ISO 8601)", Timestamp::parse);

/// As its text (the overview's JSON, the pages).
impl serde::Serialize for Timestamp {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_are_utc_iso_8601_with_milliseconds() {
        let clock = Clock::manual(time::macros::datetime!(2026-12-15 10:20:30.123456 +02:00));
        assert_eq!(clock.timestamp().to_string(), "2026-12-15T08:20:30.123Z");
        assert_eq!(clock.today(), "2026-12-15");
        clock.advance(Duration::minutes(90));
        assert_eq!(clock.minutes_ago(30).to_string(), "2026-12-15T09:20:30.123Z");
        let read = Timestamp::parse(&clock.timestamp().to_string()).unwrap();
        assert_eq!(read, clock.timestamp());
        assert_eq!(read.to_string(), clock.timestamp().to_string());
    }

    #[test]
    fn timestamps_compare_as_their_stored_text_does() {
        // The same millisecond is the same time, whatever the finer parts.
        let clock = Clock::manual(time::macros::datetime!(2026-12-15 10:20:30.123900 UTC));
        let seen = clock.timestamp();
        clock.advance(Duration::microseconds(50));
        assert_eq!(clock.timestamp(), seen);
        clock.advance(Duration::milliseconds(1));
        assert!(seen < clock.timestamp());
        assert!(seen.to_string() < clock.timestamp().to_string());
    }

    #[test]
    fn a_stored_time_reads_back_to_the_same_text() {
        for text in ["2026-01-02T03:04:05.000Z", "1999-12-31T23:59:59.999Z"] {
            assert_eq!(Timestamp::parse(text).unwrap().to_string(), text);
        }
        assert_eq!(Timestamp::parse("yesterday"), None);
    }
}
