//! The configuration's layers, refusals and defaults.

use std::path::PathBuf;
use std::time::Duration;

use secrecy::ExposeSecret;

use super::load::ServerFile;
use super::*;
use crate::recruitment::Recruitment;

fn env(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

#[test]
fn the_defaults_are_a_valid_study() {
    let s = Settings::load(Overrides::default(), Vec::new()).unwrap();
    assert_eq!(s.server.addr.to_string(), "127.0.0.1:8080");
    assert_eq!(s.study.conditions.len(), 4);
    assert_eq!(s.study.survey.len(), SURVEY_ITEMS);
    assert_eq!(s.study.raffle.tickets_per_entry, 3);
    assert!(s.server.admin_token.is_none(), "no built-in admin token");
}

#[test]
fn a_study_file_sets_only_what_it_names() {
    let s = Settings::from_toml(
        "title = \"Pilot\"\nassignment = \"random\"\n[timing]\naction_ms = 500\n[server]\naddr = \"127.0.0.1:9000\"\n",
    )
    .unwrap();
    assert_eq!(s.study.title, "Pilot");
    assert_eq!(s.study.assignment, AssignmentPolicy::Random);
    assert_eq!(s.study.timing.action_ms, 500);
    assert_eq!(s.study.timing.guidance_wait_ms, 1500);
    assert_eq!(s.server.addr.port(), 9000);
    assert!(Settings::from_toml("titel = \"typo\"").is_err());
}

#[test]
fn flags_win_over_the_environment_which_wins_over_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("study.toml");
    std::fs::write(&file, "target = 10\n[server]\ndb = \"file.db\"\n").unwrap();
    let flags = Overrides {
        study: Some(file),
        db: Some(PathBuf::from("flag.db").into()),
        ..Default::default()
    };
    let s = Settings::load(
        flags,
        env(&[
            ("SOPHIE_DB", "env.db"),
            ("SOPHIE_TARGET", "20"),
            ("SOPHIE_ADMIN_TOKEN", "s3cret"),
        ]),
    )
    .unwrap();
    assert_eq!(s.server.db, StudyDb::File(PathBuf::from("flag.db")));
    assert_eq!(s.study.target, 20);
    assert_eq!(s.server.admin_token.as_ref().unwrap().expose_secret(), "s3cret");
}

#[test]
fn the_static_files_are_the_embedded_ones_unless_a_folder_is_named() {
    let defaults = Settings::load(Overrides::default(), Vec::new()).unwrap();
    assert_eq!(defaults.server.static_dir, None);
    let from_file = Settings::from_toml("[server]\nstatic_dir = \"file-static\"\n").unwrap();
    assert_eq!(from_file.server.static_dir, Some(PathBuf::from("file-static")));
    let from_env = Settings::load(Overrides::default(), env(&[("SOPHIE_STATIC_DIR", "env-static")])).unwrap();
    assert_eq!(from_env.server.static_dir, Some(PathBuf::from("env-static")));
    let emptied = Settings::load(Overrides::default(), env(&[("SOPHIE_STATIC_DIR", "")])).unwrap();
    assert_eq!(emptied.server.static_dir, None);
    let flags = Overrides {
        static_dir: Some(PathBuf::from("flag-static")),
        ..Default::default()
    };
    let from_flag = Settings::load(flags, env(&[("SOPHIE_STATIC_DIR", "env-static")])).unwrap();
    assert_eq!(from_flag.server.static_dir, Some(PathBuf::from("flag-static")));
}

#[test]
fn a_study_database_is_a_file_or_a_postgres_url_and_its_password_is_never_shown() {
    assert_eq!("data/x.db".parse(), Ok(StudyDb::File(PathBuf::from("data/x.db"))));
    let db: StudyDb = "postgres://sophie:hunter2@db.lab:5432/study".parse().unwrap();
    assert!(db.shared_by_processes());
    assert_eq!(db.to_string(), "postgres://sophie:***@db.lab:5432/study");
    assert!(!format!("{db:?}").contains("hunter2"));
    let StudyDb::Postgres(url) = &db else {
        panic!("{db:?}")
    };
    assert_eq!(url.expose(), "postgres://sophie:hunter2@db.lab:5432/study");
    let plain: StudyDb = "postgresql:///study?host=/run/pg".parse().unwrap();
    assert_eq!(plain.to_string(), "postgresql:///study?host=/run/pg");
    let wrong = "mysql://x/y".parse::<StudyDb>().unwrap_err();
    assert!(wrong.contains("mysql://"), "{wrong}");
    assert!("  ".parse::<StudyDb>().is_err());
    let from_env = Settings::load(Overrides::default(), env(&[("SOPHIE_DB", "postgres://h/s")])).unwrap();
    assert!(from_env.server.db.shared_by_processes());
}

