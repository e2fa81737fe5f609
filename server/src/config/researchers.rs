//! `[[server.researchers]]`: named researchers, each with a token of their
//! own and a role. The study file holds the SHA-256 of each token, never the
//! token (`sophie researcher-token` makes a pair), so a copy of the file
//! signs nobody in. The admin token (`admin_token`, or the generated one)
//! keeps working beside them, as a researcher named `admin` with the
//! `admin` role.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

/// The SHA-256 of a token, as the study file writes it (lower-case hexadecimal).
pub fn token_sha256(token: &str) -> String {
    Sha256::digest(token.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// What a researcher may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Reads everything, changes nothing.
    Viewer,
    /// Everything.
    Admin,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::Viewer => "viewer",
            Role::Admin => "admin",
        }
    }

    /// Whether this role may make changes (exclude, delete, draw, ...).
    pub fn may_change(self) -> bool {
        self == Role::Admin
    }
}

/// The name the admin token signs in as (no configured researcher may take it).
pub const ADMIN_TOKEN_NAME: &str = "admin";

/// The longest researcher's name, in characters.
const NAME_LIMIT: usize = 100;

/// One researcher of the study file, as written there.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResearcherEntry {
    pub name: String,
    pub role: Role,
    /// The SHA-256 of the researcher's token, 64 hexadecimal digits.
    pub token_sha256: String,
}

/// A researcher who may sign in: a valid name and a token's hash.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Researcher {
    name: String,
    role: Role,
    /// Lower-case hexadecimal.
    token_sha256: String,
}

impl Researcher {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// What the researcher's sign-ins are bound to (`AdminSessionId::hash`):
    /// their name and their token's hash, so that a new token, or a new
    /// name, refuses the sign-ins of the old.
    pub fn sign_in_key(&self) -> String {
        format!("researcher:{}:{}", self.name, self.token_sha256)
    }

    /// Whether `token` is this researcher's (compared in constant time).
    pub fn holds(&self, token: &str) -> bool {
        // Both sides are 64 hexadecimal digits: compared in constant time.
        token_sha256(token)
            .as_bytes()
            .ct_eq(self.token_sha256.as_bytes())
            .into()
    }
}

/// Every configured researcher, names distinct.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Researchers(Vec<Researcher>);

impl Researchers {
    /// Checks the file's entries: a name (not `admin`, at most 100
    /// characters, each once) and a hash of 64 hexadecimal digits.
    pub fn parse(entries: Vec<ResearcherEntry>) -> Result<Researchers, String> {
        let mut researchers: Vec<Researcher> = Vec::with_capacity(entries.len());
        for entry in entries {
            let name = entry.name.trim().to_owned();
            if name.is_empty() || name.chars().count() > NAME_LIMIT || name.chars().any(char::is_control) {
                return Err(format!(
                    "a researcher's `name` must be 1 to {NAME_LIMIT} characters, not `{}`",
                    entry.name
                ));
            }
            if name == ADMIN_TOKEN_NAME {
                return Err(format!(
                    "the researcher name `{ADMIN_TOKEN_NAME}` is the admin token's: choose another"
                ));
            }
            if researchers.iter().any(|r| r.name == name) {
                return Err(format!("the researcher `{name}` is named twice"));
            }
            let hash = entry.token_sha256.trim().to_ascii_lowercase();
            if hash.len() != 64 || !hash.bytes().all(|b| b.is_ascii_hexdigit()) {
                return Err(format!(
                    "researcher `{name}`: `token_sha256` must be the SHA-256 of the token, 64 hexadecimal digits \
                     (`sophie researcher-token` makes one)"
                ));
            }
            researchers.push(Researcher {
                name,
                role: entry.role,
                token_sha256: hash,
            });
        }
        Ok(Researchers(researchers))
    }

    pub fn iter(&self) -> impl Iterator<Item = &Researcher> {
        self.0.iter()
    }

    /// The researcher whose token this is.
    pub fn holding(&self, token: &str) -> Option<&Researcher> {
        // Every entry is compared, so the time does not tell which matched.
        self.0
            .iter()
            .fold(None, |found, r| if r.holds(token) { Some(r) } else { found })
    }

    /// The entries as the study file writes them.
    pub fn entries(&self) -> Vec<ResearcherEntry> {
        self.0
            .iter()
            .map(|r| ResearcherEntry {
                name: r.name.clone(),
                role: r.role,
                token_sha256: r.token_sha256.clone(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(name: &str, role: Role, token: &str) -> ResearcherEntry {
        ResearcherEntry {
            name: name.into(),
            role,
            token_sha256: token_sha256(token),
        }
    }

    #[test]
    fn a_researcher_is_found_by_their_token_and_nobody_by_another() {
        let researchers = Researchers::parse(vec![
            entry("ada", Role::Admin, "token-of-ada"),
            entry("bo", Role::Viewer, "token-of-bo"),
        ])
        .unwrap();
        assert_eq!(researchers.holding("token-of-bo").unwrap().name(), "bo");
        assert_eq!(researchers.holding("token-of-bo").unwrap().role(), Role::Viewer);
        assert_eq!(researchers.holding("token-of-ada").unwrap().role(), Role::Admin);
        assert!(researchers.holding("token-of-cy").is_none());
        assert!(researchers.holding("").is_none());
    }

    #[test]
    fn a_bad_name_or_hash_is_refused_and_says_why() {
        let twice = Researchers::parse(vec![
            entry("ada", Role::Admin, "a"),
            entry("ada", Role::Viewer, "b"),
        ]);
        assert!(twice.unwrap_err().contains("twice"));
        let admin = Researchers::parse(vec![entry("admin", Role::Viewer, "a")]);
        assert!(admin.unwrap_err().contains("admin token"));
        let blank = Researchers::parse(vec![entry("  ", Role::Viewer, "a")]);
        assert!(blank.unwrap_err().contains("name"));
        let plain = Researchers::parse(vec![ResearcherEntry {
            token_sha256: "the-token-itself".into(),
            ..entry("ada", Role::Admin, "a")
        }]);
        assert!(plain.unwrap_err().contains("SHA-256"));
    }

    #[test]
    fn a_hash_written_in_capitals_is_the_same_hash() {
        let mut upper = entry("ada", Role::Admin, "t");
        upper.token_sha256 = upper.token_sha256.to_ascii_uppercase();
        assert!(Researchers::parse(vec![upper]).unwrap().holding("t").is_some());
    }

    #[test]
    fn a_tokens_hash_is_its_sha256_in_hexadecimal() {
        // `printf %s abc | sha256sum`
        assert_eq!(
            token_sha256("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn only_an_admin_may_change() {
        assert!(Role::Admin.may_change());
        assert!(!Role::Viewer.may_change());
    }
}
