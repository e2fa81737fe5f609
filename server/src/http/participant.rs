//! The participant's pages: intro, consent, play, survey, raffle, thanks,
//! withdraw. Every page works without JavaScript except the game itself.

use axum::extract::State;
use axum::http::header::SET_COOKIE;
use axum::http::{HeaderMap, HeaderValue, StatusCode};
use axum::response::{AppendHeaders, Html, IntoResponse, Redirect, Response};
use minijinja::context;
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::http::auth;
use shared::api::{COMMENT_LIMIT, SessionStage};
use std::collections::BTreeMap;

use crate::config;
use crate::config::questionnaire::{Item, Questionnaire};
use crate::http::AppState;
use crate::http::admin_actions;
use crate::http::error::PageError;
use crate::http::json::{FormFields, QueryFields};
use crate::http::templates::{self, json_attribute};
use crate::locale::{ConsentText, tr, tr_with};
use crate::recruitment::{Arrival, Exit, Outcome, Recruit};
use crate::service::participant::{self, CreateError, RaffleError, Step, SurveyError};
use crate::service::preview;
use crate::service::questionnaire::Submission;
use crate::store::SessionRow;

pub fn router() -> OpenApiRouter<AppState> {
    [
        routes!(intro),
        routes!(consent_page, consent_submit),
        routes!(play),
        routes!(survey_page, survey_submit),
        routes!(raffle_page, raffle_submit),
        routes!(thanks),
        routes!(withdraw_page, withdraw_submit),
        routes!(unsupported),
    ]
    .into_iter()
    .fold(OpenApiRouter::new(), OpenApiRouter::routes)
}

// The forms' fields as a browser sends them, for the OpenAPI document (the
// handlers read `FormFields`, which also takes other names and JSON).

/// The consent form's buttons.
#[derive(ToSchema)]
pub struct ConsentForm {
    pub choice: ConsentChoice,
}

#[derive(ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum ConsentChoice {
    Agree,
    Decline,
}

/// The questionnaire: `q1`..`q18`, each 1 (strongly disagree) to 7 (strongly agree).
#[derive(ToSchema)]
#[rustfmt::skip]
pub struct SurveyForm {
    #[schema(minimum = 1, maximum = 7)] pub q1: u8,
    #[schema(minimum = 1, maximum = 7)] pub q2: u8,
    #[schema(minimum = 1, maximum = 7)] pub q3: u8,
    #[schema(minimum = 1, maximum = 7)] pub q4: u8,
    #[schema(minimum = 1, maximum = 7)] pub q5: u8,
    #[schema(minimum = 1, maximum = 7)] pub q6: u8,
    #[schema(minimum = 1, maximum = 7)] pub q7: u8,
    #[schema(minimum = 1, maximum = 7)] pub q8: u8,
    #[schema(minimum = 1, maximum = 7)] pub q9: u8,
    #[schema(minimum = 1, maximum = 7)] pub q10: u8,
    #[schema(minimum = 1, maximum = 7)] pub q11: u8,
    #[schema(minimum = 1, maximum = 7)] pub q12: u8,
    #[schema(minimum = 1, maximum = 7)] pub q13: u8,
    #[schema(minimum = 1, maximum = 7)] pub q14: u8,
    #[schema(minimum = 1, maximum = 7)] pub q15: u8,
    #[schema(minimum = 1, maximum = 7)] pub q16: u8,
    #[schema(minimum = 1, maximum = 7)] pub q17: u8,
    #[schema(minimum = 1, maximum = 7)] pub q18: u8,
    /// Optional; at most 5000 characters.
    #[schema(max_length = 5000)] pub comment: Option<String>,
}

/// The raffle form.
#[derive(ToSchema)]
pub struct RaffleForm {
    #[schema(format = Email, max_length = 254)]
    pub email: String,
}

fn page(name: &str, ctx: minijinja::Value) -> Result<Html<String>, PageError> {
    templates::render(name, ctx)
        .map(Html)
        .map_err(|e| PageError::internal(&format!("rendering {name}"), e))
}

fn page_with_status(status: StatusCode, name: &str, ctx: minijinja::Value) -> Result<Response, PageError> {
    Ok((status, page(name, ctx)?).into_response())
}

/// A page that only says something (outside the flow's forms).
fn message_page(state: &AppState, title: &str, message: &str) -> Result<Html<String>, PageError> {
    page(
        "message.html",
        context! { title, study_title => &state.study.title, message },
    )
}

/// A form's POST with no body at all (neither fields nor a content type)
/// is refused before anything else: a browser always sends its fields.
fn refuse_no_form(form: &FormFields) -> Result<(), PageError> {
    if form.was_sent() {
        Ok(())
    } else {
        Err(PageError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            tr("form-empty-title"),
            tr("form-empty"),
        ))
    }
}

