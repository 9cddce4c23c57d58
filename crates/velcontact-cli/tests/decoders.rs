//! Any bytes into the readers give a value or an error, never a panic:
//! the payload decoders (CDR and JSON, every role), the MCAP scan over
//! mutated copies of the bundled log (its chunks are zstd; lz4 and
//! uncompressed logs are mutated by the fuzz targets), URDF parsing and
//! mesh loading. The fuzz targets in `fuzz/` search the same entry points
//! far longer (`scripts/fuzz.sh`).

use proptest::prelude::*;
use velcontact_cli::commands::log::{self, Role, Topics};

const ROLES: [Role; 5] = [
    Role::Joint,
    Role::Contact,
    Role::Odom,
    Role::Pose,
    Role::Twist,
];

fn example(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/arm")
        .join(name)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn payloads_decode_or_fail(data in proptest::collection::vec(any::<u8>(), 0..400)) {
        for role in ROLES {
            for enc in ["cdr", "json", "x"] {
                let _ = log::decode_payload(role, enc, &data);
            }
        }
    }

    #[test]
    fn cdr_with_a_valid_header_decodes_or_fails(tail in proptest::collection::vec(any::<u8>(), 0..300)) {
        let mut data = vec![0u8, 1, 0, 0];
        data.extend_from_slice(&tail);
        for role in ROLES {
            let _ = log::decode_payload(role, "cdr", &data);
        }
    }

    #[test]
    fn json_like_text_decodes_or_fails(s in "\\{\"(header|name|position|velocity|data|pose|twist)\": ?(\\[|\\{|[0-9.e-]+|true|null)[^}]{0,40}\\}?") {
        for role in ROLES {
            let _ = log::decode_payload(role, "json", s.as_bytes());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn a_mutated_log_scans_or_fails(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..20),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let mut bytes = std::fs::read(example("arm.mcap")).unwrap();
        for (i, b) in &edits {
            let k = i.index(bytes.len());
            bytes[k] = *b;
        }
        if truncate {
            bytes.truncate(cut.index(bytes.len()));
        }
        let topics = Topics { joint: "/joint_states", contact: Some("/contact"), ..Default::default() };
        let _ = log::scan_bytes(&bytes, "mutated", &topics, |_, _| Ok(()));
    }

    #[test]
    fn a_mutated_urdf_parses_or_fails(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<char>()), 1..8),
    ) {
        let text = std::fs::read_to_string(example("arm.urdf")).unwrap();
        let mut chars: Vec<char> = text.chars().collect();
        for (i, c) in &edits {
            let k = i.index(chars.len());
            chars[k] = *c;
        }
        let s: String = chars.into_iter().collect();
        let opts = velcontact_core::model::LoadOptions::default();
        if let Ok(m) = velcontact_core::model::Model::from_urdf_str(&s, &opts) {
            // A model that loads also samples, or says why not.
            for l in m.links() {
                if let Ok(id) = m.link_id(&l.name) {
                    let _ = velcontact_core::geometry::Surface::from_link(
                        &m,
                        id,
                        &velcontact_core::geometry::SamplingOptions { count: Some(200), ..Default::default() },
                    );
                }
            }
        }
    }

    #[test]
    fn mesh_bytes_load_or_fail(
        data in proptest::collection::vec(any::<u8>(), 0..600),
        ext in prop::sample::select(vec!["stl", "obj", "dae"]),
    ) {
        let dir = std::env::temp_dir().join(format!("velcontact-mesh-prop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("m.{ext}"));
        std::fs::write(&path, &data).unwrap();
        if let Ok(mesh) = velcontact_core::geometry::load_mesh(&path, &nalgebra::Vector3::new(1.0, 1.0, 1.0)) {
            let _ = velcontact_core::geometry::Surface::from_mesh(
                &mesh,
                &velcontact_core::geometry::SamplingOptions { count: Some(100), ..Default::default() },
            );
        }
    }
}
