//! The `mapview` command's tests: the binary of this package as a user runs it,
//! and the report.

mod auto_cli;
mod cli;
mod cone_cli;
mod gpu_cli;
mod hardening;
mod ktx2_bundle;
mod lod_cli;
mod maxmip_cli;
mod mesh_cli;
mod report_cli;

mod window_smoke;
