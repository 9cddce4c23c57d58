//! The Parquet output (`--parquet`): the CSV's columns ([`super::table`])
//! with their types, zstd-compressed, written a row group at a time as the
//! rows come, so the memory it holds is one row group, whatever the log's
//! length.
//!
//! Types: `t` DOUBLE (s, never null), `t_ns` INT64 (the header stamp, ns), `link` and
//! `flag` UTF-8 strings, `in_contact` BOOLEAN, `n_candidates` INT64, the
//! other numbers DOUBLE. A number the CSV writes as `nan` (no estimate, no
//! alternative) is null here: Parquet readers (pandas, polars, DuckDB)
//! treat null as missing, where NaN would poison their aggregates. Strings
//! are never null (`""` where the CSV field is empty).

use std::io::Write;
use std::sync::Arc;

use anyhow::{Context, Result};
use parquet::basic::{Compression, ZstdLevel};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::parser::parse_message_type;

use super::table::{Kind, Layout, Table, Values};

/// Rows per row group: 65,536 rows of the estimator's 22 columns hold
/// about 10 MB before compression, small enough to stream, large enough
/// for readers to skip by statistics.
pub const ROW_GROUP_ROWS: usize = 1 << 16;

/// zstd level 3 (zstd's own default): a log's columns compress 5-10x, at
/// the speed of the rest of the run.
const ZSTD_LEVEL: i32 = 3;

/// The Parquet message type of `layout`.
fn message_type(layout: Layout) -> String {
    let mut s = String::from("message velcontact {\n");
    for (name, kind) in layout.columns() {
        let field = match kind {
            Kind::I64 => format!("REQUIRED INT64 {name};"),
            Kind::F64 => format!("OPTIONAL DOUBLE {name};"),
            Kind::Seconds => format!("REQUIRED DOUBLE {name};"),
            Kind::Bool => format!("REQUIRED BOOLEAN {name};"),
            Kind::Str => format!("REQUIRED BYTE_ARRAY {name} (UTF8);"),
        };
        s.push_str(&field);
        s.push('\n');
    }
    s.push('}');
    s
}

/// A Parquet file being written; rows go in through [`ParquetOut::table`]
/// and leave a row group at a time.
pub struct ParquetOut<W: Write + Send> {
    writer: SerializedFileWriter<W>,
    table: Table,
    name: String,
    // Scratch of one column's non-null values and definition levels.
    values: Vec<f64>,
    levels: Vec<i16>,
    bytes: Vec<ByteArray>,
}

