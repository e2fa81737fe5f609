//! Who sent a request: the client's address as the rate limits, the admin
//! gate and the loopback-only routes see it.
//!
//! Without a trusted proxy it is the peer's address (`ConnectInfo`). The
//! `ClientAddr` extension is what every caller reads; the layer that
//! inserts it ([`client_addr`]) is the one place that decides.
//!
//! A peer among the `trusted_proxies` is believed about whom it forwards:
//! the client is the right-most address of `Forwarded`'s `for=` (RFC 7239),
//! or else of `X-Forwarded-For`, that is not itself a trusted proxy. Every
//! hop appends on the right, so the addresses left of the first untrusted
//! one are the client's own claims, which anyone can forge. A header that
//! does not parse, or a hop that names its client `unknown` or by an
//! obfuscated name (`_hidden`), leaves the last proxy that was known.

use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use axum::extract::{ConnectInfo, Request, State};
use axum::http::HeaderMap;
use axum::middleware::Next;
use axum::response::Response;

use crate::config::TrustedProxies;

/// The client's address of a request (see the module's doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClientAddr(pub IpAddr);

impl ClientAddr {
    /// The request's client address, `None` for a request that came from
    /// no connection (a router called directly in a test).
    pub fn of(request: &Request) -> Option<IpAddr> {
        if let Some(ClientAddr(ip)) = request.extensions().get::<ClientAddr>() {
            return Some(*ip);
        }
        request
            .extensions()
            .get::<ConnectInfo<SocketAddr>>()
            .map(|ConnectInfo(peer)| peer.ip())
    }
}

/// The middleware: inserts [`ClientAddr`] for every request that came over
/// a connection, before the limits read it (see the module's doc).
pub async fn client_addr(
    State(proxies): State<Arc<TrustedProxies>>,
    mut request: Request,
    next: Next,
) -> Response {
    let peer = request
        .extensions()
        .get::<ConnectInfo<SocketAddr>>()
        .map(|ConnectInfo(peer)| peer.ip());
    if let Some(peer) = peer {
        let client = forwarded_client(&proxies, peer, request.headers());
        request.extensions_mut().insert(ClientAddr(client));
    }
    next.run(request).await
}

/// The client of a request from `peer` with these headers.
fn forwarded_client(proxies: &TrustedProxies, peer: IpAddr, headers: &HeaderMap) -> IpAddr {
    if !proxies.contains(peer) {
        return peer;
    }
    let hops = if headers.contains_key(FORWARDED) {
        forwarded_for(headers)
    } else {
        x_forwarded_for(headers)
    };
    let Some(hops) = hops else {
        return peer;
    };
    let mut client = peer;
    for hop in hops.iter().rev() {
        match hop {
            Hop::Addr(ip) => client = *ip,
            Hop::Unnamed => break,
        }
        if !proxies.contains(client) {
            break;
        }
    }
    client
}

const FORWARDED: &str = "forwarded";
const X_FORWARDED_FOR: &str = "x-forwarded-for";

/// One hop a proxy reports: an address, or a client it does not name
/// (`unknown`, an obfuscated `_name`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hop {
    Addr(IpAddr),
    Unnamed,
}

/// The `for=` of every element of every `Forwarded` header, left to right;
/// `None` if one is malformed (no `for=`, a bad pair, an unclosed quote).
fn forwarded_for(headers: &HeaderMap) -> Option<Vec<Hop>> {
    let mut hops = Vec::new();
    for value in headers.get_all(FORWARDED) {
        for element in split_outside_quotes(value.to_str().ok()?, ',')? {
            let mut node = None;
            for pair in split_outside_quotes(element, ';')? {
                let (name, value) = pair.trim().split_once('=')?;
                if name.trim().eq_ignore_ascii_case("for") {
                    node = Some(unquote(value.trim())?);
                }
            }
            hops.push(node_hop(node?)?);
        }
    }
    (!hops.is_empty()).then_some(hops)
}

