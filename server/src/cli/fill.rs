//! `sophie simulate --into URL` (or `--db FILE`): simulated participants
//! play whole sessions through the real JSON API, so a researcher can
//! rehearse the pipeline (assignment, logging, exports, analysis) before
//! going live. The server assigns each bot's condition and seed, as for a
//! person.

use std::path::Path;

use anyhow::{Context, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use serde_json::json;
use shared::simulate::{Plan, SimTiming, StopRule, Teacher, play};
use shared::{Condition, SessionConfig, Variant, World};

/// Events per batch: a few seconds of play, as the browser sends them.
const BATCH: usize = 64;

/// The answer to `POST /api/sessions`, as a bot reads it.
#[derive(Debug, Deserialize)]
pub(crate) struct Created {
    pub session_id: String,
    pub token: String,
    pub condition: Condition,
    pub variant: Variant,
    pub config: SessionConfig,
}

/// What one simulated participant did.
#[derive(Debug, Clone)]
pub struct Participant {
    pub session_id: String,
    pub condition: Condition,
    pub events: usize,
}

/// The response, if the server accepted the request; its error otherwise.
async fn accepted(response: reqwest::Response, what: &str) -> anyhow::Result<reqwest::Response> {
    if response.status().is_success() {
        return Ok(response);
    }
    let status = response.status();
    bail!(
        "{what} refused: {status} {}",
        response.text().await.unwrap_or_default()
    )
}

/// The wait a 429 asks for (`Retry-After` in seconds, at most a minute).
fn retry_after(response: &reqwest::Response) -> Option<std::time::Duration> {
    if response.status() != reqwest::StatusCode::TOO_MANY_REQUESTS {
        return None;
    }
    let secs = response
        .headers()
        .get(reqwest::header::RETRY_AFTER)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok())
        .unwrap_or(1);
    Some(std::time::Duration::from_secs(secs.clamp(1, 60)))
}

/// Plays one participant through the API of the study at `base`.
pub async fn participant(
    client: &reqwest::Client,
    base: &str,
    teacher: Teacher,
    survey_seed: u64,
) -> anyhow::Result<Participant> {
    let response = loop {
        let response = client
            .post(format!("{base}/api/sessions"))
            .json(&json!({"consent": true}))
            .send()
            .await
            .with_context(|| format!("consenting at {base}"))?;
        // The server limits new sessions per address: wait as it says.
        match retry_after(&response) {
            Some(wait) => tokio::time::sleep(wait).await,
            None => break response,
        }
    };
    let created: Created = accepted(response, "consent").await?.json().await?;
    let world = World::get(created.variant);
    let plan = Plan {
        condition: created.condition,
        teacher,
        seed: created.config.seed,
        // The session's own timing: the server checks gaze lengths and the
        // time between actions.
        timing: SimTiming::from(&created.config),
        stop: StopRule::default(),
    };
    let log = play(world, &plan);
    let auth = format!("Bearer {}", created.token);
    let session = format!("{base}/api/sessions/{}", created.session_id);
    for (seq, batch) in log.chunks(BATCH).enumerate() {
        let response = loop {
            let response = client
                .post(format!("{session}/events"))
                .header("Authorization", &auth)
                .json(&json!({"seq": seq, "events": batch}))
                .send()
                .await?;
            // A session's batches per second are capped: wait as told.
            match retry_after(&response) {
                Some(wait) => tokio::time::sleep(wait).await,
                None => break response,
            }
        };
        if response.status() == reqwest::StatusCode::UNPROCESSABLE_ENTITY {
            let body = response.text().await.unwrap_or_default();
            if body.contains("time_in_future") {
                bail!(
                    "batch {seq} refused: simulated participants play faster than real time, and the study \
                     at {base} is not a rehearsal (start it with `sophie serve --rehearsal`): {body}"
                );
            }
            bail!("batch {seq} refused: 422 {body}");
        }
        accepted(response, &format!("batch {seq}")).await?;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(survey_seed);
    let answers: Vec<u8> = (0..crate::config::SURVEY_ITEMS)
        .map(|_| rng.random_range(1..=7))
        .collect();
    let response = client
        .post(format!("{session}/survey"))
        .header("Authorization", &auth)
        .json(&json!({"answers": answers, "comment": "simulated participant"}))
        .send()
        .await?;
    accepted(response, "survey").await?;
    Ok(Participant {
        session_id: created.session_id,
        condition: created.condition,
        events: log.len(),
    })
}

/// Fills the study at `base` with `count` participants, one after another.
pub async fn fill(base: &str, teacher: Teacher, count: u64, seed: u64) -> anyhow::Result<Vec<Participant>> {
    let base = base.trim_end_matches('/');
    let client = reqwest::Client::new();
    let mut out = Vec::new();
    for i in 0..count {
        out.push(
            participant(&client, base, teacher, seed.wrapping_add(i))
                .await
                .with_context(|| format!("simulated participant {}", i + 1))?,
        );
    }
    Ok(out)
}

/// Fills the study database at `db` by starting the real server on a free
/// loopback port for the time of the fill.
pub async fn fill_database(
    db: &Path,
    teacher: Teacher,
    count: u64,
    seed: u64,
) -> anyhow::Result<Vec<Participant>> {
    let overrides = crate::config::Overrides {
        study: None,
        addr: Some(([127, 0, 0, 1], 0).into()),
        db: Some(db.to_owned()),
        static_dir: None,
        admin_token: None,
        secure_cookies: None,
        // Only these bots reach this server: no limit to keep them apart.
        rate_limits: Some(false),
        // Bots play faster than real time.
        rehearsal: Some(true),
        ..Default::default()
    };
    let settings = crate::config::Settings::load(overrides, std::env::vars())?;
    let app = crate::Application::build(settings).await?;
    let url = app.url();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(app.run_until(async {
        let _ = stopped.await;
    }));
    let result = fill(&url, teacher, count, seed).await;
    let _ = stop.send(());
    server.await??;
    result
}
