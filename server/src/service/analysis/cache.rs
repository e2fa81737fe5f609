//! The analysis computed once per version of the study's data, not once per
//! request: `/admin/analysis` as HTML, JSON and CSV, and each of its
//! figures, are answered from one [`Analysis`] while the data stays the
//! same.
//!
//! The version is read from the database at every request, so that several
//! processes sharing one PostgreSQL database each see every change made
//! through any of them: it is a digest of everything the analysis reads
//! ([`DataVersion::of`]): each session's id, condition, variant, number of
//! stored events (its log is append-only, so the count names the log) and
//! exclusion, and each questionnaire's answers. Reading those rows is a
//! small query; what is saved is the replay of every log and the
//! permutation tests. Nothing invalidates the cache from inside the
//! process: a new session, a batch, an exclusion, a withdrawal or a
//! questionnaire changes the digest, and the next request computes anew.
//!
//! What is kept, each bounded:
//! - each session's measures, by its id and number of events: a change of
//!   the data replays only the sessions whose logs grew; sessions no
//!   longer stored are dropped at each load;
//! - the analyses, by data version and request ([`Key`]), the
//!   [`DEFAULT_CAPACITY`] most recently used. Requests for one key that
//!   arrive together wait for one computation;
//! - the permutation tests' results ([`Tests`]), by what each one's result
//!   is a function of. A computation (off the async runtime) runs the tests
//!   it needs (nearly all of its time) on every core, and takes the others'
//!   results from there: a new session, questionnaire or exclusion changes
//!   the groups of one or two conditions, and the tables of the others are
//!   not tested again.
//!
//! The figures are those an uncached computation gives from the same rows,
//! byte for byte: the measures are a function of the log, and the report
//! of its inputs (the permutation tests are seeded per row).

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use futures_util::{StreamExt, TryStreamExt};
use sha2::{Digest, Sha256};
use shared::{Condition, Measures, Variant};
use study::analysis::{PermutationJob, Report, Request, SessionInput, SurveyInput};
use study::ranks::PermutationTest;
use study::stats::Hypothesis;
use tokio::sync::OnceCell;

use super::{AnalysisError, Figure};
use crate::domain::SessionId;
use crate::store::{SessionRow, Store, SurveyExport};

/// Analyses kept (one per data version and request), the least recently
/// used dropped first.
pub const DEFAULT_CAPACITY: usize = 16;

/// Logs replayed together on the cores (their bodies in memory at once).
const REPLAYS_PER_TURN: usize = 32;

/// Logs read from the database at once.
const READS_AT_ONCE: usize = 4;

/// Permutation tests' results kept (a report has about 70); beyond, the
/// memory of them starts over.
const KEPT_TESTS: usize = 4096;

/// A digest of the stored data the analysis reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DataVersion([u8; 16]);

impl DataVersion {
    /// The version of these sessions (in the order the store gives them)
    /// and questionnaires: every value the analysis reads from them, each
    /// field framed by its length so that no two data give one text.
    pub fn of(sessions: &[SessionRow], surveys: &[SurveyExport]) -> DataVersion {
        let mut hash = Sha256::new();
        let mut text = |value: &str| {
            hash.update((value.len() as u64).to_le_bytes());
            hash.update(value.as_bytes());
        };
        text("sessions");
        for s in sessions {
            text(&s.id.to_string());
            text(s.condition.name());
            text(s.variant.name());
            text(&s.event_count.to_string());
            match (s.excluded, &s.exclusion_reason) {
                (false, _) => text("included"),
                (true, None) => text("excluded"),
                (true, Some(reason)) => {
                    text("excluded because");
                    text(reason);
                }
            }
        }
        text("surveys");
        for v in surveys {
            text(&v.session_id.to_string());
            text(v.condition.name());
            let answers: Vec<String> = v.answers.iter().map(i64::to_string).collect();
            text(&answers.join(","));
        }
        let digest = hash.finalize();
        let mut version = [0; 16];
        version.copy_from_slice(&digest[..16]);
        DataVersion(version)
    }
}

/// What one analysis is computed from: the data's version, and every
/// parameter of the request that changes a figure (the pair, whether
/// unfinished sessions count, the directions, the study's conditions, the
/// resamples; the questionnaire's statements too). The format is not in
/// it: HTML, JSON and CSV are drawn from one analysis.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Key {
    version: DataVersion,
    /// The request and the statements in canonical JSON.
    request: String,
}

