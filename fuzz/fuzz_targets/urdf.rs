//! URDF parsing, then sampling every link of a model that loads.
#![no_main]

use libfuzzer_sys::fuzz_target;
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::model::{LoadOptions, Model};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(m) = Model::from_urdf_str(text, &LoadOptions::default()) else {
        return;
    };
    for l in m.links() {
        if let Ok(id) = m.link_id(&l.name) {
            let opts = SamplingOptions {
                count: Some(200),
                ..Default::default()
            };
            let _ = Surface::from_link(&m, id, &opts);
        }
    }
});
