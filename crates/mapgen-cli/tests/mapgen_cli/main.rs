//! The `mapgen` command's tests: the binary of this package as a user runs it.

mod cli;
mod hardening;
mod ktx2_cli;
mod stiff_inputs;
mod tiled_cli;
