//! `sophie simulate --into URL` (or `--db FILE`): simulated participants
//! play whole sessions through the real JSON API, so a researcher can
//! rehearse the pipeline (assignment, logging, exports, analysis) before
//! going live. The server assigns each bot's condition and seed, as for a
//! person. The bots are `api_client`'s players, the load tool's too.

use anyhow::{Context, bail};
use api_client::{ApiClient, PlayOptions, Played, Player};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared::api::{
    QuestionnaireItem, QuestionnaireView, SURVEY_ITEMS, SurveyBody, SurveyByItem, SurveySubmission,
};
use shared::simulate::{StopRule, Teacher};

/// Plays one participant through the API of the study at `player`'s
/// server: consent, the whole session, the questionnaire.
pub async fn participant(player: &mut Player, teacher: Teacher, survey_seed: u64) -> anyhow::Result<Played> {
    let base = player.client().base_url().to_owned();
    let played = match player.play_session(teacher, StopRule::default(), &mut ()).await {
        Ok(played) => played,
        Err(e) if e.client_error().and_then(|c| c.code()) == Some("time_in_future") => bail!(
            "{e}: simulated participants play faster than real time, and the study at {base} is not a \
             rehearsal (start it with `sophie serve --rehearsal`)"
        ),
        Err(e) => return Err(e.into()),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(survey_seed);
    let questionnaire = player.client().questionnaire().await?;
    let body = if questionnaire.source {
        SurveyBody::Source(SurveySubmission {
            answers: (0..SURVEY_ITEMS)
                .map(|_| serde_json::Value::from(rng.random_range(1..=7u8)))
                .collect(),
            comment: Some("simulated participant".to_owned()),
        })
    } else {
        SurveyBody::ByItem(answers_to(&questionnaire, &mut rng))
    };
    player.survey(&played.session(), &body, &mut ()).await?;
    Ok(played)
}

/// A simulated participant's answers to a study's own questionnaire: a
/// valid answer to every item, drawn at random (an attention check is
/// answered as the single choice it looks like, so some fail it, as people
/// do); an optional text is sometimes left out.
fn answers_to(questionnaire: &QuestionnaireView, rng: &mut impl Rng) -> SurveyByItem {
    use serde_json::Value;
    let mut items = std::collections::BTreeMap::new();
    for item in questionnaire.pages.iter().flat_map(|page| &page.items) {
        let answer = match item {
            QuestionnaireItem::Likert { points, .. } => Value::from(rng.random_range(1..=*points)),
            QuestionnaireItem::Single { options, .. } => {
                Value::from(options[rng.random_range(0..options.len())].clone())
            }
            QuestionnaireItem::Multiple { options, .. } => {
                let mut chosen: Vec<Value> = options
                    .iter()
                    .filter(|_| rng.random_bool(0.5))
                    .cloned()
                    .map(Value::from)
                    .collect();
                if chosen.is_empty() {
                    chosen.push(Value::from(options[rng.random_range(0..options.len())].clone()));
                }
                Value::Array(chosen)
            }
            QuestionnaireItem::Text {
                required, max_chars, ..
            } => {
                if !required && rng.random_bool(0.5) {
                    continue;
                }
                Value::from(
                    "simulated participant"
                        .chars()
                        .take(*max_chars)
                        .collect::<String>(),
                )
            }
            QuestionnaireItem::Number {
                min, max, integer, ..
            } => {
                if *integer {
                    Value::from(rng.random_range(min.ceil() as i64..=max.floor() as i64))
                } else {
                    // Two decimals, within the range.
                    let x = (rng.random_range(*min..=*max) * 100.0).round() / 100.0;
                    Value::from(x.clamp(*min, *max))
                }
            }
        };
        items.insert(item.id().to_owned(), answer);
    }
    SurveyByItem { items }
}

/// Fills the study at `base` with `count` participants, one after another.
pub async fn fill(base: &str, teacher: Teacher, count: u64, seed: u64) -> anyhow::Result<Vec<Played>> {
    // Batches of 64 events, as the browser sends them; a 429 waited out as told.
    let mut player = Player::new(ApiClient::new(base), PlayOptions::default());
    let mut out = Vec::new();
    for i in 0..count {
        out.push(
            participant(&mut player, teacher, seed.wrapping_add(i))
                .await
                .with_context(|| format!("simulated participant {}", i + 1))?,
        );
    }
    Ok(out)
}

/// Fills the study database at `db` by starting the real server on a free
/// loopback port for the time of the fill.
pub async fn fill_database(
    db: &crate::config::StudyDb,
    teacher: Teacher,
    count: u64,
    seed: u64,
) -> anyhow::Result<Vec<Played>> {
    let overrides = crate::config::Overrides {
        study: None,
        addr: Some(([127, 0, 0, 1], 0).into()),
        db: Some(db.clone()),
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
