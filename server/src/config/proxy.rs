//! The server behind a reverse proxy: the address participants reach it at
//! ([`PublicUrl`], perhaps under a path prefix) and the peers whose
//! forwarding headers name the client ([`TrustedProxies`]).

use std::net::IpAddr;

use ipnet::IpNet;

/// Where participants reach the study: `http` or `https`, a host, an
/// optional port and an optional path prefix (`https://study.example.org/kitchen`),
/// with neither query, fragment nor user name. Built only by [`PublicUrl::parse`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PublicUrl {
    /// Scheme, host and port, no trailing slash: `https://study.example.org`.
    origin: String,
    /// Empty, or `/` and segments without a trailing slash: `/kitchen`.
    prefix: String,
    https: bool,
}

/// Why a text is not a [`PublicUrl`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PublicUrlError {
    #[error("`{0}` is not a URL (e.g. https://study.example.org/kitchen): {1}")]
    NotAUrl(String, url::ParseError),
    #[error("`{0}`: the scheme must be http or https")]
    Scheme(String),
    #[error("`{0}`: a public URL names a host")]
    NoHost(String),
    #[error("`{0}`: a public URL has no user name or password")]
    Credentials(String),
    #[error("`{0}`: a public URL has no query (`?…`) or fragment (`#…`)")]
    QueryOrFragment(String),
    #[error("`{0}`: the path prefix has an empty segment (`//`)")]
    EmptySegment(String),
    #[error("`{0}`: the path prefix may hold only letters, digits, `-`, `.`, `_`, `~`, `%` and `/`")]
    PrefixCharacters(String),
}

impl PublicUrl {
    pub fn parse(text: &str) -> Result<PublicUrl, PublicUrlError> {
        let text = text.trim();
        let url = url::Url::parse(text).map_err(|e| PublicUrlError::NotAUrl(text.to_owned(), e))?;
        let https = match url.scheme() {
            "https" => true,
            "http" => false,
            _ => return Err(PublicUrlError::Scheme(text.to_owned())),
        };
        let Some(host) = url.host_str() else {
            return Err(PublicUrlError::NoHost(text.to_owned()));
        };
        if !url.username().is_empty() || url.password().is_some() {
            return Err(PublicUrlError::Credentials(text.to_owned()));
        }
        // `url` drops an empty `?` or `#`; the text still says one was meant.
        if url.query().is_some() || url.fragment().is_some() || text.contains(['?', '#']) {
            return Err(PublicUrlError::QueryOrFragment(text.to_owned()));
        }
        let prefix = url.path().trim_end_matches('/');
        if prefix.contains("//") {
            return Err(PublicUrlError::EmptySegment(text.to_owned()));
        }
        // So that it goes into the pages' links as it is (`http::templates`).
        if !prefix
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-._~%/".contains(c))
        {
            return Err(PublicUrlError::PrefixCharacters(text.to_owned()));
        }
        let origin = match url.port() {
            Some(port) => format!("{}://{host}:{port}", url.scheme()),
            None => format!("{}://{host}", url.scheme()),
        };
        Ok(PublicUrl {
            origin,
            prefix: prefix.to_owned(),
            https,
        })
    }

    /// The path prefix every page, redirect and cookie carries: `""` or `/kitchen`.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// Whether participants come over HTTPS (then every cookie is `Secure`).
    pub fn is_https(&self) -> bool {
        self.https
    }

    /// The public address of a path of the server: `/admin` → `https://study.example.org/kitchen/admin`.
    pub fn join(&self, path: &str) -> String {
        format!("{}{}{path}", self.origin, self.prefix)
    }
}

impl std::fmt::Display for PublicUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}{}", self.origin, self.prefix)
    }
}

impl std::str::FromStr for PublicUrl {
    type Err = PublicUrlError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        PublicUrl::parse(text)
    }
}

impl TryFrom<String> for PublicUrl {
    type Error = PublicUrlError;

    fn try_from(text: String) -> Result<Self, Self::Error> {
        PublicUrl::parse(&text)
    }
}

impl<'de> serde::Deserialize<'de> for PublicUrl {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        PublicUrl::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// One trusted proxy: an address (`127.0.0.1`, `::1`) or a CIDR range
/// (`10.0.0.0/8`, `fd00::/8`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProxyRange(IpNet);

/// Why a text is not a [`ProxyRange`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not an IP address or a CIDR range (e.g. 127.0.0.1, 10.0.0.0/8, ::1)")]
pub struct ProxyRangeError(String);

impl ProxyRange {
    pub fn parse(text: &str) -> Result<ProxyRange, ProxyRangeError> {
        let text = text.trim();
        if let Ok(net) = text.parse::<IpNet>() {
            return Ok(ProxyRange(net.trunc()));
        }
        text.parse::<IpAddr>()
            .map(|ip| ProxyRange(IpNet::from(ip)))
            .map_err(|_| ProxyRangeError(text.to_owned()))
    }