impl Key {
    pub fn new(version: DataVersion, request: &Request, statements: &[String]) -> Key {
        Key {
            version,
            request: serde_json::to_string(&(request, statements)).expect("a request serialises"),
        }
    }
}

/// One computed analysis: the report and what is drawn from it.
#[derive(Debug)]
pub struct Analysis {
    pub report: Report,
    /// [`super::figures`] of the report.
    pub figures: Vec<Figure>,
}

impl Analysis {
    /// The whole computation, on the calling thread (and the permutation
    /// tests on every core, each one not in `tests` yet).
    pub fn compute(
        sessions: &[SessionInput],
        surveys: &[SurveyInput],
        statements: &[String],
        request: &Request,
        tests: &Tests,
    ) -> Analysis {
        let report =
            study::analysis::report_with(sessions, surveys, statements, request, |jobs| tests.run(jobs));
        Analysis {
            figures: super::figures(&report, sessions),
            report,
        }
    }
}

/// The permutation tests run, by a digest of what each one's result is a
/// function of (its groups' values, bit for bit and in order, its
/// hypothesis, resamples and seed), at most [`KEPT_TESTS`].
#[derive(Debug, Default)]
pub struct Tests {
    results: Mutex<HashMap<[u8; 32], Option<PermutationTest>>>,
    /// Tests run since the start (not taken from `results`).
    run: AtomicU64,
}

impl Tests {
    /// Each job's result, in order: kept, or run (in parallel) and kept.
    pub fn run(&self, jobs: &[PermutationJob]) -> Vec<Option<PermutationTest>> {
        use rayon::prelude::*;
        let digests: Vec<[u8; 32]> = jobs.iter().map(digest).collect();
        let kept: Vec<Option<Option<PermutationTest>>> = {
            let results = self.results.lock().expect("permutation tests lock");
            digests.iter().map(|d| results.get(d).copied()).collect()
        };
        let tests: Vec<Option<PermutationTest>> = jobs
            .par_iter()
            .zip(&kept)
            .map(|(job, kept)| {
                kept.unwrap_or_else(|| {
                    self.run.fetch_add(1, Ordering::Relaxed);
                    job.run()
                })
            })
            .collect();
        let mut results = self.results.lock().expect("permutation tests lock");
        if results.len() + jobs.len() > KEPT_TESTS {
            results.clear();
        }
        results.extend(digests.into_iter().zip(tests.iter().copied()));
        tests
    }

    /// How many tests were run since the start.
    pub fn runs(&self) -> u64 {
        self.run.load(Ordering::Relaxed)
    }
}

/// What a permutation test's result is a function of, as a digest.
fn digest(job: &PermutationJob) -> [u8; 32] {
    let mut hash = Sha256::new();
    for group in [&job.a, &job.b] {
        hash.update((group.len() as u64).to_le_bytes());
        for v in group.iter() {
            hash.update(v.to_bits().to_le_bytes());
        }
    }
    hash.update([match job.hypothesis {
        Hypothesis::Less => 0u8,
        Hypothesis::Greater => 1,
    }]);
    hash.update(job.resamples.to_le_bytes());
    hash.update(job.seed.to_le_bytes());
    hash.finalize().into()
}

/// At most `capacity` values, the least recently used dropped first (a
/// few entries: a list is quicker than anything cleverer).
#[derive(Debug)]
struct Bounded<K, V> {
    capacity: usize,
    /// Least recently used first.
    entries: Vec<(K, V)>,
}

impl<K: PartialEq, V: Clone> Bounded<K, V> {
    fn new(capacity: usize) -> Bounded<K, V> {
        Bounded {
            capacity: capacity.max(1),
            entries: Vec::new(),
        }
    }

    /// The value of `key`, made by `make` (and the least recently used one
    /// dropped if there is no room) if there is none; `key` becomes the most
    /// recently used.
    fn get_or_insert_with(&mut self, key: K, make: impl FnOnce() -> V) -> V {
        let entry = match self.entries.iter().position(|(k, _)| *k == key) {
            Some(i) => self.entries.remove(i),
            None => {
                if self.entries.len() >= self.capacity {
                    self.entries.remove(0);
                }
                (key, make())
            }
        };
        let value = entry.1.clone();
        self.entries.push(entry);
        value
    }

    fn len(&self) -> usize {
        self.entries.len()
    }