impl<W: Write + Send> ParquetOut<W> {
    /// Starts a file on `out` for rows of `layout` whose links are `links`
    /// (as for [`Table::new`]); `name` (the file as shown to the user)
    /// names it in errors.
    pub fn create(out: W, layout: Layout, links: &[&str], name: String) -> Result<Self> {
        let schema = Arc::new(parse_message_type(&message_type(layout)).expect("valid schema"));
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(
                ZstdLevel::try_new(ZSTD_LEVEL).expect("valid level"),
            ))
            .set_created_by(format!("velcontact {}", env!("CARGO_PKG_VERSION")))
            .build();
        let writer = SerializedFileWriter::new(out, schema, Arc::new(props))
            .with_context(|| format!("writing {name}"))?;
        Ok(Self {
            writer,
            table: Table::new(layout, links),
            name,
            values: Vec::new(),
            levels: Vec::new(),
            bytes: Vec::new(),
        })
    }

    /// The rows not yet written: push into it, then call
    /// [`ParquetOut::flush_full`].
    pub fn table(&mut self) -> &mut Table {
        &mut self.table
    }

    /// Writes the gathered rows as a row group once there are
    /// [`ROW_GROUP_ROWS`] of them.
    pub fn flush_full(&mut self) -> Result<()> {
        if self.table.len() >= ROW_GROUP_ROWS {
            self.write_group()?;
        }
        Ok(())
    }

    /// Writes the gathered rows as one row group.
    fn write_group(&mut self) -> Result<()> {
        if self.table.is_empty() {
            return Ok(());
        }
        let name = &self.name;
        let mut rg = self
            .writer
            .next_row_group()
            .with_context(|| format!("writing {name}"))?;
        // The dictionary's strings as parquet byte arrays, which share their
        // bytes: one allocation per distinct string, not per row.
        let dict: Vec<ByteArray> = self
            .table
            .dictionary()
            .iter()
            .map(|s| ByteArray::from(s.as_bytes().to_vec()))
            .collect();
        for (col, kind, values) in self.table.columns() {
            let mut w = rg
                .next_column()
                .with_context(|| format!("writing {name}"))?
                .expect("a writer per column of the schema");
            let written = match values {
                Values::I64(v) => w.typed::<Int64Type>().write_batch(v, None, None),
                Values::Bool(v) => w.typed::<BoolType>().write_batch(v, None, None),
                Values::F64(v) if kind == Kind::Seconds => {
                    w.typed::<DoubleType>().write_batch(v, None, None)
                }
                Values::F64(v) => {
                    self.values.clear();
                    self.levels.clear();
                    for &x in v {
                        if x.is_nan() {
                            self.levels.push(0);
                        } else {
                            self.levels.push(1);
                            self.values.push(x);
                        }
                    }
                    w.typed::<DoubleType>()
                        .write_batch(&self.values, Some(&self.levels), None)
                }
                Values::Str(v) => {
                    self.bytes.clear();
                    self.bytes
                        .extend(v.iter().map(|&i| dict[i as usize].clone()));
                    w.typed::<ByteArrayType>()
                        .write_batch(&self.bytes, None, None)
                }
            };
            written
                .and_then(|_| w.close())
                .with_context(|| format!("writing {name}: column {col}"))?;
        }
        rg.close().with_context(|| format!("writing {name}"))?;
        self.table.clear();
        Ok(())
    }

    /// Writes the last row group and the footer; returns the writer.
    pub fn finish(mut self) -> Result<W> {
        self.write_group()?;
        let name = self.name;
        self.writer
            .into_inner()
            .with_context(|| format!("writing {name}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::Row;
    use nalgebra::Vector3;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    use velcontact_core::localize::TrackFlag;

    #[test]
    fn rows_read_back_with_nulls_for_missing_numbers() {
        let file = tempfile::tempfile().unwrap();
        let mut out = ParquetOut::create(file, Layout::Tracker, &["l"], "mem".into()).unwrap();
        let n = ROW_GROUP_ROWS + 10;
        for k in 0..n {
            out.table().push_row(&Row {
                t_ns: 1_000_000_000 * k as i64 + 5,
                link: 0,
                in_contact: k % 2 == 0,
                local: (k % 2 == 0).then(|| Vector3::new(0.25, -0.5, k as f64)),
                world: None,
                n_candidates: k,
                flag: if k % 2 == 0 {
                    TrackFlag::Tracked
                } else {
                    TrackFlag::NoContact
                },
                probability: f64::NAN,
                alternative: None,
            });
            out.flush_full().unwrap();
        }
        let file = out.finish().unwrap();
        let r = SerializedFileReader::new(file).unwrap();
        assert_eq!(r.metadata().num_row_groups(), 2);
        assert_eq!(r.metadata().file_metadata().num_rows() as usize, n);
        for (k, row) in r.get_row_iter(None).unwrap().enumerate().step_by(4097) {
            let row = row.unwrap();
            let get = |name: &str| {
                row.get_column_iter()
                    .find(|(c, _)| c.as_str() == name)
                    .map(|(_, f)| f.clone())
                    .unwrap()
            };
            assert_eq!(get("t_ns"), Field::Long(1_000_000_000 * k as i64 + 5));
            assert_eq!(get("link"), Field::Str("l".into()));
            assert_eq!(get("in_contact"), Field::Bool(k % 2 == 0));
            assert_eq!(get("p"), Field::Null);
            assert_eq!(get("wx"), Field::Null);
            if k % 2 == 0 {
                assert_eq!(get("z"), Field::Double(k as f64));
                assert_eq!(get("flag"), Field::Str("tracked".into()));
            } else {
                assert_eq!(get("z"), Field::Null);
                assert_eq!(get("flag"), Field::Str("no_contact".into()));
            }
        }
    }
}