/// Where a session belongs in the flow (`participant::Step`, the one rule).
fn step(state: &AppState, session: &SessionRow, stage: SessionStage) -> Step {
    Step::of(stage, state.study.raffle.enabled && !session.raffle_entered)
}

/// Where a session belongs once its game is over.
fn after_game(state: &AppState, session: &SessionRow, stage: SessionStage) -> &'static str {
    step(state, session, stage).page()
}

async fn current(
    state: &AppState,
    headers: &HeaderMap,
) -> Result<Option<(SessionRow, SessionStage)>, PageError> {
    match auth::cookie_session(state, headers).await? {
        Some(s) => {
            let stage = s.stage;
            Ok(Some((s, stage)))
        }
        None => Ok(None),
    }
}

/// The introduction: the study, its steps, "please play only once", the
/// raffle. A platform's participant arrives with the platform's ids (the
/// study URL's query): they are checked here and carried on to the consent
/// form; one who took part before is sent back with the platform's code.
#[utoipa::path(get, path = "/", tag = "participant",
    params(RecruitmentIds),
    responses(
        (status = 200, description = "The introduction page (an MTurk preview: without a way in)", content_type = "text/html"),
        (status = 303, description = "A platform's participant who took part before: back to the platform"),
        (status = 400, description = "A platform's study URL without its ids, or with malformed ones: a page that says which", content_type = "text/html"),
    ))]
async fn intro(
    State(state): State<AppState>,
    headers: HeaderMap,
    query: QueryFields,
) -> Result<Response, PageError> {
    let study = &state.study;
    let in_session = current(&state, &headers).await?.is_some();
    // A browser with a session goes on with it, whatever its link says.
    let arrival = if in_session {
        Arrival::Anonymous
    } else {
        study.arrival(|name| query.get(name))?
    };
    if let Arrival::Recruit(recruit) = &arrival
        && participant::took_part(&state, recruit).await?
    {
        return exit(&state, recruit, Outcome::AlreadyTookPart);
    }
    let (ids, preview) = match &arrival {
        Arrival::Recruit(recruit) => (Some(recruit.query()), false),
        Arrival::Preview => (None, true),
        Arrival::Anonymous => (None, false),
    };
    Ok(page(
        "intro.html",
        context! {
            title => tr("title-welcome"),
            study_title => &study.title,
            description => &study.description,
            raffle => study.raffle.enabled,
            tickets => study.raffle.tickets_per_entry,
            survey_items => study.questionnaire().questions(),
            completed => state.store.completed().await?,
            target => study.target,
            in_session,
            preview,
            platform => study.recruitment.display_name(),
            platform_study => study.recruitment.is_platform(),
            consent_query => ids.as_deref().map(|q| format!("?{q}")).unwrap_or_default(),
        },
    )?
    .into_response())
}

/// A platform's ids in the study URL, under the platform's own names (only
/// those of the study's platform are read).
#[derive(utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(non_snake_case, dead_code)]
pub struct RecruitmentIds {
    /// Prolific: the participant's id (24 hexadecimal digits).
    PROLIFIC_PID: Option<String>,
    /// Prolific: the study's id.
    STUDY_ID: Option<String>,
    /// Prolific: this attempt's id.
    SESSION_ID: Option<String>,
    /// MTurk: the assignment (`ASSIGNMENT_ID_NOT_AVAILABLE` in a preview).
    assignmentId: Option<String>,
    /// MTurk: the HIT.
    hitId: Option<String>,
    /// MTurk: the worker.
    workerId: Option<String>,
    /// MTurk: the site that takes the answer.
    turkSubmitTo: Option<String>,
    /// Another pool: the participant's label.
    participant: Option<String>,
}

/// Where a platform's participant goes at `outcome`: back to the platform
/// with its code, MTurk's answer form, or a page that says to go back.
fn exit(state: &AppState, recruit: &Recruit, outcome: Outcome) -> Result<Response, PageError> {
    tracing::info!(
        platform = recruit.platform(),
        outcome = outcome.name(),
        "back to the platform"
    );
    let platform = state.study.recruitment.display_name();
    match state.study.recruitment.exit(recruit, outcome) {
        Exit::Redirect(url) => Ok(Redirect::to(&url).into_response()),
        Exit::MturkSubmit {
            action,
            assignment_id,
            code,
        } => Ok(page(
            "mturk_submit.html",
            context! {
                title => tr("title-thanks"),
                study_title => &state.study.title,
                action,
                assignment_id,
                code,
            },
        )?
        .into_response()),
        Exit::ReturnBy => {
            let (title, said) = match outcome {
                Outcome::Completed => ("thanks-heading", "session-complete"),
                Outcome::NoConsent => ("declined-title", "declined-short"),
                Outcome::Withdrew => ("deleted-title", "deleted-short"),
                Outcome::AlreadyTookPart => ("already-played-title", "already-took-part-platform"),
                Outcome::UnsupportedBrowser => ("unsupported-title", "unsupported-short"),
            };
            let (title, said) = (tr(title), tr(said));
            let status = if outcome == Outcome::AlreadyTookPart {
                StatusCode::CONFLICT
            } else {
                StatusCode::OK
            };
            let message = tr_with(
                "back-to-platform",
                &[("said", said.into()), ("platform", platform.into())],
            );
            Ok((status, message_page(state, &title, &message)?).into_response())
        }
    }
}

