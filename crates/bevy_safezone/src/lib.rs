//! Bevy 0.19 integration of safezone.
pub use bevy;
