//! The participant's game: Sophie's Kitchen in the browser, taught by mouse,
//! logged losslessly.
//!
//! The game logic is plain Rust that runs natively in tests: [`game::Game`]
//! drives `shared`'s learner on a fixed timestep, [`outbox::Outbox`] gets
//! every event to the server, [`scene`] lays out and paints the kitchen as a
//! display list, [`teach`] turns pointer gestures into messages, and
//! [`viewer`] replays a session in the same scene for the researcher. The
//! clock, the storage and the network are the traits of [`ports`]. Only the
//! `browser` module (compiled for wasm32) calls web-sys.
//!
//! ```
//! use sophie_client::game::{Game, Input, GameStage};
//! use sophie_client::ports::{ManualClock, MemoryStorage, RecordingNetwork, Reply, Request, RequestKind, Response};
//! use sophie_client::session::{GameConfig, PageData};
//!
//! let page = PageData {
//!     session_id: "s1".into(),
//!     condition: shared::Condition::Baseline,
//!     variant: shared::Variant::Online,
//!     config: GameConfig::default(),
//!     // `data-strings`: the game's words, here none (each shows as its id).
//!     strings: sophie_client::strings::Strings::default(),
//! };
//! let clock = ManualClock::new();
//! let net = RecordingNetwork::new();
//! let mut game = Game::new(page, clock.clone(), MemoryStorage::new(), net.clone());
//! assert_eq!(net.take(), vec![Request::GetSession]);
//! // The server's view of a session that has not begun.
//! let view = shared::api::SessionView {
//!     session_id: "s1".into(),
//!     condition: "baseline".into(),
//!     variant: "online".into(),
//!     stage: shared::api::SessionStage::Consented,
//!     next_seq: 0,
//!     events: vec![],
//!     config: shared::SessionConfig::default(),
//! };
//! let body = serde_json::to_string(&view).unwrap();
//! game.push(Input::Response(Response {
//!     to: RequestKind::GetSession,
//!     result: Ok(Reply { status: 200, body, retry_after_s: None }),
//! }));
//! game.frame();
//! assert_eq!(game.stage(), GameStage::Practice);
//! ```

pub mod game;
pub mod outbox;
pub mod ports;
pub mod scene;
pub mod session;
pub mod strings;
pub mod teach;
pub mod viewer;

#[cfg(target_arch = "wasm32")]
mod browser;
#[cfg(test)]
mod ftl;