fn consent_context(state: &AppState, recruit: Option<&Recruit>, error: Option<&str>) -> minijinja::Value {
    let sections: Vec<ConsentText> = if state.study.consent.is_empty() {
        let page = crate::locale::current();
        page.texts
            .default_consent(page.language, state.study.questionnaire().questions())
    } else {
        state
            .study
            .consent
            .iter()
            .map(|s| ConsentText {
                heading: s.heading.clone(),
                paragraphs: s
                    .body
                    .split("\n\n")
                    .map(str::trim)
                    .filter(|p| !p.is_empty())
                    .map(str::to_owned)
                    .collect(),
                names_contact: s.heading == "Contact",
            })
            .collect()
    };
    context! {
        title => tr("title-consent"),
        study_title => &state.study.title,
        sections => minijinja::value::Serde(&sections),
        contact => &state.study.contact,
        error,
        ids => recruit.map(|r| r.parameters().into_iter().map(|(name, value)| context! { name, value }).collect::<Vec<_>>()),
    }
}

/// The platform's ids of a consent (the link's query, or the form's hidden
/// fields): a page that says what is wrong, a preview, or who consents.
async fn arrival_for_consent(
    state: &AppState,
    arrival: Arrival,
) -> Result<Result<Arrival, Response>, PageError> {
    match &arrival {
        Arrival::Preview => Err(CreateError::Preview.into()),
        Arrival::Recruit(recruit) if participant::took_part(state, recruit).await? => {
            Ok(Err(exit(state, recruit, Outcome::AlreadyTookPart)?))
        }
        _ => Ok(Ok(arrival)),
    }
}

/// The consent form (a platform's ids, from the introduction's link, become its hidden fields).
#[utoipa::path(get, path = "/consent", tag = "participant",
    params(RecruitmentIds),
    responses(
        (status = 400, description = "A platform's study without its ids, or with malformed ones", content_type = "text/html"),
        (status = 200, description = "The consent form", content_type = "text/html"),
        (status = 303, description = "This browser has a session: on to /play"),
        (status = 409, description = "This browser already played", content_type = "text/html"),
    ))]
async fn consent_page(
    State(state): State<AppState>,
    headers: HeaderMap,
    query: QueryFields,
) -> Result<Response, PageError> {
    // A researcher's preview sees the form a participant sees, whatever
    // this browser played before and whatever platform the study uses.
    if admin_actions::previewed(&state, &headers).is_some() {
        return Ok(page("consent.html", consent_context(&state, None, None))?.into_response());
    }
    if let Some(elsewhere) = not_for_consent(&state, &headers).await? {
        return Ok(elsewhere);
    }
    let arrival = state.study.arrival(|name| query.get(name))?;
    let arrival = match arrival_for_consent(&state, arrival).await? {
        Ok(arrival) => arrival,
        Err(elsewhere) => return Ok(elsewhere),
    };
    let recruit = match &arrival {
        Arrival::Recruit(recruit) => Some(recruit),
        _ => None,
    };
    Ok(page("consent.html", consent_context(&state, recruit, None))?.into_response())
}

/// A browser that played is refused; one with a session goes back to
/// /play; `None`: this browser may consent.
async fn not_for_consent(state: &AppState, headers: &HeaderMap) -> Result<Option<Response>, PageError> {
    // The cookies read once, the rule of `participant::create_session`.
    match auth::browser(state, headers).await?.may_start() {
        Ok(()) => Ok(None),
        Err(CreateError::HasSession(_)) => Ok(Some(Redirect::to("/play").into_response())),
        Err(e) => Err(e.into()),
    }
}