    #[cfg(test)]
    fn contains(&self, key: &K) -> bool {
        self.entries.iter().any(|(k, _)| k == key)
    }
}

/// A session's measures as of its `event_count` events.
#[derive(Debug, Clone)]
struct Replayed {
    event_count: i64,
    condition: Condition,
    variant: Variant,
    measures: Measures,
}

type Slot = Arc<OnceCell<Arc<Analysis>>>;

#[derive(Debug)]
struct Inner {
    analyses: Mutex<Bounded<Key, Slot>>,
    /// Each stored session's measures (held while a load replays, so that
    /// two loads do not replay the same logs).
    measures: tokio::sync::Mutex<HashMap<SessionId, Replayed>>,
    /// Analyses computed since the start.
    computed: AtomicU64,
    tests: Tests,
}

/// The analyses of one study; cheap to clone (one cache per process).
#[derive(Debug, Clone)]
pub struct AnalysisCache {
    inner: Arc<Inner>,
}

impl Default for AnalysisCache {
    fn default() -> AnalysisCache {
        AnalysisCache::with_capacity(DEFAULT_CAPACITY)
    }
}

impl AnalysisCache {
    pub fn with_capacity(capacity: usize) -> AnalysisCache {
        AnalysisCache {
            inner: Arc::new(Inner {
                analyses: Mutex::new(Bounded::new(capacity)),
                measures: tokio::sync::Mutex::default(),
                computed: AtomicU64::new(0),
                tests: Tests::default(),
            }),
        }
    }

    /// The analysis of the study's data as stored now: from the cache if
    /// this request was computed for this version of the data, else
    /// computed (once, whoever else asks meanwhile), off the async
    /// runtime's threads.
    pub async fn analysis(
        &self,
        store: &Store,
        statements: &[String],
        request: &Request,
        include_pilots: bool,
    ) -> Result<Arc<Analysis>, AnalysisError> {
        self.analysis_of(
            store,
            &super::SurveyPlan::source(statements),
            request,
            include_pilots,
        )
        .await
    }

    /// [`Analyses::analysis`] of a study's questionnaire as `plan` reads
    /// it: its Likert items and their directions, its exclusion rule.
    pub async fn analysis_of(
        &self,
        store: &Store,
        plan: &super::SurveyPlan,
        request: &Request,
        include_pilots: bool,
    ) -> Result<Arc<Analysis>, AnalysisError> {
        let statements = &plan.statements[..];
        let mut request = request.clone();
        request.survey_directions = plan.directions.clone();
        let request = &request;
        let (rows, surveys) = read(store, plan, include_pilots).await?;
        let key = Key::new(DataVersion::of(&rows, &surveys), request, statements);
        let slot = self
            .inner
            .analyses
            .lock()
            .expect("analysis cache lock")
            .get_or_insert_with(key, Slot::default);
        let analysis = slot
            .get_or_try_init(|| async {
                let mut sessions = self.session_inputs(store, &rows).await?;
                plan.exclude_failed(store, &mut sessions).await?;
                let surveys: Vec<SurveyInput> = surveys.into_iter().map(super::survey_input).collect();
                let (statements, request) = (statements.to_vec(), request.clone());
                let inner = Arc::clone(&self.inner);
                let analysis = blocking(move || {
                    Analysis::compute(&sessions, &surveys, &statements, &request, &inner.tests)
                })
                .await;
                self.inner.computed.fetch_add(1, Ordering::Relaxed);
                Ok::<_, AnalysisError>(Arc::new(analysis))
            })
            .await?;
        Ok(Arc::clone(analysis))
    }

