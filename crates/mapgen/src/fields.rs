//! How the library's messages name options: by field, not by a front end's
//! spelling (a command-line flag is wrong for a Python or Rust caller).
//!
//! Error messages name options by these field names in backticks ("raise
//! `max_bytes`", "`range` applies to float samples only"): the fields of
//! [`BuildOptions`](crate::BuildOptions), [`DecodeOptions`](crate::DecodeOptions)
//! and [`ReadLimits`](crate::ReadLimits), which are also the keyword arguments
//! of the Python package `safezone`. A front end that spells its options
//! otherwise (the `mapgen` CLI: `--max-bytes`) rewrites each backticked token
//! of this list in a message to its own name; a message never names an
//! option any other way.

/// Every option name a library message may use, in backticks. Two are not
/// struct fields of that exact name: `fill_nonfinite` is
/// [`DecodeOptions::fill`](crate::DecodeOptions::fill) (the name of the
/// Python keyword and the CLI flag) and `tile_size` is the tile size argument
/// of [`tiled`](crate::tiled)'s functions.
pub const OPTION_FIELDS: &[&str] = &[
    // BuildOptions
    "maps",
    "deltas",
    "format",
    "border",
    "depth",
    "normal_method",
    "normal_convention",
    "mips",
    "ktx2_zstd",
    // DecodeOptions (BuildOptions::decode)
    "channel",
    "range",
    "fill_nonfinite",
    "invert",
    "max_pixels",
    "max_bytes",
    // tiled builds
    "tile_size",
    // ReadLimits (and `max_bytes`)
    "full",
];

/// `msg` with every `` `field` `` of `flags` replaced by the front end's
/// spelling of it (`("max_bytes", "--max-bytes")`); any other backticked
/// text (a value, a file name, a method) is left as it is. Each command-line
/// tool keeps its own table and prints every error through this.
pub fn with_flags(msg: &str, flags: &[(&str, &str)]) -> String {
    flags.iter().fold(msg.to_string(), |out, (field, flag)| {
        out.replace(&format!("`{field}`"), flag)
    })
}