/// "I agree" creates the session, sets the cookie and goes to /play; "No thanks" leads to a polite exit.
#[utoipa::path(post, path = "/consent", tag = "participant",
    request_body(content = ConsentForm, content_type = "application/x-www-form-urlencoded",
        description = "`choice=agree` or `choice=decline`"),
    responses(
        (status = 303, description = "Session created: on to /play; declined, or took part before, on a platform: back to the platform with its code"),
        (status = 200, description = "Declined: a polite exit", content_type = "text/html"),
        (status = 400, description = "A platform's study without its ids (the form's hidden fields), or with malformed ones", content_type = "text/html"),
        (status = 409, description = "This browser already played, or the study is complete, or an MTurk preview", content_type = "text/html"),
        (status = 422, description = "No choice made", content_type = "text/html"),
    ))]
async fn consent_submit(
    State(state): State<AppState>,
    headers: HeaderMap,
    form: FormFields,
) -> Result<Response, PageError> {
    let choice = consent_choice(&form);
    if let (Some(condition), Some(Choice::Agree)) = (admin_actions::previewed(&state, &headers), choice) {
        let created = preview::create_preview(&state, condition, crate::locale::current().language).await?;
        return Ok((
            AppendHeaders([
                (SET_COOKIE, auth::session_cookie(&created.token)),
                (SET_COOKIE, admin_actions::clear_preview_cookie()),
            ]),
            Redirect::to("/play"),
        )
            .into_response());
    }
    let arrival = state.study.arrival(|name| form.get(name))?;
    let recruit = match &arrival {
        Arrival::Recruit(recruit) => Some(recruit.clone()),
        _ => None,
    };
    match choice {
        Some(Choice::Agree) => {}
        Some(Choice::Decline) => {
            if let Some(recruit) = &recruit {
                return exit(&state, recruit, Outcome::NoConsent);
            }
            return Ok(message_page(&state, &tr("declined-title"), &tr("declined"))?.into_response());
        }
        _ => {
            return page_with_status(
                StatusCode::UNPROCESSABLE_ENTITY,
                "consent.html",
                consent_context(&state, recruit.as_ref(), Some(&tr("consent-choose"))),
            );
        }
    }
    let starter = auth::browser(&state, &headers).await?;
    let created = match participant::create_session(
        &state,
        starter,
        arrival,
        crate::locale::current().language,
    )
    .await
    {
        Ok(created) => created,
        Err(CreateError::HasSession(_)) => return Ok(Redirect::to("/play").into_response()),
        Err(CreateError::AlreadyTookPart) if recruit.is_some() => {
            return exit(
                &state,
                recruit.as_ref().expect("a recruit"),
                Outcome::AlreadyTookPart,
            );
        }
        Err(e) => return Err(e.into()),
    };
    Ok((
        AppendHeaders([(SET_COOKIE, auth::session_cookie(&created.token))]),
        Redirect::to("/play"),
    )
        .into_response())
}

/// The participant's answer to the consent form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Choice {
    Agree,
    Decline,
}

/// The form's buttons send `choice=agree` or `choice=decline`; a script may
/// name the field `consent` or `agree` and say yes or no in other words.
fn consent_choice(form: &FormFields) -> Option<Choice> {
    let answer = form.first(&["choice", "consent", "agree", "decision"])?;
    match answer.trim().to_ascii_lowercase().as_str() {
        "agree" | "i agree" | "yes" | "true" | "on" | "1" | "accept" => Some(Choice::Agree),
        "decline" | "no thanks" | "no" | "false" | "off" | "0" | "refuse" => Some(Choice::Decline),
        _ => None,
    }
}

/// A page of the flow without a session sends the browser to /consent: the
/// document therefore offers "no cookie" too (`security((), ...)`), with its 303.
fn no_session() -> Response {
    Redirect::to("/consent").into_response()
}

/// The condition's instructions, then the game's mount point.
#[utoipa::path(get, path = "/play", tag = "participant",
    security((), ("session_cookie" = [])),
    responses(
        (status = 200, description = "Instructions and `<div id=\"game\" data-session-id data-condition data-variant data-config>`", content_type = "text/html"),
        (status = 303, description = "No session (no cookie, or not a session's): to /consent; game over: onwards"),
    ))]
async fn play(State(state): State<AppState>, headers: HeaderMap) -> Result<Response, PageError> {
    let Some((session, stage)) = current(&state, &headers).await? else {
        return Ok(no_session());
    };
    if stage.finished() {
        return Ok(Redirect::to(after_game(&state, &session, stage)).into_response());
    }
    state.store.touch(&session.id, state.clock.timestamp()).await?;
    let condition = session.condition;
    let config = state.study.session_config(session.seed());
    Ok(page(
        "play.html",
        context! {
            title => tr("title-play"),
            study_title => &state.study.title,
            in_session => true,
            session_id => session.id.to_string(),
            condition => condition.name(),
            variant => session.variant.name(),
            config_json => json_attribute(&serde_json::to_value(config).expect("the config serialises")),
            strings_json => {
                let page = crate::locale::current();
                json_attribute(&serde_json::Value::Object(page.texts.game_strings(page.language)))
            },
            guidance => condition.has_guidance(),
            gaze => condition == shared::Condition::GazeGuide,
            object_rewards => state.study.object_rewards,
            platform => state.study.recruitment.is_platform().then(|| state.study.recruitment.display_name()),
        },
    )?
    .into_response())
}

