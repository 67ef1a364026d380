//! The libraries' messages name options by their fields in backticks
//! (`max_bytes`, `lod`: what a Rust or Python caller sets); the viewer's
//! user set them as flags. [`with_flags`] rewrites a library message into the
//! viewer's terms, once, where an error is printed (`main.rs`).

/// Each library text and the viewer's words for it, tried in order.
pub const FLAGS: &[(&str, &str)] = &[
    // view::LoadOptions, mapgen::ReadLimits, view::mesh::gltf_io, materials.
    ("`max_bytes`", "--max-bytes"),
    // view::MarchParams::lod.
    ("`lod`", "--lod"),
    // The bundle's builder, named in view's "no mip levels" advice.
    ("mapgen's `mips` option", "`mapgen build --mips`"),
];

/// `msg` with every library field of [`FLAGS`] replaced by the viewer's flag.
pub fn with_flags(msg: &str) -> String {
    FLAGS
        .iter()
        .fold(msg.to_string(), |m, (field, flag)| m.replace(field, flag))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_field_becomes_its_flag_and_other_backticks_stay() {
        for (field, flag) in FLAGS {
            let m = with_flags(&format!("over the budget (raise {field}); method `zones`"));
            assert_eq!(m, format!("over the budget (raise {flag}); method `zones`"));
        }
    }

    #[test]
    fn the_libraries_messages_read_as_flags() {
        let p = std::path::PathBuf::from("b");
        let lod = view::LoadError::NoMips(p).to_string();
        assert_eq!(
            with_flags(&lod),
            "bundle b: no mip levels for --lod (rebuild it with mip levels: `mapgen build --mips`, or a KTX2 format)"
        );
    }
}
