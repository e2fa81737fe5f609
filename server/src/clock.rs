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
    pub fn timestamp(&self) -> String {
        timestamp(self.now())
    }

    /// `minutes` ago, as stored (for "seen since" comparisons).
    pub fn minutes_ago(&self, minutes: u32) -> String {
        timestamp(self.now() - Duration::minutes(i64::from(minutes)))
    }

    /// Today's date, the finest time a raffle entry keeps.
    pub fn today(&self) -> String {
        self.now()
            .to_offset(time::UtcOffset::UTC)
            .format(DAY)
            .expect("a date formats")
    }
}

/// A stored time read back.
pub fn parse_timestamp(text: &str) -> Option<OffsetDateTime> {
    OffsetDateTime::parse(text, &time::format_description::well_known::Rfc3339).ok()
}

/// A time as the database and the exports hold it.
pub fn timestamp(t: OffsetDateTime) -> String {
    t.to_offset(time::UtcOffset::UTC)
        .format(TIMESTAMP)
        .expect("a time formats")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_are_utc_iso_8601_with_milliseconds() {
        let clock = Clock::manual(time::macros::datetime!(2026-12-15 10:20:30.123456 +02:00));
        assert_eq!(clock.timestamp(), "2026-12-15T08:20:30.123Z");
        assert_eq!(clock.today(), "2026-12-15");
        clock.advance(Duration::minutes(90));
        assert_eq!(clock.minutes_ago(30), "2026-12-15T09:20:30.123Z");
        let read = parse_timestamp(&clock.timestamp()).unwrap();
        assert_eq!(timestamp(read), clock.timestamp());
    }
}
