//! Scene example.
fn main() {}