#[test]
fn the_example_study_file_is_the_defaults() {
    let s = Settings::from_toml(include_str!("../../study.example.toml")).unwrap();
    assert_eq!(s.study, StudyConfig::default());
    assert_eq!(s.server.addr, ServerSettings::default().addr);
    assert_eq!(s.server.db, ServerSettings::default().db);
    assert_eq!(s.server.static_dir, ServerSettings::default().static_dir);
    assert_eq!(s.server.secure_cookies, ServerSettings::default().secure_cookies);
    assert_eq!(s.server.rate_limits, RateLimits::default());
    assert_eq!(s.server.connections, ConnectionLimits::default());
}

#[test]
fn secure_cookies_come_from_the_file_the_environment_or_the_flag() {
    let load = |env_pairs: &[(&str, &str)], flag: Option<bool>| {
        let flags = Overrides {
            secure_cookies: flag,
            ..Default::default()
        };
        Settings::load(flags, env(env_pairs))
            .unwrap()
            .server
            .secure_cookies
    };
    assert!(!load(&[], None), "off by default");
    assert!(load(&[("SOPHIE_SECURE_COOKIES", "true")], None));
    assert!(load(&[], Some(true)));
    assert!(!load(&[("SOPHIE_SECURE_COOKIES", "yes")], Some(false)));
    let file = Settings::from_toml("[server]\nsecure_cookies = true\n").unwrap();
    assert!(file.server.secure_cookies);
}

#[test]
fn rate_limits_are_set_per_group_and_can_be_turned_off() {
    let s = Settings::from_toml(
        "[server.rate_limits]\nenabled = false\n[server.rate_limits.raffle]\nburst = 5\nreplenish_ms = 100\n",
    )
    .unwrap();
    let limits = s.server.rate_limits;
    assert!(!limits.enabled);
    assert_eq!(limits.raffle, RateLimit::new(5, 100));
    assert_eq!(limits.consent, RateLimits::default().consent);
    let off = Settings::load(Overrides::default(), env(&[("SOPHIE_RATE_LIMITS", "off")])).unwrap();
    assert!(!off.server.rate_limits.enabled);
    let flags = Overrides {
        rate_limits: Some(false),
        ..Default::default()
    };
    assert!(
        !Settings::load(flags, Vec::new())
            .unwrap()
            .server
            .rate_limits
            .enabled
    );
}

#[test]
fn a_rate_limit_without_a_burst_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("study.toml");
    std::fs::write(
        &file,
        "[server.rate_limits.consent]\nburst = 0\nreplenish_ms = 10\n",
    )
    .unwrap();
    let flags = Overrides {
        study: Some(file),
        ..Default::default()
    };
    let err = Settings::load(flags, Vec::new()).unwrap_err();
    assert!(err.to_string().contains("consent"), "{err}");
}

#[test]
fn connection_limits_come_from_the_file_the_environment_or_the_flags() {
    let file = Settings::from_toml("[server.connections]\nidle_timeout_ms = 5000\n").unwrap();
    assert_eq!(file.server.connections.idle_timeout_ms, 5000);
    assert_eq!(file.server.connections.max_connections, 10_000);
    let flags = Overrides {
        max_connections: Some(7),
        ..Default::default()
    };
    let s = Settings::load(
        flags,
        env(&[
            ("SOPHIE_HEADER_READ_TIMEOUT_MS", "250"),
            ("SOPHIE_MAX_CONNECTIONS", "9"),
        ]),
    )
    .unwrap();
    assert_eq!(
        s.server.connections.header_read_timeout(),
        Duration::from_millis(250)
    );
    assert_eq!(s.server.connections.max_connections, 7, "the flag wins");
    let zero = Settings::load(Overrides::default(), env(&[("SOPHIE_IDLE_TIMEOUT_MS", "0")]));
    assert!(zero.unwrap_err().to_string().contains("server.connections"));
}

