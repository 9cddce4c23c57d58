//! Mesh loading (STL, OBJ, COLLADA by the first byte), then sampling.
#![no_main]

use libfuzzer_sys::fuzz_target;
use velcontact_core::geometry::{SamplingOptions, Surface, load_mesh};

fuzz_target!(
    // `load_mesh` catches the mesh reader's own panics and returns an
    // error; libFuzzer's hook would abort on those before they are caught.
    // Any panic that escapes still fails the run (libfuzzer-sys aborts on
    // an unwinding input).
    init: std::panic::set_hook(Box::new(|_| {})),
    |data: &[u8]| {
    let Some((&pick, body)) = data.split_first() else {
        return;
    };
    let ext = ["stl", "obj", "dae"][pick as usize % 3];
    let dir = std::env::temp_dir().join(format!("velcontact-fuzz-mesh-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let path = dir.join(format!("m.{ext}"));
    if std::fs::write(&path, body).is_err() {
        return;
    }
    if let Ok(mesh) = load_mesh(&path, &nalgebra::Vector3::new(1.0, 1.0, 1.0)) {
        let opts = SamplingOptions {
            count: Some(100),
            ..Default::default()
        };
        let _ = Surface::from_mesh(&mesh, &opts);
    }
    }
);
