//! bevy_safezone's tests: the bundle loader in a headless app, and the
//! material shader composed by naga_oil 0.22 (no GPU).

mod compose;
mod loader;
mod render;