#[test]
fn the_admin_token_never_prints() {
    let s = Settings::load(Overrides::default(), env(&[("SOPHIE_ADMIN_TOKEN", "s3cret")])).unwrap();
    assert!(!format!("{s:?}").contains("s3cret"));
}

#[test]
fn a_bad_code_book_is_refused_with_the_code_named() {
    let s = Settings::from_toml("[annotations]\ncodes = [{ code = \"echo\", description = \"Repeats.\" }]\n")
        .unwrap();
    assert_eq!(s.study.annotations.codes.len(), 1);
    assert!(s.study.validate().is_ok());
    assert_eq!(StudyConfig::default().annotations.codes.len(), 4);
    for (codes, says) in [
        ("[{ code = \"\" }]", "empty"),
        ("[{ code = \" echo\" }]", "white space"),
        (
            &format!("[{{ code = \"{}\" }}]", "x".repeat(61))[..],
            "longer than 60",
        ),
        ("[{ code = \"echo\" }, { code = \"echo\" }]", "twice"),
    ] {
        let s = Settings::from_toml(&format!("[annotations]\ncodes = {codes}\n")).unwrap();
        let err = s.study.validate().unwrap_err().to_string();
        assert!(
            err.contains("annotations.codes") && err.contains(says),
            "{codes}: {err}"
        );
    }
}

#[test]
fn a_survey_without_eighteen_items_is_refused() {
    let mut study = StudyConfig::default();
    study.survey.pop();
    assert!(study.validate().is_err());
}

#[test]
fn an_unknown_condition_in_the_environment_is_refused() {
    let err = Settings::load(
        Overrides::default(),
        env(&[("SOPHIE_CONDITIONS", "baseline,dance")]),
    )
    .unwrap_err();
    assert!(err.to_string().contains("dance"), "{err}");
}

