//! bevy_safezone's tests: the bundle loader in a headless app, the material
//! shader composed by naga_oil 0.22 (no GPU), and a headless render on the
//! machine's Vulkan driver (ignored without one).

mod compose;
mod loader;
mod render;
mod tmp;
