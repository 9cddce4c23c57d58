//! The results as columns: the CSV's rows gathered into typed columns, for
//! the Parquet output ([`super::parquet`]) and for Python's
//! `velcontact.localize_log` (record batches), so both hold exactly the
//! values the CSV writes.
//!
//! Columns are the CSV's, in its order, with the stamp twice: `t` (float
//! seconds, as the CSV shows it) and `t_ns` (the header stamp as int64 ns,
//! exact). Numbers the CSV writes as `nan` (no estimate, no alternative)
//! are NaN here; the Parquet writer stores them as nulls. Strings are
//! indices into the table's dictionary (`""` first), which holds the link
//! and flag names: a log's rows name a handful of distinct strings.

use velcontact_core::estimator::ContactEstimate;

use crate::pipeline::Row;

/// A column's type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// 64-bit integers.
    I64,
    /// 64-bit floats, NaN where there is no value.
    F64,
    /// The stamp in float seconds: 64-bit floats, never NaN.
    Seconds,
    /// Booleans.
    Bool,
    /// Strings, as indices into the dictionary.
    Str,
}

/// Which table: the per-link localizers' or the run-time estimator's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// `--link NAME`: the contact tracker or the particle filter, one row
    /// per step and link ([`crate::io::csv::CSV_HEADER`]).
    Tracker,
    /// `--link auto` or `--detect`: one row per step and contact, or one
    /// with an empty link ([`crate::pipeline::estimate::ESTIMATE_CSV_HEADER`]).
    Estimate,
}

/// The tracker table's columns.
const TRACKER: &[(&str, Kind)] = &[
    ("t", Kind::Seconds),
    ("t_ns", Kind::I64),
    ("link", Kind::Str),
    ("in_contact", Kind::Bool),
    ("x", Kind::F64),
    ("y", Kind::F64),
    ("z", Kind::F64),
    ("wx", Kind::F64),
    ("wy", Kind::F64),
    ("wz", Kind::F64),
    ("n_candidates", Kind::I64),
    ("flag", Kind::Str),
    ("p", Kind::F64),
    ("alt_x", Kind::F64),
    ("alt_y", Kind::F64),
    ("alt_z", Kind::F64),
    ("alt_p", Kind::F64),
];

/// The estimator table's extra columns, after the tracker's.
const ESTIMATE_EXTRA: &[(&str, Kind)] = &[
    ("fx", Kind::F64),
    ("fy", Kind::F64),
    ("fz", Kind::F64),
    ("std", Kind::F64),
    ("alt_link", Kind::Str),
];

impl Layout {
    /// The columns' names and types, in order.
    pub fn columns(self) -> Vec<(&'static str, Kind)> {
        let mut c = TRACKER.to_vec();
        if self == Layout::Estimate {
            c.extend_from_slice(ESTIMATE_EXTRA);
        }
        c
    }
}

/// One column's values.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// [`Kind::I64`].
    I64(Vec<i64>),
    /// [`Kind::F64`].
    F64(Vec<f64>),
    /// [`Kind::Bool`].
    Bool(Vec<bool>),
    /// [`Kind::Str`]: dictionary indices.
    Str(Vec<u32>),
}

impl Values {
    fn new(kind: Kind) -> Self {
        match kind {
            Kind::I64 => Values::I64(Vec::new()),
            Kind::F64 | Kind::Seconds => Values::F64(Vec::new()),
            Kind::Bool => Values::Bool(Vec::new()),
            Kind::Str => Values::Str(Vec::new()),
        }
    }

    fn clear(&mut self) {
        match self {
            Values::I64(v) => v.clear(),
            Values::F64(v) => v.clear(),
            Values::Bool(v) => v.clear(),
            Values::Str(v) => v.clear(),
        }
    }
}

