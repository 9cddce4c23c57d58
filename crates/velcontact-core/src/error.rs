//! The one error type of `velcontact-core`.
//!
//! Every fallible function of the crate returns [`Result`]. Messages have the
//! form "expected X, got Y" and name the file, link, joint or argument at
//! fault, so that a user can fix the input without reading the source.

use std::path::PathBuf;

/// Result alias with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in `velcontact-core`.
///
/// The enum is `#[non_exhaustive]`: match the variants you handle and keep a
/// catch-all arm.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file that was read.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },

    /// A URDF document is malformed or uses something velcontact does not support.
    #[error("malformed URDF ({origin}): {message}")]
    Urdf {
        /// Where the document came from: a file path, or `<string>`.
        origin: String,
        /// What was wrong, naming the element.
        message: String,
    },

    /// A link name that the model does not have.
    #[error("unknown link '{name}'{}", suggest(suggestions))]
    UnknownLink {
        /// The name asked for.
        name: String,
        /// The closest link names of the model.
        suggestions: Vec<String>,
    },

    /// A joint name that the model does not have.
    #[error("unknown joint '{name}'{}", suggest(suggestions))]
    UnknownJoint {
        /// The name asked for.
        name: String,
        /// The closest joint names of the model.
        suggestions: Vec<String>,
    },

    /// An argument has the wrong length or shape.
    #[error("{what}: expected {expected}, got {got}")]
    Dimension {
        /// The argument, e.g. `q` or `base_pose`.
        what: String,
        /// What was expected, e.g. `length 12`.
        expected: String,
        /// What was given, e.g. `length 11`.
        got: String,
    },

    /// An argument holds NaN or an infinity.
    #[error("{what}: expected finite values, got {value} at index {index}")]
    NonFinite {
        /// The argument, e.g. `qd`.
        what: String,
        /// The first offending index (flattened, row-major).
        index: usize,
        /// The offending value.
        value: f64,
    },

    /// An argument has a value outside its domain (not a shape problem).
    #[error("{what}: expected {expected}, got {got}")]
    InvalidArgument {
        /// The argument.
        what: String,
        /// What was expected.
        expected: String,
        /// What was given.
        got: String,
    },

    /// A mesh file referenced by a collision element could not be found.
    #[error(
        "mesh '{filename}' of link '{link}' not found; searched: {}{}",
        if searched.is_empty() { "nothing (no package directories given)".to_string() } else {
            searched.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        },
        " (pass package_dirs, or --package-dir DIR to the command, or set VELCONTACT_PACKAGE_PATH, ROS_PACKAGE_PATH or AMENT_PREFIX_PATH)"
    )]
    MeshNotFound {
        /// The filename as written in the URDF.
        filename: String,
        /// The link whose collision element names it.
        link: String,
        /// Every path that was tried.
        searched: Vec<PathBuf>,
    },

    /// An iterative solver (loop closure) did not converge.
    #[error(
        "{what} did not converge: residual {residual:.3e} m after {iterations} iterations \
         (tolerance {tolerance:.1e}); the loop may not close at this configuration"
    )]
    NoConvergence {
        /// What was solved.
        what: String,
        /// The final residual norm.
        residual: f64,
        /// Iterations spent.
        iterations: usize,
        /// The tolerance asked for.
        tolerance: f64,
    },

    /// An argument asks for more items than the cap, or for more memory than
    /// the machine has available ([`crate::limits`]).
    #[error(
        "{what}: {count} {items} would need {} of memory; {limit}",
        crate::limits::human_bytes(*bytes)
    )]
    TooLarge {
        /// The argument (and its value).
        what: String,
        /// How many items it asks for.
        count: u128,
        /// What the items are (samples, particles).
        items: String,
        /// Bytes they would need.
        bytes: u128,
        /// The limit crossed and what to do about it.
        limit: String,
    },
}