/// One choice of an item as the page shows it.
#[derive(serde::Serialize)]
struct ChoiceView {
    value: String,
    label: String,
    checked: bool,
}

/// One item as the page shows it, with what was sent for it.
#[derive(serde::Serialize)]
struct ItemView {
    name: String,
    kind: &'static str,
    text: String,
    /// Numbered from 1 through the questionnaire.
    number: usize,
    /// A scale's points or a choice's options.
    choices: Vec<ChoiceView>,
    /// A scale's two end labels (when only the ends are named).
    low: Option<String>,
    high: Option<String>,
    /// A text's or a number's value as typed.
    value: String,
    min: Option<String>,
    max: Option<String>,
    step: Option<&'static str>,
    max_chars: Option<usize>,
    required: bool,
    missing: bool,
}

#[derive(serde::Serialize)]
struct PageView {
    title: String,
    number: usize,
    items: Vec<ItemView>,
}

fn item_view(item: &Item, number: usize, sent: &[String], refused: bool) -> ItemView {
    let chosen = |v: &str| sent.iter().any(|s| s.trim() == v);
    let mut view = ItemView {
        name: item.id().to_owned(),
        kind: item.kind(),
        text: item.text().to_owned(),
        number,
        choices: Vec::new(),
        low: None,
        high: None,
        value: sent.first().cloned().unwrap_or_default(),
        min: None,
        max: None,
        step: None,
        max_chars: None,
        required: item.required(),
        missing: refused,
    };
    match item {
        Item::Likert { points, labels, .. } => {
            let ends = labels.len() == 2 && *points != 2;
            if ends {
                view.low = labels.first().cloned();
                view.high = labels.last().cloned();
            }
            view.choices = (1..=*points)
                .map(|p| ChoiceView {
                    value: p.to_string(),
                    label: if ends {
                        p.to_string()
                    } else {
                        labels[usize::from(p) - 1].clone()
                    },
                    checked: chosen(&p.to_string()),
                })
                .collect();
        }
        Item::Number {
            min, max, integer, ..
        } => {
            view.min = Some(min.to_string());
            view.max = Some(max.to_string());
            view.step = Some(if *integer { "1" } else { "any" });
        }
        Item::Text { max_chars, .. } => view.max_chars = Some(*max_chars),
        Item::Single { .. } | Item::Multiple { .. } | Item::Attention { .. } => {
            view.choices = item
                .options()
                .iter()
                .map(|o| ChoiceView {
                    value: o.clone(),
                    label: o.clone(),
                    checked: chosen(o),
                })
                .collect();
        }
    }
    view
}

/// The questionnaire's pages, each item with what was `sent` for it and
/// the `refused` ones marked.
fn survey_view(
    state: &AppState,
    sent: &BTreeMap<String, Vec<String>>,
    refused: &[String],
    error: Option<String>,
) -> minijinja::Value {
    let questionnaire = shown_questionnaire(state);
    let mut number = 0;
    let pages: Vec<PageView> = questionnaire
        .pages
        .iter()
        .enumerate()
        .map(|(p, page)| PageView {
            title: page.title.clone(),
            number: p + 1,
            items: page
                .items
                .iter()
                .map(|item| {
                    number += 1;
                    let values = sent.get(item.id()).map(Vec::as_slice).unwrap_or_default();
                    item_view(item, number, values, refused.iter().any(|r| r == item.id()))
                })
                .collect(),
        })
        .collect();
    context! {
        title => tr("title-questionnaire"),
        study_title => &state.study.title,
        in_session => true,
        source => state.study.questionnaire.is_none(),
        page_count => pages.len(),
        pages => minijinja::value::Serde(&pages),
        error,
    }
}

/// The questionnaire as the page shows it. The source's, when the study
/// file leaves its wording, speaks the page's language (what is stored and
/// analysed is the same items, by id, in the study's English wording).
fn shown_questionnaire(state: &AppState) -> std::borrow::Cow<'_, Questionnaire> {
    if state.study.questionnaire.is_some() || state.study.survey != config::default_survey() {
        return state.study.questionnaire();
    }
    let statements: Vec<String> = config::SOURCE_TOPICS
        .iter()
        .map(|topic| tr(&config::statement_id(topic)))
        .collect();
    let mut shown = Questionnaire::default_of(statements.iter().map(String::as_str));
    for item in shown.pages.iter_mut().flat_map(|page| page.items.iter_mut()) {
        match item {
            Item::Likert { labels, .. } => {
                *labels = vec![tr("survey-scale-disagree"), tr("survey-scale-agree")]
            }
            Item::Text { text, .. } => *text = tr("survey-comment"),
            _ => {}
        }
    }
    std::borrow::Cow::Owned(shown)
}

