//! Token buckets per key (an address, a session), on governor: the
//! server's rate limits and the per-session batch rate share them.

use std::num::NonZeroU32;
use std::time::Duration;

use crate::config::RateLimit;

/// A token bucket per key: `limit.burst` at once, then one every
/// `limit.replenish_ms` (also the per-session batch rate, `caps`).
pub fn keyed<K: Clone + Eq + std::hash::Hash>(limit: RateLimit) -> governor::DefaultKeyedRateLimiter<K> {
    // The settings' `validate` made both at least 1.
    let burst = NonZeroU32::new(limit.burst.max(1)).expect("at least 1");
    let quota = governor::Quota::with_period(Duration::from_millis(limit.replenish_ms.max(1)))
        .expect("a positive period")
        .allow_burst(burst);
    governor::RateLimiter::keyed(quota)
}

/// The wait in whole seconds, rounded up and at least 1 (`Retry-After: 0`
/// would invite an immediate retry).
pub fn retry_after_secs(wait: Duration) -> u64 {
    (wait.as_secs() + u64::from(wait.subsec_nanos() > 0)).max(1)
}
