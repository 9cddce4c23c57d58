//! Reading logs and writing outputs.
//!
//! * [`log`]: a log as users have it (MCAP file, rosbag2 folder, `.db3`),
//!   told by its first bytes;
//! * [`mcap_scan`]: the MCAP scan (chunks decompressed and decoded in
//!   parallel, cut or corrupt files salvaged up to the damage);
//! * [`db3`]: rosbag2's sqlite3 storage;
//! * [`ros`]: the ROS 2 messages it reads, decoded from CDR and JSON;
//! * [`csv`] and [`mcap_out`]: the CSV rows and the MCAP output (a
//!   [`crate::pipeline::Sink`]);
//! * [`mcap_estimate`]: the run-time estimator's MCAP (contacts, forces as
//!   arrows);
//! * [`table`] and [`parquet`]: the rows as typed columns, and the Parquet
//!   output written from them a row group at a time;
//! * [`fixed`]: the CSV's number formatting;
//! * [`outfile`]: output files written through temporary files.

pub mod csv;
pub mod db3;
pub mod fixed;
pub mod log;
pub mod mcap_estimate;
pub mod mcap_out;
pub mod mcap_scan;
pub mod outfile;
pub mod parquet;
pub mod ros;
pub mod table;