/// The values of each item in a submitted form: a multiple choice's
/// boxes are named `<id>[<n>]`, every other field is its item's id.
fn sent_values(state: &AppState, form: &FormFields) -> BTreeMap<String, Vec<String>> {
    let questionnaire = state.study.questionnaire();
    let mut sent = BTreeMap::new();
    for (_, item) in questionnaire.items() {
        let values: Vec<String> = match item {
            Item::Multiple { options, .. } => (0..options.len())
                .filter_map(|i| form.get(&format!("{}[{i}]", item.id())).map(str::to_owned))
                .collect(),
            _ => form.get(item.id()).map(str::to_owned).into_iter().collect(),
        };
        sent.insert(item.id().to_owned(), values);
    }
    sent
}

async fn session_for_survey(
    state: &AppState,
    headers: &HeaderMap,
) -> Result<Result<SessionRow, Response>, PageError> {
    let Some((session, stage)) = current(state, headers).await? else {
        return Ok(Err(no_session()));
    };
    at_step(state, session, stage, Step::Questionnaire, "survey-not-yet")
}

/// The session of a page of step `here`: a session at another step is
/// sent there, one whose game is not over is told so (`not_yet`, a
/// catalogue id), with the way back to it.
fn at_step(
    state: &AppState,
    session: SessionRow,
    stage: SessionStage,
    here: Step,
    not_yet: &str,
) -> Result<Result<SessionRow, Response>, PageError> {
    match step(state, &session, stage) {
        now if now == here => Ok(Ok(session)),
        Step::Game => Err(
            PageError::new(StatusCode::CONFLICT, tr("not-yet-title"), tr(not_yet))
                .with_link(Step::Game.page(), "Back to the game"),
        ),
        elsewhere => Ok(Err(Redirect::to(elsewhere.page()).into_response())),
    }
}

/// The questionnaire, all its pages in one form (only once tested): by
/// default the 18 seven-point statements and an optional comment.
#[utoipa::path(get, path = "/survey", tag = "participant",
    security((), ("session_cookie" = [])),
    responses(
        (status = 200, description = "The questionnaire", content_type = "text/html"),
        (status = 303, description = "No session (no cookie, or not a session's): to /consent; already answered: onwards"),
        (status = 409, description = "The game is not over", content_type = "text/html"),
    ))]
async fn survey_page(State(state): State<AppState>, headers: HeaderMap) -> Result<Response, PageError> {
    match session_for_survey(&state, &headers).await? {
        Ok(_) => Ok(page("survey.html", survey_view(&state, &BTreeMap::new(), &[], None))?.into_response()),
        Err(response) => Ok(response),
    }
}

/// Stores the questionnaire; missing answers are named and the form kept.
#[utoipa::path(post, path = "/survey", tag = "participant",
    security((), ("session_cookie" = [])),
    request_body(content = SurveyForm, content_type = "application/x-www-form-urlencoded",
        description = "Each item's id: by default `q1`..`q18` (1..7) and `comment`; a multiple choice's boxes are `<id>[<n>]`"),
    responses(
        (status = 303, description = "Stored (or already answered): on to the raffle or the thanks; no session (no cookie, or not a session's), whatever the form sent: to /consent"),
        (status = 409, description = "The game is not over", content_type = "text/html"),
        (status = 422, description = "Missing or invalid answers, named on the page; no form at all (no body, no content type)", content_type = "text/html"),
    ))]
async fn survey_submit(
    State(state): State<AppState>,
    headers: HeaderMap,
    form: FormFields,
) -> Result<Response, PageError> {
    refuse_no_form(&form)?;
    let session = match session_for_survey(&state, &headers).await? {
        Ok(s) => s,
        Err(response) => return Ok(response),
    };
    let sent = sent_values(&state, &form);
    match participant::submit_survey(&state, &session.id, &Submission::ByItem(sent.clone())).await {
        Ok(()) | Err(SurveyError::AlreadyAnswered) => {}
        Err(SurveyError::InvalidAnswers(refused)) => {
            let view = survey_view(&state, &sent, &refused.item_ids(), Some(refused.message()));
            return page_with_status(StatusCode::UNPROCESSABLE_ENTITY, "survey.html", view);
        }
        Err(SurveyError::CommentTooLong) => {
            let view = survey_view(
                &state,
                &sent,
                &["comment".to_owned()],
                Some(tr_with(
                    "survey-comment-too-long",
                    &[("max", (COMMENT_LIMIT as i64).into())],
                )),
            );
            return page_with_status(StatusCode::UNPROCESSABLE_ENTITY, "survey.html", view);
        }
        Err(SurveyError::Store(e)) => return Err(e.into()),
        Err(SurveyError::NoSession) => return Ok(no_session()),
        Err(SurveyError::NotTested) => {
            return Err(PageError::new(
                StatusCode::CONFLICT,
                tr("not-yet-title"),
                tr("play-not-over"),
            ));
        }
    }
    let next = if state.study.raffle.enabled {
        "/raffle"
    } else {
        "/thanks"
    };
    Ok((
        AppendHeaders([(SET_COOKIE, auth::finished_cookie())]),
        Redirect::to(next),
    )
        .into_response())
}

