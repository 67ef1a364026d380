//! The libraries' messages name options by their fields in backticks
//! (`max_bytes`, `lod`: what a Rust or Python caller sets; `mapgen::fields`);
//! the viewer's user set them as flags. [`with_flags`] rewrites a library
//! message into the viewer's terms, once, where an error is printed
//! (`main.rs`).

/// Each library field a viewer's error can name and the viewer's words for it.
pub const FLAGS: &[(&str, &str)] = &[
    // view::LoadOptions, mapgen::ReadLimits, view::mesh::gltf_io, materials.
    ("max_bytes", "--max-bytes"),
    // view::MarchParams::lod.
    ("lod", "--lod"),
    // The bundle's builder's options, named in view's "no mip levels" advice.
    ("mips", "`mapgen build --mips`"),
    ("format", "`mapgen build --format`"),
];

/// `msg` with every library field of [`FLAGS`] replaced by the viewer's flag.
pub fn with_flags(msg: &str) -> String {
    mapgen::with_flags(msg, FLAGS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_field_becomes_its_flag_and_other_backticks_stay() {
        for (field, flag) in FLAGS {
            let m = with_flags(&format!(
                "over the budget (raise `{field}`); method `zones`"
            ));
            assert_eq!(m, format!("over the budget (raise {flag}); method `zones`"));
        }
    }

    #[test]
    fn the_libraries_messages_read_as_flags() {
        let p = std::path::PathBuf::from("b");
        let lod = view::LoadError::NoMips(p).to_string();
        assert_eq!(
            with_flags(&lod),
            "bundle b: no mip levels for --lod (rebuild the bundle with `mapgen build --mips`, or with a KTX2 `mapgen build --format`)"
        );
    }

    #[test]
    fn every_field_is_the_libraries() {
        for (field, _) in FLAGS {
            assert!(
                mapgen::OPTION_FIELDS.contains(field) || *field == "lod",
                "`{field}` is not a library option field"
            );
        }
    }
}
