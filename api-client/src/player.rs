//! Simulated participants through the real API: consent, a session played
//! by `shared::simulate` with the condition, seed and timing the server
//! assigned, its log sent in numbered batches, the questionnaire. The one
//! implementation behind `sophie simulate --into` (every failure but a 429
//! is final) and the load tool's bots (which also send again what a killed
//! server never answered, and pace their batches; with several servers of
//! one study, [`Player::with_failover`], the next one at once). An
//! [`Observer`] sees each batch acknowledged and each request sent again.

use std::fmt;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared::api::{BatchAccepted, EventBatch, SessionCreated, SurveyStored};
use shared::simulate::{Plan, SimTiming, StopRule, Teacher};
use shared::{Condition, Event, Variant, World};

use crate::client::{ApiClient, ClientError, Session};

/// The longest a 429's `Retry-After` is waited for.
pub const LONGEST_RETRY_AFTER: Duration = Duration::from_secs(60);

/// Which failures a player sends again, and how long it waits between.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    /// Also send again what got no answer or a 5xx (else only 429s are waited out).
    pub transient: bool,
    /// The first wait; each next one doubles, up to `longest_wait` (±20% each).
    pub first_wait: Duration,
    pub longest_wait: Duration,
    /// Stop after failing this long (from the first attempt); `None`: never.
    pub give_up_after: Option<Duration>,
}

impl RetryPolicy {
    /// A 429 is waited out as its `Retry-After` says (at most a minute);
    /// every other failure is final. A researcher's rehearsal of a study.
    pub const LIMITS_ONLY: RetryPolicy = RetryPolicy {
        transient: false,
        first_wait: Duration::from_secs(1),
        longest_wait: LONGEST_RETRY_AFTER,
        give_up_after: None,
    };

    /// Also no answer and 5xx, from 50 ms to 2 s apart, for at most a
    /// minute: the load tool, whose server is killed and started again.
    pub const THROUGH_OUTAGES: RetryPolicy = RetryPolicy {
        transient: true,
        first_wait: Duration::from_millis(50),
        longest_wait: Duration::from_secs(2),
        give_up_after: Some(Duration::from_secs(60)),
    };
}

/// How a player sends a session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlayOptions {
    /// Events per batch.
    pub batch_size: usize,
    /// From one batch's start to the next one's (zero: as fast as answered).
    pub interval: Duration,
    pub retry: RetryPolicy,
    /// Seed of the waits' jitter.
    pub seed: u64,
}

impl Default for PlayOptions {
    /// Batches of 64 events (a few seconds of play, as the browser sends
    /// them), no pause, [`RetryPolicy::LIMITS_ONLY`].
    fn default() -> Self {
        PlayOptions {
            batch_size: 64,
            interval: Duration::ZERO,
            retry: RetryPolicy::LIMITS_ONLY,
            seed: 0,
        }
    }
}

/// A request a player makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    Consent,
    Batch(u64),
    Survey,
}

impl fmt::Display for Request {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Request::Consent => f.write_str("consent"),
            Request::Batch(seq) => write!(f, "batch {seq}"),
            Request::Survey => f.write_str("survey"),
        }
    }
}

/// Why a simulated participant stopped.
#[derive(Debug, thiserror::Error)]
pub enum PlayError {
    /// A failure the policy does not retry (a 4xx but 429, or any with
    /// [`RetryPolicy::LIMITS_ONLY`]).
    #[error("{request}: {source}")]
    Refused {
        request: Request,
        #[source]
        source: Box<ClientError>,
    },
    /// Failures retried for longer than [`RetryPolicy::give_up_after`].
    #[error("{request}: still failing after {failing_for:.1?}: {source}")]
    GaveUp {
        request: Request,
        failing_for: Duration,
        #[source]
        source: Box<ClientError>,
    },
    /// The server assigned a condition or variant this client does not know.
    #[error("the server assigned the {what} `{value}`, which this client does not know")]
    Unknown { what: &'static str, value: String },
}

impl PlayError {
    /// The request that failed, if one did.
    pub fn request(&self) -> Option<Request> {
        match self {
            PlayError::Refused { request, .. } | PlayError::GaveUp { request, .. } => Some(*request),
            PlayError::Unknown { .. } => None,
        }
    }

    /// The last failure, if it was the server's or the network's.
    pub fn client_error(&self) -> Option<&ClientError> {
        match self {
            PlayError::Refused { source, .. } | PlayError::GaveUp { source, .. } => Some(source),
            PlayError::Unknown { .. } => None,
        }
    }
}

/// When an acknowledged batch went out.
#[derive(Debug, Clone, Copy)]
pub struct Delivery {
    /// Before its first attempt.
    pub sent_at: Instant,
    /// The attempt that was answered: request to answer.
    pub round_trip: Duration,
    pub attempts: u32,
    /// Which of the player's clients answered (always 0 but with
    /// [`Player::with_failover`]).
    pub client: usize,
}

/// What a player tells while it plays; every method has a default that does nothing.
pub trait Observer {
    /// A session was created (by [`Player::consent`]).
    fn consented(&mut self, created: &SessionCreated) {
        let _ = created;
    }

