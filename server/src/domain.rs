//! The server's own values, parsed at the edge: a value of these types is
//! valid by construction ("parse, don't validate").

use rand::TryRngCore;
use rand::rngs::OsRng;
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use crate::clock::Timestamp;
use crate::config::SURVEY_ITEMS;

/// Random bytes from the operating system.
fn os_bytes<const N: usize>() -> [u8; N] {
    let mut bytes = [0u8; N];
    OsRng
        .try_fill_bytes(&mut bytes)
        .expect("the operating system's random numbers");
    bytes
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256, hex-encoded.
pub fn sha256_hex(data: &[u8]) -> String {
    hex(&Sha256::digest(data))
}

/// A session's secret: 128 random bits, hex-encoded, held by the
/// participant's cookie or a bot. The server stores only its hash.
#[derive(Clone, PartialEq, Eq)]
pub struct SessionToken(String);

/// 128 random bits, hex-encoded: a session's token, an admin's sign-in.
fn random_hex128() -> String {
    hex(&os_bytes::<16>())
}

/// `text` as 128 bits in hex (lower-cased), if it can be that at all.
fn hex128(text: &str) -> Option<String> {
    let text = text.trim();
    (text.len() == 32 && text.bytes().all(|b| b.is_ascii_hexdigit())).then(|| text.to_ascii_lowercase())
}

impl SessionToken {
    pub fn generate() -> Self {
        SessionToken(random_hex128())
    }

    /// What a caller sent, if it can be a token at all.
    pub fn parse(text: &str) -> Option<Self> {
        hex128(text).map(SessionToken)
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The form kept in the database.
    pub fn hash(&self) -> String {
        sha256_hex(self.0.as_bytes())
    }
}

impl std::fmt::Debug for SessionToken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SessionToken([REDACTED])")
    }
}

/// The researcher's sign-in: 128 random bits, hex-encoded, held by the
/// admin cookie. The server stores only [`AdminSessionId::hash`], which is
/// bound to the admin token the sign-in used: once the token changes, no
/// stored hash matches any cookie, so every sign-in is revoked.
#[derive(Clone, PartialEq, Eq)]
pub struct AdminSessionId(String);

impl AdminSessionId {
    pub fn generate() -> Self {
        AdminSessionId(random_hex128())
    }

    /// What a cookie holds, if it can be an id at all.
    pub fn parse(text: &str) -> Option<Self> {
        hex128(text).map(AdminSessionId)
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The form kept in the database: SHA-256 of the id and the admin token.
    /// Not a hash of the token alone, which a copy of the database would let
    /// anyone test guesses of a chosen token against; this one needs the id
    /// too, which only the cookie holds.
    pub fn hash(&self, admin_token: &str) -> String {
        let keyed = format!(
            "sophie-admin-session:{}:{admin_token}:{}",
            admin_token.len(),
            self.0
        );
        sha256_hex(keyed.as_bytes())
    }
}

/// A short tag of the admin token, kept to tell at start that the token
/// changed (then every sign-in is deleted). 16 bits: a change goes unseen
/// once in 65,536 (and its sign-ins are still refused, by
/// [`AdminSessionId::hash`]), while a copy of the database tells almost
/// nothing about a chosen token.
pub fn admin_token_tag(admin_token: &str) -> String {
    let digest = Sha256::digest(format!("sophie-admin-token-tag:{admin_token}").as_bytes());
    hex(&digest[..2])
}

impl std::fmt::Debug for AdminSessionId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("AdminSessionId([REDACTED])")
    }
}

/// A session's public id (in URLs and the exports): a random UUID, version 4,
/// written hyphenated in lower case (`1b4e28ba-2fa1-4d2b-883f-0016d3cca427`).
///
/// Sessions stored before ids were UUIDs keep their id of 16 lower-case hex
/// digits (64 random bits): a `SessionId` is either, and reads back as the
/// one it is; every new one is a UUID. The text is the id's only form: it
/// parses only as it is written (no upper case, no braces, no `urn:`), so
/// that [`Display`](std::fmt::Display) gives back exactly the text that was
/// stored or sent. A text that is neither form names no session.
///
/// SQLite has no UUID type: the store keeps the text in a `TEXT` column
/// (`store::types`). PostgreSQL would store it as `uuid`, once the legacy
/// ids are migrated to UUIDs of their own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SessionId(SessionIdForm);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum SessionIdForm {
    Uuid(uuid::Uuid),
    /// Before UUIDs: 64 random bits.
    Legacy(u64),
}