fn suggest(suggestions: &[String]) -> String {
    if suggestions.is_empty() {
        String::new()
    } else {
        format!(
            "; did you mean {}?",
            suggestions
                .iter()
                .map(|s| format!("'{s}'"))
                .collect::<Vec<_>>()
                .join(" or ")
        )
    }
}

impl Error {
    /// An [`Error::InvalidArgument`] naming `what`.
    pub(crate) fn invalid(
        what: impl Into<String>,
        expected: impl ToString,
        got: impl ToString,
    ) -> Self {
        Error::InvalidArgument {
            what: what.into(),
            expected: expected.to_string(),
            got: got.to_string(),
        }
    }

    pub(crate) fn dim(
        what: impl Into<String>,
        expected: impl ToString,
        got: impl ToString,
    ) -> Self {
        Error::Dimension {
            what: what.into(),
            expected: expected.to_string(),
            got: got.to_string(),
        }
    }
}

/// Checks that every value of `values` is finite; names `what` otherwise.
pub fn check_finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Error::NonFinite {
            what: what.to_string(),
            index,
            value: values[index],
        }),
    }
}

/// Checks rows of numbers (points, vectors): an error names `what[i]` for
/// the first row `i` holding a non-finite value.
pub fn check_finite_points<'a>(
    what: &str,
    rows: impl IntoIterator<Item = &'a [f64]>,
) -> Result<()> {
    for (i, row) in rows.into_iter().enumerate() {
        if let Some(&value) = row.iter().find(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: format!("{what}[{i}]"),
                index: i,
                value,
            });
        }
    }
    Ok(())
}

/// Checks sample times: finite and strictly increasing.
pub fn check_times(what: &str, t: &[f64]) -> Result<()> {
    check_finite(what, t)?;
    match t.windows(2).position(|w| w[1] <= w[0]) {
        None => Ok(()),
        Some(i) => Err(Error::InvalidArgument {
            what: what.into(),
            expected: "strictly increasing times".into(),
            got: format!(
                "{what}[{}] = {} after {what}[{i}] = {}",
                i + 1,
                t[i + 1],
                t[i]
            ),
        }),
    }
}

/// Checks a slice length; names `what` otherwise.
pub fn check_len(what: &str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(Error::dim(
            what,
            format!("length {expected}"),
            format!("length {}", values.len()),
        ))
    }
}

/// Levenshtein edit distance, for "did you mean" suggestions.
pub(crate) fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cost = usize::from(ca != *cb);
            cur[j + 1] = (prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The up to three names closest to `name`, closest first: exact
/// case-insensitive matches, substrings, then small edit distances.
pub(crate) fn closest_names<'a>(
    name: &str,
    candidates: impl Iterator<Item = &'a str>,
) -> Vec<String> {
    let lower = name.to_lowercase();
    let mut scored: Vec<(usize, &str)> = candidates
        .filter_map(|c| {
            let cl = c.to_lowercase();
            let d = if cl == lower {
                0
            } else if cl.contains(&lower) || lower.contains(&cl) {
                1
            } else {
                1 + edit_distance(&lower, &cl)
            };
            let limit = 2 + name.chars().count() / 3;
            (d <= limit).then_some((d, c))
        })
        .collect();
    scored.sort();
    scored
        .into_iter()
        .take(3)
        .map(|(_, c)| c.to_string())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions_rank_close_names_first() {
        let names = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "base_link"];
        let s = closest_names("FL_FOT", names.iter().copied());
        assert_eq!(s.first().map(String::as_str), Some("FL_FOOT"));
        assert!(closest_names("zzzzzzzzzz", names.iter().copied()).is_empty());
        let msg = Error::UnknownLink {
            name: "FL_FOT".into(),
            suggestions: s,
        }
        .to_string();
        assert!(msg.contains("did you mean 'FL_FOOT'"), "{msg}");
    }

    #[test]
    fn finite_check_names_index() {
        let e = check_finite("qd", &[0.0, f64::NAN])
            .unwrap_err()
            .to_string();
        assert!(e.contains("qd") && e.contains("index 1"), "{e}");
    }
}