    /// Asked before each batch (after its predecessor's answer); `false`
    /// ends the session there, its batches so far stored.
    fn may_send(&mut self, seq: u64) -> bool {
        let _ = seq;
        true
    }

    /// Batch `seq` goes out now (after the pacing wait).
    fn sending(&mut self, seq: u64, at: Instant) {
        let _ = (seq, at);
    }

    /// A request failed and is sent again.
    fn retrying(&mut self, request: Request, error: &ClientError) {
        let _ = (request, error);
    }

    /// A batch of `events` was answered 200 (perhaps `duplicate: true`).
    fn acknowledged(&mut self, events: &[Event], answer: &BatchAccepted, delivery: &Delivery) {
        let _ = (events, answer, delivery);
    }
}

/// Observes nothing.
impl Observer for () {}

/// What [`Player::send_log`] got stored.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Delivered {
    pub batches: u64,
    /// Events of the acknowledged batches (`accepted`).
    pub events: u64,
    /// Answers `duplicate: true`: stored before, the first answer lost.
    pub duplicates: u64,
    /// Every batch was sent (the [`Observer`] did not stop it).
    pub complete: bool,
}

/// One simulated participant's session, as played by [`Player::play_session`].
#[derive(Debug, Clone)]
pub struct Played {
    pub created: SessionCreated,
    pub condition: Condition,
    pub variant: Variant,
    /// Events of the simulated log.
    pub events: usize,
    pub delivered: Delivered,
}

impl Played {
    pub fn session(&self) -> Session {
        Session::from(&self.created)
    }
}

/// The condition and variant the server assigned, as `shared`'s types.
pub fn assignment(created: &SessionCreated) -> Result<(Condition, Variant), PlayError> {
    let condition = created.condition.parse().map_err(|_| PlayError::Unknown {
        what: "condition",
        value: created.condition.clone(),
    })?;
    let variant = created.variant.parse().map_err(|_| PlayError::Unknown {
        what: "variant",
        value: created.variant.clone(),
    })?;
    Ok((condition, variant))
}

/// The plan of a bot for a created session: its condition and seed, and its
/// own timing (the server checks gaze lengths and the time between actions).
pub fn plan(
    created: &SessionCreated,
    teacher: Teacher,
    stop: StopRule,
) -> Result<(Plan, Variant), PlayError> {
    let (condition, variant) = assignment(created)?;
    let plan = Plan {
        condition,
        teacher: teacher.profile(),
        seed: created.config.seed,
        timing: SimTiming::from(&created.config),
        stop,
    };
    Ok((plan, variant))
}

/// Plays simulated participants into one server, or into several that
/// serve one study.
#[derive(Debug, Clone)]
pub struct Player {
    /// Never empty; requests go to `clients[at]`.
    clients: Vec<ApiClient>,
    at: usize,
    options: PlayOptions,
    rng: ChaCha8Rng,
}

impl Player {
    pub fn new(client: ApiClient, options: PlayOptions) -> Player {
        Player::with_failover(vec![client], options)
    }

    /// A player of several servers of one study (processes on one
    /// database), the first one first: a request that gets no answer or a
    /// 5xx, where the policy sends it again, goes to the next one at once,
    /// and the policy's wait comes only once every one has failed it in
    /// turn; a 429 is waited out where it came from. A session stays where
    /// its last request was answered; the next consent starts at the first.
    ///
    /// # Panics
    /// With no client.
    pub fn with_failover(clients: Vec<ApiClient>, options: PlayOptions) -> Player {
        assert!(!clients.is_empty(), "a player needs a server");
        Player {
            clients,
            at: 0,
            rng: ChaCha8Rng::seed_from_u64(options.seed),
            options,
        }
    }

    /// The client the next request goes to.
    pub fn client(&self) -> &ApiClient {
        &self.clients[self.at]
    }

    pub fn options(&self) -> &PlayOptions {
        &self.options
    }

    /// A new session, consent given (asked of the first client first).
    pub async fn consent(&mut self, observer: &mut impl Observer) -> Result<SessionCreated, PlayError> {
        self.at = 0;
        let (created, _) = self
            .retried(Request::Consent, observer, |client| client.create_session())
            .await?;
        observer.consented(&created);
        Ok(created)
    }

