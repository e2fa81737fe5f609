//! What every handler can reach: the services, and the admin token that
//! signs the researcher in (a matter of HTTP only).

use std::ops::Deref;
use std::sync::Arc;

use secrecy::SecretString;

use crate::service::Services;

#[derive(Clone)]
pub struct AppState {
    pub services: Services,
    pub admin_token: Arc<SecretString>,
}

// Handlers reach the services' parts (`state.store`, `state.study`) as
// their own; the use cases take `&Services`.
impl Deref for AppState {
    type Target = Services;

    fn deref(&self) -> &Services {
        &self.services
    }
}
