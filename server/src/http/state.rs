//! What every handler can reach: the services, the admin token that
//! signs the researcher in, and the metrics of `/metrics` (matters of HTTP only).

use std::ops::Deref;
use std::sync::Arc;

use secrecy::SecretString;

use crate::config::{PublicUrl, Researchers};
use crate::http::metrics::Metrics;
use crate::service::Services;

#[derive(Clone)]
pub struct AppState {
    pub services: Services,
    pub admin_token: Arc<SecretString>,
    /// The named researchers of `[[server.researchers]]`, beside the admin token.
    pub researchers: Arc<Researchers>,
    pub metrics: Arc<Metrics>,
    /// The server's address as participants reach it (`public_url`), for
    /// the links the admin pages hand out; `None`: the request's `Host`.
    pub public_url: Option<PublicUrl>,
    /// The study's logo, read at start.
    pub logo: Option<crate::http::static_files::StudyLogo>,
}

// Handlers reach the services' parts (`state.store`, `state.study`) as
// their own; the use cases take `&Services`.
impl Deref for AppState {
    type Target = Services;

    fn deref(&self) -> &Services {
        &self.services
    }
}