    /// The sessions as the analysis reads them, in the rows' order: the
    /// measures of a log seen before from the cache, the others by replay
    /// of the first `event_count` stored events (the rows' version, even if
    /// a batch was stored since), on every core.
    async fn session_inputs(
        &self,
        store: &Store,
        rows: &[SessionRow],
    ) -> Result<Vec<SessionInput>, AnalysisError> {
        let mut cache = self.inner.measures.lock().await;
        let mut partial = HashMap::new();
        let stale: Vec<&SessionRow> = rows
            .iter()
            .filter(|row| {
                cache.get(&row.id).is_none_or(|r| {
                    (r.event_count, r.condition, r.variant) != (row.event_count, row.condition, row.variant)
                })
            })
            .collect();
        for turn in stale.chunks(REPLAYS_PER_TURN) {
            // A few logs read at once, on connections of their own.
            let turn: Vec<SessionRow> = turn.iter().map(|&row| row.clone()).collect();
            let logs: Vec<(SessionRow, bool, Vec<String>)> = futures_util::stream::iter(turn)
                .map(|row| async move {
                    let mut bodies = store.event_bodies(&row.id).await?;
                    let count = usize::try_from(row.event_count).unwrap_or(0);
                    let whole = bodies.len() >= count;
                    bodies.truncate(count);
                    Ok::<_, AnalysisError>((row, whole, bodies))
                })
                .buffered(READS_AT_ONCE)
                .try_collect()
                .await?;
            let replayed = blocking(move || {
                use rayon::prelude::*;
                logs.into_par_iter()
                    .map(|(row, whole, bodies)| {
                        let measures = super::measures_of(&row, &bodies)?;
                        Ok((row, whole, measures))
                    })
                    .collect::<Result<Vec<_>, AnalysisError>>()
            })
            .await?;
            for (row, whole, measures) in replayed {
                let replayed = Replayed {
                    event_count: row.event_count,
                    condition: row.condition,
                    variant: row.variant,
                    measures,
                };
                if whole {
                    cache.insert(row.id, replayed);
                } else {
                    // Fewer events than the row said: withdrawn since. Not
                    // kept (this analysis is of a version no one reads again).
                    partial.insert(row.id, replayed);
                }
            }
        }
        // Sessions withdrawn since are forgotten.
        let stored: std::collections::HashSet<SessionId> = rows.iter().map(|r| r.id).collect();
        cache.retain(|id, _| stored.contains(id));
        Ok(rows
            .iter()
            .map(|row| {
                let replayed = cache.get(&row.id).or_else(|| partial.get(&row.id));
                let measures = replayed.expect("every row replayed").measures.clone();
                super::session_input(row, measures)
            })
            .collect())
    }

    /// How many analyses were computed since the start.
    pub fn computations(&self) -> u64 {
        self.inner.computed.load(Ordering::Relaxed)
    }

    /// How many permutation tests were run since the start (the others
    /// were taken from earlier computations).
    pub fn tests_run(&self) -> u64 {
        self.inner.tests.runs()
    }

    /// How many analyses are kept.
    pub fn len(&self) -> usize {
        self.inner.analyses.lock().expect("analysis cache lock").len()
    }

    /// Whether no analysis is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// How many sessions' measures are kept.
    pub async fn sessions_kept(&self) -> usize {
        self.inner.measures.lock().await.len()
    }
}

/// Every session row and questionnaire the analysis reads, as stored now:
/// neither a researcher's preview nor of an archived period, and a pilot's
/// only with `include_pilots` (the rows differ, and so does the key).
async fn read(
    store: &Store,
    plan: &super::SurveyPlan,
    include_pilots: bool,
) -> Result<(Vec<SessionRow>, Vec<SurveyExport>), AnalysisError> {
    let period = store.current_period().await?;
    let mut rows = Vec::new();
    let mut stream = store.stream_session_rows();
    while let Some(row) = stream.next().await {
        let row = row?;
        if super::analysed(&row, period, include_pilots) {
            rows.push(row);
        }
    }
    drop(stream);
    let kept: std::collections::HashSet<SessionId> = rows.iter().map(|r| r.id).collect();
    let surveys = plan
        .surveys(store)
        .await?
        .into_iter()
        .filter(|s| kept.contains(&s.session_id))
        .collect();
    Ok((rows, surveys))
}