/// Rows gathered into columns, until taken.
#[derive(Clone, Debug)]
pub struct Table {
    layout: Layout,
    names: Vec<(&'static str, Kind)>,
    columns: Vec<Values>,
    /// `""`, then the link names, then the flag names met so far.
    dictionary: Vec<String>,
    links: usize,
    rows: usize,
}

/// Appends one row's values in column order; the layout fixes the order,
/// so a value of the wrong kind is a bug here, not in the data.
struct Cursor<'a> {
    cols: std::slice::IterMut<'a, Values>,
}

impl Cursor<'_> {
    fn next(&mut self) -> &mut Values {
        self.cols.next().expect("a value per column")
    }
    fn i64(&mut self, x: i64) {
        match self.next() {
            Values::I64(c) => c.push(x),
            _ => unreachable!("column kind"),
        }
    }
    fn f64(&mut self, x: f64) {
        match self.next() {
            Values::F64(c) => c.push(x),
            _ => unreachable!("column kind"),
        }
    }
    fn f64s(&mut self, xs: impl IntoIterator<Item = f64>) {
        for x in xs {
            self.f64(x);
        }
    }
    fn bool(&mut self, x: bool) {
        match self.next() {
            Values::Bool(c) => c.push(x),
            _ => unreachable!("column kind"),
        }
    }
    fn str(&mut self, i: u32) {
        match self.next() {
            Values::Str(c) => c.push(i),
            _ => unreachable!("column kind"),
        }
    }
}

/// The seconds of a stamp, as the CSV's `t` shows them.
fn seconds(t_ns: i64) -> f64 {
    t_ns.div_euclid(1_000_000_000) as f64 + t_ns.rem_euclid(1_000_000_000) as f64 * 1e-9
}

const NAN3: [f64; 3] = [f64::NAN; 3];

impl Table {
    /// An empty table; `links` are the names its `link` indices refer to
    /// (the settings' links for [`Layout::Tracker`], the model's links for
    /// [`Layout::Estimate`]).
    pub fn new(layout: Layout, links: &[&str]) -> Self {
        let cols = layout.columns();
        let mut dictionary = vec![String::new()];
        dictionary.extend(links.iter().map(|s| s.to_string()));
        Self {
            layout,
            names: cols.clone(),
            columns: cols.iter().map(|c| Values::new(c.1)).collect(),
            dictionary,
            links: links.len(),
            rows: 0,
        }
    }

    /// The table's layout.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Rows gathered.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether no row is gathered.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// The columns' names, types and values, in order.
    pub fn columns(&self) -> impl Iterator<Item = (&'static str, Kind, &Values)> {
        self.names
            .iter()
            .zip(&self.columns)
            .map(|(&(n, k), v)| (n, k, v))
    }

    /// The strings the [`Values::Str`] indices refer to.
    pub fn dictionary(&self) -> &[String] {
        &self.dictionary
    }

    /// The rows gathered, as a table of their own; this one is left
    /// empty, with the same dictionary, to gather the next.
    pub fn take(&mut self) -> Table {
        let empty = self.names.iter().map(|&(_, k)| Values::new(k)).collect();
        Table {
            layout: self.layout,
            names: self.names.clone(),
            columns: std::mem::replace(&mut self.columns, empty),
            dictionary: self.dictionary.clone(),
            links: self.links,
            rows: std::mem::take(&mut self.rows),
        }
    }

    /// Drops the rows, keeping the dictionary and the columns' capacity.
    pub fn clear(&mut self) {
        self.columns.iter_mut().for_each(Values::clear);
        self.rows = 0;
    }

    fn flag(&mut self, name: &str) -> u32 {
        let first = 1 + self.links;
        match self.dictionary[first..].iter().position(|d| d == name) {
            Some(i) => (first + i) as u32,
            None => {
                self.dictionary.push(name.to_string());
                (self.dictionary.len() - 1) as u32
            }
        }
    }

    fn link(i: usize) -> u32 {
        (i + 1) as u32
    }

