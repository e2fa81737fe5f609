//! Who sent a request: the client's address as the rate limits, the admin
//! gate and the loopback-only routes see it.
//!
//! Without a trusted proxy it is the peer's address (`ConnectInfo`). The
//! `ClientAddr` extension is what every caller reads; the layer that
//! inserts it is the one place that decides.

use std::net::{IpAddr, SocketAddr};

use axum::extract::{ConnectInfo, Request};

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