impl SessionId {
    /// A new, random id (a UUID v4 from the operating system's random numbers).
    #[allow(clippy::new_without_default)]
    pub fn new() -> SessionId {
        SessionId(SessionIdForm::Uuid(uuid::Uuid::new_v4()))
    }

    /// Whether this is an id of the form before UUIDs.
    pub fn is_legacy(&self) -> bool {
        matches!(self.0, SessionIdForm::Legacy(_))
    }
}

impl std::fmt::Display for SessionId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            SessionIdForm::Uuid(id) => write!(f, "{}", id.hyphenated()),
            SessionIdForm::Legacy(bits) => write!(f, "{bits:016x}"),
        }
    }
}

crate::text::from_str_by!(SessionId, "a session id", SessionId::parse);

impl SessionId {
    /// A session id written exactly as it is stored and shown (so it names
    /// no session otherwise).
    pub fn parse(text: &str) -> Option<SessionId> {
        let lower_hex = |b: u8| matches!(b, b'0'..=b'9' | b'a'..=b'f');
        let form = match text.len() {
            36 if text.bytes().all(|b| lower_hex(b) || b == b'-') => {
                // 36 characters are the hyphenated form only; `try_parse`
                // checks where the hyphens are.
                uuid::Uuid::try_parse(text).ok().map(SessionIdForm::Uuid)
            }
            16 if text.bytes().all(lower_hex) => {
                u64::from_str_radix(text, 16).ok().map(SessionIdForm::Legacy)
            }
            _ => None,
        };
        form.map(SessionId)
    }
}