/// Every address of every `X-Forwarded-For` header, left to right; `None`
/// if one is not an address.
fn x_forwarded_for(headers: &HeaderMap) -> Option<Vec<Hop>> {
    let mut hops = Vec::new();
    for value in headers.get_all(X_FORWARDED_FOR) {
        for item in value.to_str().ok()?.split(',') {
            let item = item.trim();
            if item.eq_ignore_ascii_case("unknown") {
                hops.push(Hop::Unnamed);
            } else {
                hops.push(Hop::Addr(node_addr(item)?));
            }
        }
    }
    (!hops.is_empty()).then_some(hops)
}

/// A node of RFC 7239 §6: `unknown`, `_obfuscated`, an IPv4 address with
/// an optional port, or `[IPv6]` with an optional port.
fn node_hop(node: &str) -> Option<Hop> {
    if node.eq_ignore_ascii_case("unknown") || node.starts_with('_') {
        return Some(Hop::Unnamed);
    }
    node_addr(node).map(Hop::Addr)
}

/// `192.0.2.1`, `192.0.2.1:443`, `[2001:db8::1]`, `[2001:db8::1]:443`, or
/// a bare IPv6 address (as `X-Forwarded-For` writes it).
fn node_addr(node: &str) -> Option<IpAddr> {
    if let Some(rest) = node.strip_prefix('[') {
        let (ip, after) = rest.split_once(']')?;
        if !(after.is_empty() || after.starts_with(':')) {
            return None;
        }
        return ip.parse::<std::net::Ipv6Addr>().ok().map(IpAddr::V6);
    }
    if let Ok(ip) = node.parse::<IpAddr>() {
        return Some(ip);
    }
    node.parse::<SocketAddr>().ok().map(|addr| addr.ip())
}

/// A value without its double quotes (`"[2001:db8::1]:80"`); `None` for an
/// unclosed quote. Quoted pairs (`\"`) do not occur in an address.
fn unquote(value: &str) -> Option<&str> {
    match value.strip_prefix('"') {
        Some(rest) => rest.strip_suffix('"'),
        None => Some(value),
    }
}