fn raffle_view(state: &AppState, email: &str, error: Option<String>) -> minijinja::Value {
    context! {
        title => tr("title-raffle"),
        study_title => &state.study.title,
        in_session => true,
        tickets => state.study.raffle.tickets_per_entry,
        email,
        error,
    }
}

async fn session_for_raffle(
    state: &AppState,
    headers: &HeaderMap,
) -> Result<Result<SessionRow, Response>, PageError> {
    let Some((session, stage)) = current(state, headers).await? else {
        return Ok(Err(no_session()));
    };
    if !state.study.raffle.enabled || session.raffle_entered {
        return Ok(Err(Redirect::to(Step::Done.page()).into_response()));
    }
    at_step(state, session, stage, Step::Raffle, "raffle-not-yet")
}

/// An email address for the raffle (only once surveyed).
#[utoipa::path(get, path = "/raffle", tag = "participant",
    security((), ("session_cookie" = [])),
    responses(
        (status = 200, description = "The raffle form", content_type = "text/html"),
        (status = 303, description = "No session (no cookie, or not a session's): to /consent; not yet surveyed, already entered, or no raffle: onwards"),
        (status = 409, description = "The game is not over", content_type = "text/html"),
    ))]
async fn raffle_page(State(state): State<AppState>, headers: HeaderMap) -> Result<Response, PageError> {
    match session_for_raffle(&state, &headers).await? {
        Ok(_) => Ok(page("raffle.html", raffle_view(&state, "", None))?.into_response()),
        Err(response) => Ok(response),
    }
}

/// Enters the raffle, then /thanks.
#[utoipa::path(post, path = "/raffle", tag = "participant",
    security((), ("session_cookie" = [])),
    request_body(content = RaffleForm, content_type = "application/x-www-form-urlencoded", description = "`email`"),
    responses(
        (status = 303, description = "Entered (or already entered, or no raffle): on to /thanks; no session (no cookie, or not a session's), whatever the form: to /consent; not yet surveyed: to /survey"),
        (status = 409, description = "This address has already entered, or the game is not over", content_type = "text/html"),
        (status = 422, description = "Not an email address; no form at all (no body, no content type)", content_type = "text/html"),
    ))]
async fn raffle_submit(
    State(state): State<AppState>,
    headers: HeaderMap,
    form: FormFields,
) -> Result<Response, PageError> {
    refuse_no_form(&form)?;
    let session = match session_for_raffle(&state, &headers).await? {
        Ok(s) => s,
        Err(response) => return Ok(response),
    };
    let typed = form.get("email").unwrap_or_default().to_owned();
    match participant::enter_raffle(&state, &session.id, &typed).await {
        Ok(_) | Err(RaffleError::SessionEntered) => Ok(Redirect::to("/thanks").into_response()),
        Err(RaffleError::InvalidEmail(_)) => {
            let view = raffle_view(&state, &typed, Some(tr("raffle-invalid-email")));
            page_with_status(StatusCode::UNPROCESSABLE_ENTITY, "raffle.html", view)
        }
        Err(RaffleError::EmailEntered) => {
            let view = raffle_view(&state, &typed, Some(tr("raffle-email-entered")));
            page_with_status(StatusCode::CONFLICT, "raffle.html", view)
        }
        Err(RaffleError::NotSurveyed) => Ok(Redirect::to("/survey").into_response()),
        Err(RaffleError::NoSession) => Ok(no_session()),
        // A preview sees the participant's way on; nothing is entered.
        Err(RaffleError::Disabled | RaffleError::Preview) => Ok(Redirect::to("/thanks").into_response()),
        Err(RaffleError::Store(e)) => Err(e.into()),
    }
}

/// The end.
#[utoipa::path(get, path = "/thanks", tag = "participant",
    security((), ("session_cookie" = [])),
    responses(
        (status = 200, description = "Thanks (MTurk: the form that submits the assignment)", content_type = "text/html"),
        (status = 303, description = "The game is not over: back to /play; a platform's participant: back to the platform with the completion code"),
    ))]