/// As its text (JSON, the pages).
impl serde::Serialize for SessionId {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// A random id for a raffle entry or draw.
pub fn new_random_id() -> String {
    hex(&os_bytes::<12>())
}

/// The largest seed a client gets: 2^53, so JavaScript numbers hold it exactly.
pub const SEED_LIMIT: u64 = 1 << 53;

/// A session's agent seed, in [0, 2^53).
pub fn new_seed() -> u64 {
    u64::from_le_bytes(os_bytes::<8>()) % SEED_LIMIT
}

/// A new admin token (printed at first start).
pub fn new_admin_token() -> String {
    hex(&os_bytes::<24>())
}

/// Compares two secrets in time that does not depend on where they differ
/// (both are hashed first, so not on their lengths either).
pub fn secrets_equal(a: &str, b: &str) -> bool {
    let (a, b) = (Sha256::digest(a.as_bytes()), Sha256::digest(b.as_bytes()));
    a.as_slice().ct_eq(b.as_slice()).into()
}

/// An email address for the raffle: trimmed and lower-cased, so one address
/// is one entry however it is typed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Email(String);

impl Email {
    pub fn parse(text: &str) -> Result<Email, String> {
        let text = text.trim().to_lowercase();
        if text.is_empty() {
            return Err("please enter an email address".into());
        }
        if text.len() > 254 {
            return Err("this email address is too long".into());
        }
        let Some((local, domain)) = text.split_once('@') else {
            return Err("an email address has an @ in it".into());
        };
        let valid = !local.is_empty()
            && !domain.contains('@')
            && domain.contains('.')
            && !domain.starts_with('.')
            && !domain.ends_with('.')
            && !text
                .chars()
                .any(|c| c.is_whitespace() || c.is_control() || matches!(c, '<' | '>' | ',' | ';'));
        if valid {
            Ok(Email(text))
        } else {
            Err(format!("`{text}` does not look like an email address"))
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// The 18 answers of the questionnaire, each 1 to 7.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SurveyAnswers([u8; SURVEY_ITEMS]);

/// What is wrong with a questionnaire, item by item (1-based).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SurveyProblems {
    pub missing: Vec<usize>,
    pub out_of_range: Vec<usize>,
    pub wrong_count: Option<usize>,
}

impl SurveyProblems {
    pub fn message(&self) -> String {
        if let Some(n) = self.wrong_count {
            return format!("there must be exactly {SURVEY_ITEMS} answers, not {n}");
        }
        let list = |v: &[usize]| v.iter().map(|i| format!("q{i}")).collect::<Vec<_>>().join(", ");
        let mut parts = Vec::new();
        if !self.missing.is_empty() {
            parts.push(format!("please answer {}", list(&self.missing)));
        }
        if !self.out_of_range.is_empty() {
            parts.push(format!(
                "answers must be whole numbers from 1 to 7 ({})",
                list(&self.out_of_range)
            ));
        }
        parts.join("; ")
    }
}

impl SurveyAnswers {
    /// From possibly missing answers (a form) or numbers of any kind (JSON).
    pub fn parse(answers: &[Option<f64>]) -> Result<SurveyAnswers, SurveyProblems> {
        let mut problems = SurveyProblems {
            missing: Vec::new(),
            out_of_range: Vec::new(),
            wrong_count: (answers.len() != SURVEY_ITEMS).then_some(answers.len()),
        };
        if problems.wrong_count.is_some() {
            return Err(problems);
        }
        let mut out = [0u8; SURVEY_ITEMS];
        for (i, answer) in answers.iter().enumerate() {
            match answer {
                None => problems.missing.push(i + 1),
                Some(v) if v.fract() == 0.0 && (1.0..=7.0).contains(v) => out[i] = *v as u8,
                Some(_) => problems.out_of_range.push(i + 1),
            }
        }
        if problems.missing.is_empty() && problems.out_of_range.is_empty() {
            Ok(SurveyAnswers(out))
        } else {
            Err(problems)
        }
    }

    pub fn values(&self) -> &[u8; SURVEY_ITEMS] {
        &self.0
    }
}

pub use shared::api::SessionStage;

/// An unfinished session not seen since `cutoff` was abandoned. The store
/// writes the same rule in SQL (`store::NOT_ABANDONED`, its negation), to
/// count the sessions that balance the assignment and the overview's
/// drop-off: change both together.
pub fn abandoned(stage: SessionStage, last_seen_at: Timestamp, cutoff: Timestamp) -> bool {
    !stage.finished() && last_seen_at < cutoff
}

/// Why a session is excluded from analyses: a non-empty sentence.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExclusionReason(String);

impl ExclusionReason {
    pub fn parse(text: &str) -> Result<Self, String> {
        let text = text.trim();
        if text.is_empty() {
            Err("an exclusion needs a reason".into())
        } else if text.chars().count() > 1000 {
            Err("the reason is longer than 1000 characters".into())
        } else {
            Ok(ExclusionReason(text.to_owned()))
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_128_random_bits() {
        let a = SessionToken::generate();
        assert_eq!(a.as_str().len(), 32);
        assert_ne!(a, SessionToken::generate());
        assert_eq!(SessionToken::parse(a.as_str()), Some(a.clone()));
        assert_eq!(SessionToken::parse("not a token"), None);
        assert!(!format!("{a:?}").contains(a.as_str()));
    }

    #[test]
    fn an_email_is_trimmed_and_lower_cased() {
        assert_eq!(
            Email::parse("  Ada@Example.ORG ").unwrap().as_str(),
            "ada@example.org"
        );
    }

    #[test]
    fn an_email_without_a_domain_is_rejected() {
        for bad in [
            "",
            "ada",
            "ada@",
            "@example.org",
            "ada@example",
            "a b@example.org",
            "a@b@c.org",
        ] {
            assert!(Email::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_survey_with_a_missing_answer_names_it() {
        let mut answers = vec![Some(4.0); SURVEY_ITEMS];
        answers[2] = None;
        answers[5] = Some(8.0);
        let problems = SurveyAnswers::parse(&answers).unwrap_err();
        assert_eq!(problems.missing, vec![3]);
        assert_eq!(problems.out_of_range, vec![6]);
        assert!(problems.message().contains("q3"));
    }

    #[test]
    fn a_survey_answer_must_be_a_whole_number() {
        let mut answers = vec![Some(4.0); SURVEY_ITEMS];
        answers[0] = Some(2.5);
        assert!(SurveyAnswers::parse(&answers).is_err());
        assert!(SurveyAnswers::parse(&[Some(1.0); 17]).is_err());
        assert!(SurveyAnswers::parse(&[Some(7.0); SURVEY_ITEMS]).is_ok());
    }

    #[test]
    fn secrets_compare_equal_only_when_equal() {
        assert!(secrets_equal("abc", "abc"));
        assert!(!secrets_equal("abc", "abd"));
        assert!(!secrets_equal("abc", "abcd"));
    }

    #[test]
    fn a_secret_differing_anywhere_or_in_length_is_not_equal() {
        let token = new_admin_token();
        assert!(secrets_equal(&token, &token.clone()));
        let mut first = token.clone().into_bytes();
        first[0] = if first[0] == b'a' { b'b' } else { b'a' };
        let mut last = token.clone().into_bytes();
        let end = last.len() - 1;
        last[end] = if last[end] == b'a' { b'b' } else { b'a' };
        for (what, other) in [
            ("the first byte", String::from_utf8(first).unwrap()),
            ("the last byte", String::from_utf8(last).unwrap()),
            ("one byte more", format!("{token}0")),
            ("one byte less", token[..token.len() - 1].to_owned()),
            ("empty", String::new()),
        ] {
            assert!(!secrets_equal(&other, &token), "differs in {what}");
            assert!(!secrets_equal(&token, &other), "differs in {what}, the other way");
        }
    }

    #[test]
    fn new_session_tokens_are_distinct_lower_case_hex_of_128_bits() {
        let tokens: std::collections::HashSet<String> = (0..1000)
            .map(|_| SessionToken::generate().as_str().to_owned())
            .collect();
        assert_eq!(tokens.len(), 1000);
        for token in &tokens {
            assert_eq!(token.len(), 32, "{token}");
            assert!(
                token.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')),
                "{token}"
            );
        }
    }

    #[test]
    fn an_admin_session_hash_depends_on_the_admin_token() {
        let id = AdminSessionId::generate();
        assert_eq!(
            AdminSessionId::parse(&id.as_str().to_uppercase()),
            Some(id.clone())
        );
        assert_eq!(id.hash("token-a"), id.hash("token-a"));
        assert_ne!(
            id.hash("token-a"),
            id.hash("token-b"),
            "a new token revokes every sign-in"
        );
        assert_ne!(id.hash("token-a"), AdminSessionId::generate().hash("token-a"));
        assert_eq!(AdminSessionId::parse("not an id"), None);
        assert_eq!(admin_token_tag("token-a").len(), 4);
        assert_eq!(admin_token_tag("token-a"), admin_token_tag("token-a"));
    }

    #[test]
    fn new_session_ids_are_distinct_lower_case_uuids_v4() {
        let ids: std::collections::HashSet<SessionId> = (0..1000).map(|_| SessionId::new()).collect();
        assert_eq!(ids.len(), 1000);
        for id in &ids {
            let text = id.to_string();
            let uuid = uuid::Uuid::try_parse(&text).unwrap();
            assert_eq!(uuid.get_version(), Some(uuid::Version::Random), "{text}");
            assert_eq!(text, uuid.hyphenated().to_string());
            assert_eq!(text.len(), 36);
            assert!(!id.is_legacy());
            assert_eq!(text.parse::<SessionId>(), Ok(*id));
        }
    }

    #[test]
    fn a_legacy_session_id_of_16_hex_digits_reads_back_as_written() {
        for legacy in ["0123456789abcdef", "00000000000000ff", "ffffffffffffffff"] {
            let id: SessionId = legacy.parse().unwrap();
            assert!(id.is_legacy());
            assert_eq!(id.to_string(), legacy);
        }
    }

    #[test]
    fn a_text_of_another_form_is_no_session_id() {
        let uuid = SessionId::new().to_string();
        for bad in [
            String::new(),
            "nope".into(),
            "0123456789ABCDEF".into(),
            "0123456789abcde".into(),
            "0123456789abcdef0".into(),
            "0123456789abcdeg".into(),
            "+123456789abcdef".into(),
            uuid.to_uppercase(),
            uuid.replace('-', ""),
            format!("{{{uuid}}}"),
            format!("urn:uuid:{uuid}"),
            format!(" {uuid}"),
            uuid.replacen('-', "", 1) + "-",
        ] {
            assert_eq!(
                bad.parse::<SessionId>(),
                Err(crate::text::Unreadable {
                    what: "a session id",
                    text: bad.clone()
                }),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn seeds_fit_in_a_javascript_number() {
        assert!((0..100).all(|_| new_seed() < SEED_LIMIT));
    }

    #[test]
    fn an_empty_exclusion_reason_is_rejected() {
        assert!(ExclusionReason::parse("  ").is_err());
        assert_eq!(ExclusionReason::parse(" bot ").unwrap().as_str(), "bot");
    }
}