    fn contains(&self, ip: IpAddr) -> bool {
        self.0.contains(&ip)
    }
}

impl std::str::FromStr for ProxyRange {
    type Err = ProxyRangeError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        ProxyRange::parse(text)
    }
}

impl<'de> serde::Deserialize<'de> for ProxyRange {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        ProxyRange::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// The peers whose `Forwarded` or `X-Forwarded-For` header is believed.
/// Empty (the default): no one's, the client is always the peer.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(transparent)]
pub struct TrustedProxies(Vec<ProxyRange>);

impl TrustedProxies {
    /// A comma-separated list (`SOPHIE_TRUSTED_PROXIES`); blanks are skipped.
    pub fn parse_list(text: &str) -> Result<TrustedProxies, ProxyRangeError> {
        text.split(',')
            .filter(|item| !item.trim().is_empty())
            .map(ProxyRange::parse)
            .collect::<Result<_, _>>()
            .map(TrustedProxies)
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Whether `ip` is one of the proxies; an IPv4 address seen as IPv6
    /// (`::ffff:127.0.0.1`, a dual-stack listener) is compared as IPv4.
    pub fn contains(&self, ip: IpAddr) -> bool {
        let ip = ip.to_canonical();
        self.0.iter().any(|range| range.contains(ip))
    }
}

impl From<Vec<ProxyRange>> for TrustedProxies {
    fn from(ranges: Vec<ProxyRange>) -> Self {
        TrustedProxies(ranges)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_public_url_has_an_origin_and_a_prefix_without_trailing_slash() {
        let url = PublicUrl::parse("https://study.example.org/kitchen/").unwrap();
        assert_eq!(url.prefix(), "/kitchen");
        assert!(url.is_https());
        assert_eq!(url.join("/admin"), "https://study.example.org/kitchen/admin");
        assert_eq!(url.to_string(), "https://study.example.org/kitchen");
        let plain = PublicUrl::parse("http://127.0.0.1:8080").unwrap();
        assert_eq!(plain.prefix(), "");
        assert!(!plain.is_https());
        assert_eq!(plain.join("/play"), "http://127.0.0.1:8080/play");
        let deeper = PublicUrl::parse("http://[::1]:9000/a/b").unwrap();
        assert_eq!(deeper.join("/"), "http://[::1]:9000/a/b/");
    }

    #[test]
    fn a_public_url_with_another_scheme_a_query_or_a_fragment_is_refused() {
        for (text, why) in [
            ("study.example.org/kitchen", "no scheme"),
            ("ftp://study.example.org", "scheme"),
            ("https://study.example.org/kitchen?x=1", "query"),
            ("https://study.example.org/kitchen?", "empty query"),
            ("https://study.example.org/#top", "fragment"),
            ("https://me:pw@study.example.org/", "credentials"),
            ("https://study.example.org//kitchen", "empty segment"),
            (
                "https://study.example.org/a&b",
                "a character links would have to escape",
            ),
            ("https://study.example.org/it's", "a quote"),
            ("file:///srv/kitchen", "no host"),
        ] {
            assert!(PublicUrl::parse(text).is_err(), "{why}: {text}");
        }
    }

    #[test]
    fn a_trusted_proxy_is_an_address_or_a_range() {
        let proxies = TrustedProxies::parse_list("127.0.0.1, 10.0.0.0/8,fd00::/8,").unwrap();
        assert!(proxies.contains("127.0.0.1".parse().unwrap()));
        assert!(
            proxies.contains("::ffff:127.0.0.1".parse().unwrap()),
            "IPv4 seen as IPv6"
        );
        assert!(proxies.contains("10.200.3.4".parse().unwrap()));
        assert!(proxies.contains("fd12::1".parse().unwrap()));
        assert!(!proxies.contains("127.0.0.2".parse().unwrap()));
        assert!(!proxies.contains("2001:db8::1".parse().unwrap()));
        assert!(TrustedProxies::parse_list("localhost").is_err());
        assert!(TrustedProxies::parse_list("10.0.0.0/33").is_err());
        assert!(TrustedProxies::parse_list("").unwrap().is_empty());
    }
}