/// Every key of a study file, as `(path, name, is_table)`: the study's from
/// its defaults (every optional value set, each platform of
/// `[recruitment]` once), the server's from `ServerFile`.
fn every_study_file_key() -> std::collections::BTreeSet<(String, String, bool)> {
    use crate::recruitment::{CompletionCodes, MturkSettings, PoolSettings, ProlificSettings};
    fn walk(prefix: &str, table: &toml::Table, out: &mut std::collections::BTreeSet<(String, String, bool)>) {
        for (name, value) in table {
            let path = if prefix.is_empty() {
                name.clone()
            } else {
                format!("{prefix}.{name}")
            };
            match value {
                toml::Value::Table(inner) => {
                    out.insert((path.clone(), name.clone(), true));
                    walk(&path, inner, out);
                }
                toml::Value::Array(items) if items.iter().all(toml::Value::is_table) && !items.is_empty() => {
                    out.insert((path.clone(), name.clone(), true));
                    for item in items {
                        walk(&path, item.as_table().expect("a table"), out);
                    }
                }
                _ => {
                    out.insert((path, name.clone(), false));
                }
            }
        }
    }
    let codes = CompletionCodes {
        completed: "C1".into(),
        no_consent: Some("C2".into()),
        withdrew: Some("C3".into()),
        already_took_part: Some("C4".into()),
        unsupported_browser: Some("C5".into()),
    };
    let platforms = [
        Recruitment::Link,
        Recruitment::Prolific(ProlificSettings { codes: codes.clone() }),
        Recruitment::Mturk(MturkSettings {
            codes: codes.clone(),
            submit_to: vec!["https://www.mturk.com".into()],
        }),
        Recruitment::Pool(PoolSettings {
            name: "the SONA system".into(),
            redirect: "https://pool.example.org/?id={label}&code={code}".into(),
            codes,
        }),
    ];
    let mut keys = std::collections::BTreeSet::new();
    for recruitment in platforms {
        let study = StudyConfig {
            assignment_seed: Some(1),
            recruitment,
            bonus: Some(
                toml::from_str("currency = \"USD\"\nbase = 5.0\nper_point = 0.1\nmax = 10.0").unwrap(),
            ),
            questionnaire: Some(toml::from_str(questionnaire::tests::EVERY_KIND).unwrap()),
            external_questionnaire: Some(
                "https://x.qualtrics.com/jfe/form/SV_1?session={session}&pid={participant}"
                    .to_owned()
                    .try_into()
                    .unwrap(),
            ),
            ..StudyConfig::default()
        };
        let table = toml::Table::try_from(&study).expect("the study serialises to TOML");
        walk("", &table, &mut keys);
    }
    // `ServerFile` is read only, so its keys are listed here; the
    // destructuring stops compiling when a field is added or renamed.
    let ServerFile {
        addr: _,
        db: _,
        static_dir: _,
        admin_token: _,
        secure_cookies: _,
        public_url: _,
        trusted_proxies: _,
        rate_limits: _,
        connections: _,
        researchers: _,
    } = ServerFile::default();
    let server_keys = [
        ("addr", "\"127.0.0.1:8080\""),
        ("db", "\"data/study.db\""),
        ("static_dir", "\"static\""),
        ("admin_token", "\"t\""),
        ("secure_cookies", "false"),
        ("public_url", "\"https://study.example.org/kitchen\""),
        ("trusted_proxies", "[\"127.0.0.1\"]"),
    ];
    let mut server: toml::Table = toml::from_str(
        &server_keys
            .iter()
            .map(|(key, value)| format!("{key} = {value}\n"))
            .collect::<String>(),
    )
    .unwrap();
    server.insert(
        "rate_limits".into(),
        toml::Value::try_from(RateLimits::default()).unwrap(),
    );
    server.insert(
        "connections".into(),
        toml::Value::try_from(ConnectionLimits::default()).unwrap(),
    );
    let researcher = ResearcherEntry {
        name: "ada".into(),
        role: Role::Viewer,
        token_sha256: "0".repeat(64),
    };
    server.insert(
        "researchers".into(),
        toml::Value::try_from(vec![researcher]).unwrap(),
    );
    let mut file = toml::Table::new();
    file.insert("server".into(), toml::Value::Table(server));
    Settings::from_toml(&toml::to_string(&file).unwrap())
        .expect("every listed server key is one the file accepts");
    walk("", &file, &mut keys);
    keys
}

#[test]
fn the_study_file_holds_researchers_by_hash_and_a_bad_one_stops_the_start() {
    let hash = token_sha256("t");
    let file =
        format!("[[server.researchers]]\nname = \"ada\"\nrole = \"admin\"\ntoken_sha256 = \"{hash}\"\n");
    let settings = Settings::from_toml(&file).unwrap();
    let ada = settings.server.researchers.holding("t").unwrap();
    assert_eq!((ada.name(), ada.role()), ("ada", Role::Admin));
    let twice = format!("{file}{file}");
    let message = Settings::from_toml(&twice).unwrap_err();
    assert!(
        message.contains("[[server.researchers]]") && message.contains("twice"),
        "{message}"
    );
    let plain = file.replace(&hash, "t");
    assert!(Settings::from_toml(&plain).unwrap_err().contains("SHA-256"));
    let no_role = file.replace("role = \"admin\"\n", "role = \"owner\"\n");
    assert!(Settings::from_toml(&no_role).is_err());
}

