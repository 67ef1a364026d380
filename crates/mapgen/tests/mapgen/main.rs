//! The `mapgen` library's integration tests, one binary (modules by concept).

mod bundle_io;
mod conservative;
mod inputs;
mod roundtrip;