    /// Sends `log` in batches numbered from 0, each after the previous one's
    /// answer, paced by [`PlayOptions::interval`].
    pub async fn send_log(
        &mut self,
        session: &Session,
        log: &[Event],
        observer: &mut impl Observer,
    ) -> Result<Delivered, PlayError> {
        let mut delivered = Delivered::default();
        let mut next = Instant::now();
        for (seq, events) in log.chunks(self.options.batch_size.max(1)).enumerate() {
            let seq = seq as u64;
            if !observer.may_send(seq) {
                return Ok(delivered);
            }
            tokio::time::sleep_until(next.into()).await;
            next = Instant::now() + self.options.interval;
            let sent_at = Instant::now();
            observer.sending(seq, sent_at);
            let batch = EventBatch {
                seq,
                events: events.iter().collect::<Vec<&Event>>(),
            };
            let body = serde_json::to_vec(&batch).expect("a batch serialises");
            let (answer, (round_trip, attempts)) = self
                .retried(Request::Batch(seq), observer, |client| {
                    client.post_batch_body(session, body.clone())
                })
                .await?;
            delivered.batches += 1;
            delivered.events += answer.accepted as u64;
            delivered.duplicates += u64::from(answer.duplicate);
            let delivery = Delivery {
                sent_at,
                round_trip,
                attempts,
                client: self.at,
            };
            observer.acknowledged(events, &answer, &delivery);
        }
        delivered.complete = true;
        Ok(delivered)
    }

    /// The questionnaire.
    pub async fn survey(
        &mut self,
        session: &Session,
        survey: &(impl serde::Serialize + Sync),
        observer: &mut impl Observer,
    ) -> Result<SurveyStored, PlayError> {
        let (stored, _) = self
            .retried(Request::Survey, observer, |client| {
                client.post_survey(session, survey)
            })
            .await?;
        Ok(stored)
    }

    /// `attempt` with this player's client, sent again as its
    /// [`RetryPolicy`] says (see [`retrying`]), to the next client first
    /// when there are several.
    async fn retried<'p, T, F, Fut>(
        &'p mut self,
        request: Request,
        observer: &mut impl Observer,
        mut attempt: F,
    ) -> Result<(T, (Duration, u32)), PlayError>
    where
        F: FnMut(&'p ApiClient) -> Fut,
        Fut: Future<Output = Result<T, ClientError>>,
    {
        let Player {
            clients,
            at,
            options,
            rng,
        } = self;
        let clients = &*clients;
        // Atomic only so that the player's futures stay `Send`.
        let current = AtomicUsize::new(*at);
        let mut failed_in_turn = 0;
        let next_client = || {
            if clients.len() < 2 {
                return false;
            }
            current.store(
                (current.load(Ordering::Relaxed) + 1) % clients.len(),
                Ordering::Relaxed,
            );
            failed_in_turn += 1;
            failed_in_turn % clients.len() != 0
        };
        let answered = retrying(
            &options.retry,
            rng,
            request,
            observer,
            || attempt(&clients[current.load(Ordering::Relaxed)]),
            next_client,
        )
        .await;
        *at = current.into_inner();
        answered
    }

    /// Consent, then the whole session `teacher` plays for the condition and
    /// seed the server assigned, sent in batches (no questionnaire).
    pub async fn play_session(
        &mut self,
        teacher: Teacher,
        stop: StopRule,
        observer: &mut impl Observer,
    ) -> Result<Played, PlayError> {
        let created = self.consent(observer).await?;
        let (plan, variant) = plan(&created, teacher, stop)?;
        let log = shared::simulate::play(World::get(variant), &plan);
        let delivered = self.send_log(&Session::from(&created), &log, observer).await?;
        Ok(Played {
            condition: plan.condition,
            variant,
            events: log.len(),
            delivered,
            created,
        })
    }
}

/// Calls `attempt` until it succeeds or fails in a way `policy` does not
/// retry; the answer, with the answered attempt's round trip and the
/// attempts made. After a failure that is not a 429, `elsewhere` may move
/// the attempts on (to another server) and say to go again at once.
async fn retrying<T, F, Fut>(
    policy: &RetryPolicy,
    rng: &mut ChaCha8Rng,
    request: Request,
    observer: &mut impl Observer,
    mut attempt: F,
    mut elsewhere: impl FnMut() -> bool,
) -> Result<(T, (Duration, u32)), PlayError>
where
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, ClientError>>,
{
    let started = Instant::now();
    let mut backoff = policy.first_wait;
    let mut attempts = 0;
    loop {
        attempts += 1;
        let began = Instant::now();
        let error = match attempt().await {
            Ok(answer) => return Ok((answer, (began.elapsed(), attempts))),
            Err(error) => error,
        };
        let limited = error.is_rate_limited();
        if !(limited || (policy.transient && error.is_transient())) {
            return Err(PlayError::Refused {
                request,
                source: Box::new(error),
            });
        }
        let failing_for = started.elapsed();
        if policy.give_up_after.is_some_and(|limit| failing_for > limit) {
            return Err(PlayError::GaveUp {
                request,
                failing_for,
                source: Box::new(error),
            });
        }
        observer.retrying(request, &error);
        if !limited && elsewhere() {
            continue;
        }
        let wait = match error.retry_after().filter(|_| limited) {
            // The server said how long: as it says.
            Some(asked) => asked.clamp(Duration::from_secs(1), LONGEST_RETRY_AFTER),
            None => backoff.mul_f64(0.8 + 0.4 * rng.random::<f64>()),
        };
        tokio::time::sleep(wait).await;
        backoff = (backoff * 2).min(policy.longest_wait);
    }
}
