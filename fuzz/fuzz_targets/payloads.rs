//! Every payload decoder (CDR and JSON, each topic role): the first byte
//! picks the role and the encoding, the rest is the payload.
#![no_main]

use libfuzzer_sys::fuzz_target;
use velcontact_cli::commands::log::{self, Role};

fuzz_target!(|data: &[u8]| {
    let Some((&pick, payload)) = data.split_first() else {
        return;
    };
    let role = [Role::Joint, Role::Contact, Role::Odom, Role::Pose, Role::Twist][pick as usize % 5];
    let encoding = if pick & 0x80 != 0 { "json" } else { "cdr" };
    let _ = log::decode_payload(role, encoding, payload);
});
