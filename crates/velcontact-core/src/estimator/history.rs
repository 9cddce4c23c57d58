//! A time-stamped window of fixed-width rows (one row of values per
//! step), oldest first: what the estimator looks back on (the approach's
//! twists, the residual the release deconvolves, the torque a lift-off
//! unloads). It grows to the window's length once and then reuses its
//! storage, so the hot path allocates nothing.

use std::collections::VecDeque;

use super::TIME_SLACK;

/// Rows of `width` values, each with its time, oldest first.
#[derive(Clone, Debug, Default)]
pub(super) struct History<T> {
    t: VecDeque<f64>,
    v: VecDeque<T>,
}

impl<T: Copy> History<T> {
    /// Appends the row of time `t`.
    pub(super) fn push(&mut self, t: f64, row: &[T]) {
        self.t.push_back(t);
        self.v.extend(row.iter().copied());
    }

    /// Drops the rows before `edge`, but keeps the newest at or before it
    /// (to within [`TIME_SLACK`]): the row that far back stays readable.
    pub(super) fn keep_from(&mut self, edge: f64, width: usize) {
        while self.t.len() >= 2 && self.t[1] <= edge + TIME_SLACK {
            self.t.pop_front();
            self.v.drain(..width);
        }
    }

    /// Forgets every row.
    pub(super) fn clear(&mut self) {
        self.t.clear();
        self.v.clear();
    }

    /// Whether no row is kept.
    pub(super) fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The oldest row's time.
    pub(super) fn oldest_time(&self) -> Option<f64> {
        self.t.front().copied()
    }

    /// Value `j` of row `i` (0 the oldest).
    pub(super) fn get(&self, i: usize, j: usize, width: usize) -> Option<T> {
        self.v.get(i * width + j).copied()
    }

    /// The newest row at or before `t` (to within [`TIME_SLACK`]), else the
    /// oldest.
    pub(super) fn index_at(&self, t: f64) -> usize {
        self.t
            .iter()
            .rposition(|&h| h <= t + TIME_SLACK)
            .unwrap_or(0)
    }
}