async fn thanks(State(state): State<AppState>, headers: HeaderMap) -> Result<Response, PageError> {
    let session = current(&state, &headers).await?;
    // Thanks once the game and the questionnaire are over (a raffle is
    // optional: its page links here).
    if let Some((_, stage)) = &session
        && let back @ (Step::Game | Step::Questionnaire) = Step::of(*stage, false)
    {
        return Ok(Redirect::to(back.page()).into_response());
    }
    if let Some((row, _)) = &session {
        let recruit = participant::recruit_of(&state, &row.id).await?;
        // On to the researcher's external questionnaire, which sends a
        // platform's participant on to the platform itself.
        if let Some(external) = &state.study.external_questionnaire {
            let participant = recruit.as_ref().map(Recruit::participant).unwrap_or_default();
            return Ok(Redirect::to(&external.url(&row.id.to_string(), participant)).into_response());
        }
        if let Some(recruit) = recruit {
            return exit(&state, &recruit, Outcome::Completed);
        }
    }
    Ok(page(
        "thanks.html",
        context! {
            title => tr("title-thanks"),
            study_title => &state.study.title,
            in_session => session.is_some(),
            finished => session.is_some(),
            entered => session.as_ref().is_some_and(|(s, _)| s.raffle_entered),
        },
    )?
    .into_response())
}

/// Withdrawal: what it deletes, and a button.
#[utoipa::path(get, path = "/withdraw", tag = "participant",
    responses((status = 200, description = "The withdrawal page", content_type = "text/html")))]
async fn withdraw_page(State(state): State<AppState>, headers: HeaderMap) -> Result<Html<String>, PageError> {
    let in_session = current(&state, &headers).await?.is_some();
    withdraw_form(&state, in_session)
}

fn withdraw_form(state: &AppState, in_session: bool) -> Result<Html<String>, PageError> {
    page(
        "withdraw.html",
        context! { title => tr("title-withdraw"), study_title => &state.study.title, in_session },
    )
}

/// Deletes everything of this browser's session.
#[utoipa::path(post, path = "/withdraw", tag = "participant",
    request_body(content_type = "application/x-www-form-urlencoded", description = "No fields (the button)"),
    responses(
        (status = 200, description = "Deleted", content_type = "text/html"),
        (status = 303, description = "Deleted, a platform's participant: back to the platform with the withdrawal code"),
    ))]
async fn withdraw_submit(
    State(state): State<AppState>,
    headers: HeaderMap,
    // The button sends no fields; read only so that a body of another type gets the 415 of every form.
    _form: FormFields,
) -> Result<Response, PageError> {
    let Some((session, _)) = current(&state, &headers).await? else {
        return Ok(withdraw_form(&state, false)?.into_response());
    };
    let recruit = participant::withdraw(&state, &session.id).await?;
    tracing::info!(session = %session.id, "session withdrawn");
    let cleared: HeaderValue = auth::clear_session_cookie();
    if let Some(recruit) = recruit {
        let mut response = exit(&state, &recruit, Outcome::Withdrew)?;
        response.headers_mut().append(SET_COOKIE, cleared);
        return Ok(response);
    }
    Ok((
        AppendHeaders([(SET_COOKIE, cleared)]),
        message_page(&state, &tr("deleted-title"), &tr("deleted"))?,
    )
        .into_response())
}

/// A browser that cannot run the game (no WebAssembly or no canvas), as the
/// introduction's and the game's checks find: a platform's participant goes
/// back with the platform's code, others read why.
#[utoipa::path(get, path = "/unsupported", tag = "participant",
    params(RecruitmentIds),
    responses(
        (status = 200, description = "Why the game cannot run here", content_type = "text/html"),
        (status = 303, description = "A platform's participant: back to the platform with its code"),
        (status = 400, description = "A platform's study without its ids, or with malformed ones", content_type = "text/html"),
    ))]
async fn unsupported(
    State(state): State<AppState>,
    headers: HeaderMap,
    query: QueryFields,
) -> Result<Response, PageError> {
    // The session's own ids first (the game's check), else the link's.
    let recruit = match current(&state, &headers).await? {
        Some((session, _)) => participant::recruit_of(&state, &session.id).await?,
        None => match state.study.arrival(|name| query.get(name))? {
            Arrival::Recruit(recruit) => Some(recruit),
            Arrival::Anonymous | Arrival::Preview => None,
        },
    };
    if let Some(recruit) = recruit {
        return exit(&state, &recruit, Outcome::UnsupportedBrowser);
    }
    Ok(message_page(&state, &tr("unsupported-title"), &tr("unsupported"))?.into_response())
}
