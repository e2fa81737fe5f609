//! The participant's game (filled by the client issue).
