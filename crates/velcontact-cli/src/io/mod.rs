//! Reading logs and writing outputs.
//!
//! * [`mcap_scan`]: the MCAP scan (chunks decompressed and decoded in
//!   parallel, cut or corrupt files salvaged up to the damage);
//! * [`ros`]: the ROS 2 messages it reads, decoded from CDR and JSON;
//! * [`csv`] and [`mcap_out`]: the outputs, each a [`crate::pipeline::Sink`];
//! * [`fixed`]: the CSV's number formatting;
//! * [`outfile`]: output files written through temporary files.

pub mod csv;
pub mod fixed;
pub mod mcap_out;
pub mod mcap_scan;
pub mod outfile;
pub mod ros;