/// `work` on a thread of the blocking pool; a panic in it goes on here.
async fn blocking<T: Send + 'static>(work: impl FnOnce() -> T + Send + 'static) -> T {
    match tokio::task::spawn_blocking(work).await {
        Ok(value) => value,
        Err(e) => match e.try_into_panic() {
            Ok(panic) => std::panic::resume_unwind(panic),
            Err(e) => panic!("the analysis was cancelled: {e}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::Timestamp;
    use crate::domain::SessionStage;

    fn row(id: SessionId, condition: Condition, event_count: i64) -> SessionRow {
        let now = Timestamp::parse("2026-12-15T08:20:30.123Z").unwrap();
        SessionRow {
            id,
            token_hash: "hash".to_owned(),
            condition,
            variant: Variant::Online,
            seed: 7,
            stage: SessionStage::Training,
            next_seq: 3,
            event_count,
            created_at: now,
            last_seen_at: now,
            started_at: Some(now),
            ready_at: None,
            tested_at: None,
            surveyed_at: None,
            raffle_entered: false,
            excluded: false,
            exclusion_reason: None,
            excluded_at: None,
            rehearsal: false,
            preview: false,
            pilot: false,
            period: 1,
            language: "en".into(),
        }
    }

    fn survey(id: SessionId, condition: Condition, answer: i64) -> SurveyExport {
        SurveyExport {
            session_id: id,
            condition,
            submitted_at: Timestamp::parse("2026-12-15T08:30:00.000Z").unwrap(),
            answers: vec![answer; 18],
            comment: String::new(),
            flags: Default::default(),
        }
    }

    fn request() -> Request {
        Request {
            pair: None,
            include_unfinished: false,
            conditions: Condition::ALL.to_vec(),
            directions: Vec::new(),
            resamples: study::analysis::DEFAULT_RESAMPLES,
            survey_directions: Vec::new(),
        }
    }

    #[test]
    fn the_version_changes_with_every_value_the_analysis_reads_and_with_nothing_else() {
        let (one, two) = (SessionId::new(), SessionId::new());
        let rows = vec![row(one, Condition::Baseline, 40), row(two, Condition::Undo, 12)];
        let surveys = vec![survey(one, Condition::Baseline, 4)];
        let version = DataVersion::of(&rows, &surveys);
        assert_eq!(version, DataVersion::of(&rows.clone(), &surveys.clone()));

        // What the analysis does not read: the last request's time, the stage
        // (the log says it), the raffle, the comment.
        let mut unread = rows.clone();
        unread[0].last_seen_at = Timestamp::parse("2026-12-15T09:00:00.000Z").unwrap();
        unread[0].stage = SessionStage::Testing;
        unread[1].raffle_entered = true;
        let mut commented = surveys.clone();
        commented[0].comment = "fun".to_owned();
        assert_eq!(DataVersion::of(&unread, &commented), version);

        let mut changes: Vec<(&str, Vec<SessionRow>, Vec<SurveyExport>)> = Vec::new();
        let mut grown = rows.clone();
        grown[1].event_count += 1;
        changes.push(("a batch", grown, surveys.clone()));
        let mut excluded = rows.clone();
        excluded[1].excluded = true;
        changes.push(("an exclusion without a reason", excluded.clone(), surveys.clone()));
        excluded[1].exclusion_reason = Some("played twice".to_owned());
        changes.push(("an exclusion", excluded.clone(), surveys.clone()));
        excluded[1].exclusion_reason = Some("played thrice".to_owned());
        changes.push(("another reason", excluded, surveys.clone()));
        let mut added = rows.clone();
        added.push(row(SessionId::new(), Condition::Guidance, 0));
        changes.push(("a new session", added, surveys.clone()));
        changes.push(("a withdrawal", rows[..1].to_vec(), surveys.clone()));
        changes.push((
            "a questionnaire",
            rows.clone(),
            vec![
                survey(one, Condition::Baseline, 4),
                survey(two, Condition::Undo, 2),
            ],
        ));
        changes.push((
            "an answer",
            rows.clone(),
            vec![survey(one, Condition::Baseline, 5)],
        ));
        let versions: std::collections::HashSet<DataVersion> = changes
            .iter()
            .map(|(what, rows, surveys)| {
                let changed = DataVersion::of(rows, surveys);
                assert_ne!(changed, version, "{what}");
                changed
            })
            .collect();
        assert_eq!(versions.len(), changes.len(), "each change a version of its own");
    }

    #[test]
    fn the_key_holds_every_parameter_that_changes_the_figures() {
        let version = DataVersion::of(&[row(SessionId::new(), Condition::Baseline, 40)], &[]);
        let other = DataVersion::of(&[], &[]);
        let statements = vec!["I liked it.".to_owned()];
        let key = Key::new(version, &request(), &statements);
        assert_eq!(key, Key::new(version, &request(), &statements.clone()));
        let mut requests = Vec::new();
        let mut pair = request();
        pair.pair = Some((Condition::Baseline, Condition::Undo));
        requests.push(pair.clone());
        pair.pair = Some((Condition::Undo, Condition::Baseline));
        requests.push(pair.clone());
        pair.directions = vec![(shared::Measure::Actions, Hypothesis::Greater)];
        requests.push(pair);
        let mut unfinished = request();
        unfinished.include_unfinished = true;
        requests.push(unfinished);
        let mut fewer = request();
        fewer.conditions = vec![Condition::Baseline, Condition::Undo];
        requests.push(fewer);
        let mut resamples = request();
        resamples.resamples = 0;
        requests.push(resamples);
        let mut keys: Vec<Key> = requests
            .iter()
            .map(|r| Key::new(version, r, &statements))
            .collect();
        keys.push(Key::new(other, &request(), &statements));
        keys.push(Key::new(version, &request(), &[]));
        for (i, k) in keys.iter().enumerate() {
            assert_ne!(*k, key, "key {i}");
            assert!(keys[i + 1..].iter().all(|other| other != k), "key {i} twice");
        }
    }

    async fn store_with(sessions: usize) -> (tempfile::TempDir, Store, Vec<SessionId>) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&crate::config::StudyDb::File(dir.path().join("study.db")))
            .await
            .unwrap();
        let now = Timestamp::parse("2026-12-15T08:20:30.123Z").unwrap();
        let mut ids = Vec::new();
        for i in 0..sessions {
            let id = SessionId::new();
            let new = crate::store::NewSession {
                id,
                token_hash: format!("hash of {id}"),
                variant: Variant::Online,
                seed: i as u64,
                now,
                rehearsal: false,
                preview: false,
                pilot: false,
                language: crate::locale::Language::En,
                recruit: None,
            };
            let mut rng = rand::rng();
            store
                .create_session(new, &Condition::ALL, now, None, |counts| {
                    crate::assign::assign(crate::config::AssignmentPolicy::Balanced, counts, &mut rng)
                })
                .await
                .unwrap()
                .created()
                .expect("a session");
            ids.push(id);
        }
        (dir, store, ids)
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn one_computation_per_version_and_request_however_many_ask_at_once() {
        let (_dir, store, ids) = store_with(6).await;
        let cache = AnalysisCache::with_capacity(2);
        let ask = |request: Request| {
            let (cache, store) = (cache.clone(), store.clone());
            tokio::spawn(async move { cache.analysis(&store, &[], &request, false).await.unwrap() })
        };
        let together: Vec<_> = (0..4).map(|_| ask(request())).collect();
        let mut analyses = Vec::new();
        for one in together {
            analyses.push(one.await.unwrap());
        }
        assert_eq!(cache.computations(), 1, "four requests at once, one computation");
        assert!(analyses.iter().all(|a| Arc::ptr_eq(a, &analyses[0])));
        assert_eq!(cache.sessions_kept().await, 6);
        let first = ask(request()).await.unwrap();
        assert!(
            Arc::ptr_eq(&first, &analyses[0]),
            "unchanged data: the same analysis"
        );
        assert_eq!(cache.computations(), 1);

        // A change behind the cache's back (the store, not a service):
        // the next request computes anew.
        let now = Timestamp::parse("2026-12-15T08:30:00.000Z").unwrap();
        assert!(store.set_exclusion(&ids[2], Some("tested"), now).await.unwrap());
        let excluded = ask(request()).await.unwrap();
        assert_eq!(cache.computations(), 2);
        assert!(
            excluded
                .report
                .left_out
                .iter()
                .any(|l| l.session_id == ids[2].to_string())
        );
        assert!(store.set_exclusion(&ids[2], None, now).await.unwrap());
        let back = ask(request()).await.unwrap();
        assert!(
            Arc::ptr_eq(&back, &first),
            "the same data again: its analysis, still kept"
        );
        assert_eq!(cache.computations(), 2);
        // (No session finished training: the groups are empty, and the
        // second computation ran none of the tests the first one had.)
        let runs = cache.tests_run();
        assert!(runs > 0);

        // No more analyses kept than the bound; the least recently used goes.
        let mut unfinished = request();
        unfinished.include_unfinished = true;
        let before = cache.computations();
        assert_eq!(before, 2);
        assert_eq!(cache.tests_run(), runs, "the same groups, not tested again");
        ask(unfinished.clone()).await.unwrap();
        assert_eq!((cache.len(), cache.computations()), (2, 3));
        let mut pair = request();
        pair.pair = Some((Condition::Baseline, Condition::Undo));
        ask(pair).await.unwrap();
        assert_eq!((cache.len(), cache.computations()), (2, 4));
        ask(unfinished).await.unwrap();
        assert_eq!(cache.computations(), 4, "kept");
        ask(request()).await.unwrap();
        assert_eq!(cache.computations(), 5, "dropped for the later ones");

        // A withdrawn session's measures are forgotten.
        assert!(store.delete_session(&ids[0]).await.unwrap());
        let withdrawn = ask(request()).await.unwrap();
        assert_eq!(withdrawn.report.left_out.len(), 5);
        assert_eq!(cache.sessions_kept().await, 5);
    }

    fn job(a: &[f64], b: &[f64], seed: u64) -> PermutationJob {
        PermutationJob {
            a: a.to_vec(),
            b: b.to_vec(),
            hypothesis: Hypothesis::Less,
            resamples: 500,
            seed,
        }
    }

    #[test]
    fn a_permutation_test_run_before_is_not_run_again_and_gives_its_result() {
        let (a, b) = (
            [3.0, 5.0, 2.0, 4.0, 4.0, 6.0, 3.0],
            [2.0, 1.0, 3.0, 2.0, 4.0, 1.0, 2.0],
        );
        let jobs = vec![job(&a, &b, 1), job(&b, &a, 2), job(&a, &[], 3), job(&a, &b, 4)];
        let expected: Vec<_> = jobs.iter().map(PermutationJob::run).collect();
        assert!(expected[0].is_some_and(|t| !t.exact), "random splits");
        let tests = Tests::default();
        assert_eq!(tests.run(&jobs), expected);
        assert_eq!(tests.runs(), 4);
        assert_eq!(tests.run(&jobs), expected);
        assert_eq!(tests.runs(), 4, "all kept");
        // A new value in one group: that test alone runs again.
        let mut grown = jobs.clone();
        grown[1].b.push(-50.0);
        let got = tests.run(&grown);
        assert_eq!(tests.runs(), 5);
        assert_eq!(got, grown.iter().map(PermutationJob::run).collect::<Vec<_>>());
        assert_ne!(got[1], expected[1]);
    }

    #[test]
    fn a_tests_digest_holds_everything_its_result_depends_on() {
        let base = job(&[1.0, 2.0], &[3.0], 9);
        let mut others = Vec::new();
        for change in 0..7 {
            let mut other = base.clone();
            match change {
                0 => other.a = vec![2.0, 1.0],
                1 => other.a = vec![1.0, 2.0, 3.0],
                2 => other.b = vec![3.0 + f64::EPSILON * 4.0],
                3 => (other.a, other.b) = (vec![1.0], vec![2.0, 3.0]),
                4 => other.hypothesis = Hypothesis::Greater,
                5 => other.resamples = 501,
                _ => other.seed = 10,
            }
            others.push(digest(&other));
        }
        assert_eq!(digest(&base), digest(&base.clone()));
        for (i, d) in others.iter().enumerate() {
            assert_ne!(*d, digest(&base), "change {i}");
        }
        // No more results kept than the bound.
        let tests = Tests::default();
        for seed in 0..(KEPT_TESTS as u64 + 10) / 100 + 1 {
            let jobs: Vec<PermutationJob> = (0..100)
                .map(|i| PermutationJob {
                    resamples: 0,
                    ..job(&[1.0], &[2.0], seed * 100 + i)
                })
                .collect();
            tests.run(&jobs);
            assert!(tests.results.lock().unwrap().len() <= KEPT_TESTS);
        }
    }

    #[test]
    fn the_least_recently_used_analysis_goes_first_and_no_more_are_kept_than_the_bound() {
        let made = std::cell::Cell::new(0);
        let mut bounded: Bounded<u32, u32> = Bounded::new(3);
        let mut get = |key: u32| {
            bounded.get_or_insert_with(key, || {
                made.set(made.get() + 1);
                key * 10
            })
        };
        for key in [1, 2, 3] {
            assert_eq!(get(key), key * 10);
        }
        assert_eq!(get(1), 10, "kept");
        assert_eq!(get(4), 40);
        assert_eq!(made.get(), 4);
        assert_eq!(bounded.len(), 3);
        assert!(!bounded.contains(&2), "the least recently used is dropped");
        assert!(bounded.contains(&1) && bounded.contains(&3) && bounded.contains(&4));
        for key in 5..20 {
            bounded.get_or_insert_with(key, || {
                made.set(made.get() + 1);
                key
            });
            assert!(bounded.len() <= 3);
        }
        assert_eq!(made.get(), 4 + 15, "each key made once while kept");
        assert_eq!(Bounded::<u32, u32>::new(0).capacity, 1);
    }
}