    /// One row of the tracker table (`row.link` indexes the links given to
    /// [`Table::new`]).
    pub fn push_row(&mut self, row: &Row) {
        debug_assert_eq!(self.layout, Layout::Tracker);
        let flag = self.flag(row.flag.name());
        let mut c = Cursor {
            cols: self.columns.iter_mut(),
        };
        c.f64(seconds(row.t_ns));
        c.i64(row.t_ns);
        c.str(Self::link(row.link));
        c.bool(row.in_contact);
        c.f64s(row.local.map_or(NAN3, Into::into));
        c.f64s(row.world.map_or(NAN3, Into::into));
        c.i64(row.n_candidates as i64);
        c.str(flag);
        c.f64(row.probability);
        match row.alternative {
            Some((a, p)) => c.f64s([a.x, a.y, a.z, p]),
            None => c.f64s([f64::NAN; 4]),
        }
        self.rows += 1;
    }

    /// A step of the estimator table: a row per contact, or one row with
    /// link `""`, not in contact, when there is none.
    pub fn push_step(&mut self, t_ns: i64, contacts: &[ContactEstimate]) {
        if contacts.is_empty() {
            self.push_estimate(t_ns, None);
        }
        for c in contacts {
            self.push_estimate(t_ns, Some(c));
        }
    }

    /// One row of the estimator table: a contact, or `None` for a step
    /// without one (link `""`, not in contact).
    pub fn push_estimate(&mut self, t_ns: i64, e: Option<&ContactEstimate>) {
        debug_assert_eq!(self.layout, Layout::Estimate);
        let flag = self.flag(e.map_or("no_contact", |e| e.flag.name()));
        let mut c = Cursor {
            cols: self.columns.iter_mut(),
        };
        c.f64(seconds(t_ns));
        c.i64(t_ns);
        c.str(e.map_or(0, |e| Self::link(e.link.index())));
        c.bool(e.is_some());
        c.f64s(e.map_or(NAN3, |e| e.point.into()));
        c.f64s(e.map_or(NAN3, |e| e.point_world.into()));
        c.i64(0);
        c.str(flag);
        c.f64(e.map_or(f64::NAN, |e| e.probability));
        let alt = e.and_then(|e| e.alternatives[0]);
        c.f64s(alt.map_or(NAN3, |a| a.point.into()));
        c.f64(alt.map_or(f64::NAN, |a| a.probability));
        c.f64s(e.and_then(|e| e.force).map_or(NAN3, Into::into));
        c.f64(e.map_or(f64::NAN, |e| e.std));
        c.str(alt.map_or(0, |a| Self::link(a.link.index())));
        self.rows += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use velcontact_core::localize::TrackFlag;

    #[test]
    fn rows_fill_every_column_and_intern_flags_once() {
        let mut t = Table::new(Layout::Tracker, &["a", "b"]);
        for (k, flag) in [TrackFlag::Tracked, TrackFlag::NoContact, TrackFlag::Tracked]
            .into_iter()
            .enumerate()
        {
            t.push_row(&Row {
                t_ns: -1_500_000_000 + k as i64,
                link: k % 2,
                in_contact: k != 1,
                local: (k != 1).then(|| Vector3::new(1.0, 2.0, 3.0)),
                world: None,
                n_candidates: 7,
                flag,
                probability: 0.5,
                alternative: None,
            });
        }
        assert_eq!(t.len(), 3);
        for (name, _, v) in t.columns() {
            let n = match v {
                Values::I64(v) => v.len(),
                Values::F64(v) => v.len(),
                Values::Bool(v) => v.len(),
                Values::Str(v) => v.len(),
            };
            assert_eq!(n, 3, "{name}");
        }
        assert_eq!(t.dictionary(), ["", "a", "b", "tracked", "no_contact"]);
        let (_, _, links) = t.columns().nth(2).unwrap();
        assert_eq!(links, &Values::Str(vec![1, 2, 1]));
        let (_, _, secs) = t.columns().next().unwrap();
        let Values::F64(secs) = secs else { panic!() };
        assert_eq!(secs[0], -1.5);
        t.clear();
        assert!(t.is_empty());
        assert_eq!(t.dictionary().len(), 5);
    }
}