#[test]
fn the_study_file_reference_names_every_key_and_environment_variable() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/study-file.md");
    let doc = std::fs::read_to_string(path).unwrap();
    let keys = every_study_file_key();
    for (path, name) in [
        ("recruitment.platform", "platform"),
        ("recruitment.codes.completed", "completed"),
        ("recruitment.submit_to", "submit_to"),
        ("recruitment.redirect", "redirect"),
        ("server.rate_limits.consent.burst", "burst"),
    ] {
        assert!(
            keys.contains(&(path.into(), name.into(), false)),
            "the walk found {path}: {keys:?}"
        );
    }
    let mut missing: Vec<String> = keys
        .iter()
        .filter(|(path, name, table)| {
            let named = doc.contains(&format!("`{name}`"));
            let headed =
                *table && (doc.contains(&format!("`[{path}]`")) || doc.contains(&format!("`[[{path}]]`")));
            !named && !headed
        })
        .map(|(path, _, _)| path.clone())
        .collect();
    // Every environment variable that `apply_env` reads.
    let source = include_str!("load.rs");
    for piece in source.split('"').skip(1).step_by(2) {
        if piece.starts_with("SOPHIE_")
            && piece.len() > "SOPHIE_".len()
            && piece.chars().all(|c| c.is_ascii_uppercase() || c == '_')
            && !doc.contains(&format!("`{piece}`"))
        {
            missing.push(piece.to_owned());
        }
    }
    missing.dedup();
    assert!(
        missing.is_empty(),
        "docs/study-file.md does not name (as `key` in backticks) these keys of the study file: {missing:?}"
    );
}

fn load(file: &str, env: &[(&str, &str)], flags: Overrides) -> Result<Settings, ConfigError> {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("study.toml");
    std::fs::write(&study, file).unwrap();
    let flags = Overrides {
        study: Some(study),
        ..flags
    };
    let env = env.iter().map(|(k, v)| (k.to_string(), v.to_string()));
    Settings::load(flags, env)
}

#[test]
fn the_public_url_and_the_proxies_come_from_the_file_the_environment_or_the_flags() {
    let file = "[server]\npublic_url = \"https://a.example/x\"\ntrusted_proxies = [\"10.0.0.0/8\"]\n";
    let from_file = load(file, &[], Default::default()).unwrap().server;
    assert_eq!(from_file.path_prefix(), "/x");
    assert!(from_file.cookies_are_secure(), "https");
    assert!(from_file.trusted_proxies.contains("10.1.1.1".parse().unwrap()));

    let env = [
        ("SOPHIE_PUBLIC_URL", "http://b.example/y/"),
        ("SOPHIE_TRUSTED_PROXIES", "127.0.0.1,::1"),
    ];
    let from_env = load(file, &env, Default::default()).unwrap().server;
    assert_eq!(from_env.path_prefix(), "/y");
    assert!(!from_env.cookies_are_secure(), "http");
    assert!(from_env.trusted_proxies.contains("::1".parse().unwrap()));
    assert!(!from_env.trusted_proxies.contains("10.1.1.1".parse().unwrap()));

    let flags = Overrides {
        public_url: Some(PublicUrl::parse("http://c.example").unwrap()),
        trusted_proxies: Some(vec![ProxyRange::parse("192.0.2.0/24").unwrap()].into()),
        ..Default::default()
    };
    let from_flags = load(file, &env, flags).unwrap().server;
    assert_eq!(from_flags.path_prefix(), "");
    assert!(from_flags.trusted_proxies.contains("192.0.2.7".parse().unwrap()));
    assert!(!from_flags.trusted_proxies.contains("127.0.0.1".parse().unwrap()));

    let defaults = load("", &[], Default::default()).unwrap().server;
    assert_eq!(defaults.public_url, None);
    assert!(defaults.trusted_proxies.is_empty());
}

#[test]
fn a_bad_public_url_or_proxy_is_a_configuration_error_that_says_why() {
    let bad_file = load(
        "[server]\npublic_url = \"https://a.example/?q\"\n",
        &[],
        Default::default(),
    );
    let message = bad_file.unwrap_err().to_string();
    assert!(message.contains("query"), "{message}");
    let bad_env = load(
        "",
        &[("SOPHIE_TRUSTED_PROXIES", "127.0.0.1,proxy.lan")],
        Default::default(),
    );
    let message = bad_env.unwrap_err().to_string();
    assert!(
        message.contains("SOPHIE_TRUSTED_PROXIES") && message.contains("proxy.lan"),
        "{message}"
    );
    let bad_scheme = load(
        "",
        &[("SOPHIE_PUBLIC_URL", "ftp://a.example")],
        Default::default(),
    );
    assert!(bad_scheme.unwrap_err().to_string().contains("http or https"));
}