/// `text` split at `separator` where it is not inside double quotes;
/// `None` if a quote is left open.
fn split_outside_quotes(text: &str, separator: char) -> Option<Vec<&str>> {
    let mut parts = Vec::new();
    let mut quoted = false;
    let mut start = 0;
    for (i, c) in text.char_indices() {
        match c {
            '"' => quoted = !quoted,
            c if c == separator && !quoted => {
                parts.push(&text[start..i]);
                start = i + c.len_utf8();
            }
            _ => {}
        }
    }
    if quoted {
        return None;
    }
    parts.push(&text[start..]);
    Some(parts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn proxies(list: &str) -> TrustedProxies {
        TrustedProxies::parse_list(list).unwrap()
    }

    fn client(list: &str, peer: &str, pairs: &[(&str, &str)]) -> String {
        let headers: HeaderMap = pairs
            .iter()
            .map(|(k, v)| (k.parse().unwrap(), v.parse().unwrap()))
            .collect();
        forwarded_client(&proxies(list), peer.parse().unwrap(), &headers).to_string()
    }

    #[test]
    fn an_untrusted_peer_is_the_client_whatever_its_headers_say() {
        let forged = [("x-forwarded-for", "192.0.2.9"), ("forwarded", "for=192.0.2.9")];
        assert_eq!(client("", "203.0.113.5", &forged), "203.0.113.5");
        assert_eq!(client("127.0.0.1", "203.0.113.5", &forged), "203.0.113.5");
    }

    #[test]
    fn a_trusted_peer_names_the_client_in_x_forwarded_for() {
        let lo = "127.0.0.1";
        assert_eq!(client(lo, lo, &[("x-forwarded-for", "192.0.2.9")]), "192.0.2.9");
        assert_eq!(
            client(lo, lo, &[("x-forwarded-for", "2001:db8::7")]),
            "2001:db8::7"
        );
        assert_eq!(client(lo, lo, &[]), lo, "no header: the proxy itself");
        assert_eq!(
            client(lo, "::ffff:127.0.0.1", &[("x-forwarded-for", "192.0.2.9")]),
            "192.0.2.9"
        );
    }

    #[test]
    fn the_client_is_the_right_most_hop_that_is_not_a_trusted_proxy() {
        let list = "127.0.0.1, 10.0.0.0/8";
        // The left-most entry is the client's own claim: forged.
        let hops = [("x-forwarded-for", "198.51.100.1, 192.0.2.9, 10.1.2.3")];
        assert_eq!(client(list, "127.0.0.1", &hops), "192.0.2.9");
        let split = [
            ("x-forwarded-for", "198.51.100.1"),
            ("x-forwarded-for", "192.0.2.9, 10.1.2.3"),
        ];
        assert_eq!(
            client(list, "127.0.0.1", &split),
            "192.0.2.9",
            "several header lines"
        );
        let all_proxies = [("x-forwarded-for", "10.9.9.9, 10.1.2.3")];
        assert_eq!(client(list, "127.0.0.1", &all_proxies), "10.9.9.9");
    }

    #[test]
    fn forwarded_names_ipv4_and_ipv6_clients_with_or_without_ports() {
        let lo = "127.0.0.1";
        let one = |value: &str| client(lo, lo, &[("forwarded", value)]);
        assert_eq!(one("for=192.0.2.43"), "192.0.2.43");
        assert_eq!(one("for=\"192.0.2.43:4711\""), "192.0.2.43");
        assert_eq!(one("For=\"[2001:db8:cafe::17]\""), "2001:db8:cafe::17");
        assert_eq!(
            one("for=\"[2001:db8:cafe::17]:4711\";proto=https;by=127.0.0.1"),
            "2001:db8:cafe::17"
        );
        assert_eq!(
            one("proto=http; for=192.0.2.43; host=study.example"),
            "192.0.2.43"
        );
        assert_eq!(
            one("for=198.51.100.1, for=192.0.2.60;proto=http, for=127.0.0.1"),
            "192.0.2.60"
        );
    }

    #[test]
    fn forwarded_wins_over_x_forwarded_for() {
        let both = [
            ("forwarded", "for=192.0.2.43"),
            ("x-forwarded-for", "198.51.100.1"),
        ];
        assert_eq!(client("127.0.0.1", "127.0.0.1", &both), "192.0.2.43");
    }

    #[test]
    fn an_unnamed_client_leaves_the_last_known_proxy() {
        let lo = "127.0.0.1";
        assert_eq!(client(lo, lo, &[("forwarded", "for=unknown")]), lo);
        assert_eq!(client(lo, lo, &[("forwarded", "for=_hidden, for=_SEVKISEK")]), lo);
        assert_eq!(client(lo, lo, &[("x-forwarded-for", "192.0.2.9, unknown")]), lo);
        let list = "127.0.0.1, 10.0.0.0/8";
        assert_eq!(
            client(
                list,
                lo,
                &[("forwarded", "for=192.0.2.9, for=_hidden, for=10.1.2.3")]
            ),
            "10.1.2.3",
            "the proxy that could not name its client"
        );
    }

    #[test]
    fn a_malformed_header_leaves_the_peer() {
        let lo = "127.0.0.1";
        for value in [
            "for=\"192.0.2.43",
            "for=[2001:db8::1",
            "for=[2001:db8::1]x",
            "proto=https",
            "for",
            "for=not-an-address",
            "for=192.0.2.43,",
        ] {
            assert_eq!(client(lo, lo, &[("forwarded", value)]), lo, "Forwarded: {value}");
        }
        for value in ["192.0.2.9, ", "192.0.2.9 10.0.0.1", "host.example", "300.1.1.1"] {
            assert_eq!(
                client(lo, lo, &[("x-forwarded-for", value)]),
                lo,
                "X-Forwarded-For: {value}"
            );
        }
    }
}
