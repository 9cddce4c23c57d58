//! Logs from Python without a subprocess: `read_joint_states` (a log's
//! joint states as arrays) and `LogRun` (the command's pipeline on one log,
//! its rows handed over in record batches). `velcontact/logs.py` wraps
//! both (pyarrow tables, warnings for skipped messages, progress).
//!
//! A `LogRun` works on its own thread, the GIL released; its rows come
//! through a channel of two batches, so a slow consumer holds the run
//! back rather than the rows piling up, and dropping the run stops it.

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyStopIteration, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyType};
use velcontact_cli::commands::localize::{Args, parse_args};
use velcontact_cli::io::table::{Kind, Table, Values};
use velcontact_cli::pipeline::file::{Emit, layout, layout_of, process};
use velcontact_cli::pipeline::{Outcome, Settings, prepare, prepare_model};

use crate::errors::invalid;
use crate::robot::RobotModel;

/// `velcontact.errors.LogError`, once imported.
static LOG_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// A pipeline error as a Python exception: a missing file is
/// `FileNotFoundError`, another I/O error `OSError`, a core error its
/// `velcontact.errors` class, a bad option `InvalidInputError`, anything
/// else about the log `LogError`; the message is the command's.
fn log_error(e: &anyhow::Error) -> PyErr {
    let msg = velcontact_cli::commands::report(e);
    if let Some(io) = e.chain().find_map(|c| c.downcast_ref::<std::io::Error>()) {
        // Another I/O error (a file system gone, a read that failed) may
        // pass: `OSError`, which the fleet runner retries.
        return match io.kind() {
            std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
            _ => PyOSError::new_err(msg),
        };
    }
    if let Some(core) = e
        .chain()
        .find_map(|c| c.downcast_ref::<velcontact_core::Error>())
    {
        return crate::errors::with_message(core, msg);
    }
    if velcontact_cli::commands::is_usage(e) {
        return invalid("options", "what the command accepts", msg);
    }
    Python::attach(
        |py| match LOG_ERROR.import(py, "velcontact.errors", "LogError") {
            Ok(ty) => PyErr::from_type(ty.clone(), msg),
            Err(_) => PyValueError::new_err(msg),
        },
    )
}

/// Reads the joint states on ``topic`` of the log at ``path`` (MCAP file,
/// rosbag2 folder or ``.db3`` file). Returns ``(t, names, Q, QD, TAU,
/// skipped)``: header stamps (s), the joints of the columns (``joint_names``,
/// by default the first message's), positions, velocities and efforts
/// ``(T, len(names))`` (NaN rows where a message has none), and the skipped
/// messages with their reasons. With ``model``, the columns are the
/// model's movable joints in ``q`` order (mimic joints' efforts folded into
/// their leaders'), as the estimator takes them. The GIL is released while
/// reading.
#[pyfunction]
#[pyo3(signature = (path, topic = "/joint_states", joint_names = None, model = None))]
#[allow(clippy::type_complexity)]
pub fn read_joint_states<'py>(
    py: Python<'py>,
    path: PathBuf,
    topic: &str,
    joint_names: Option<Vec<String>>,
    model: Option<PyRef<'py, crate::robot::RobotModel>>,
) -> PyResult<(
    Bound<'py, PyArray1<f64>>,
    Vec<String>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Vec<String>,
)> {
    if joint_names.is_some() && model.is_some() {
        return Err(crate::errors::invalid(
            "joint_names",
            "joint_names or model, not both",
            "both".to_string(),
        ));
    }
    let model = model.map(|m| m.model());
    let series = py
        .detach(|| match &model {
            Some(m) => velcontact_cli::pipeline::read_model_joint_states(&path, topic, m),
            None => {
                velcontact_cli::pipeline::read_joint_states(&path, topic, joint_names.as_deref())
            }
        })
        .map_err(|e| log_error(&e))?;
    let n = series.names.len();
    let t: Vec<f64> = series
        .stamps
        .iter()
        .map(|&ns| ns.div_euclid(1_000_000_000) as f64 + ns.rem_euclid(1_000_000_000) as f64 * 1e-9)
        .collect();
    let rows = t.len();
    let mat = |v: Vec<f64>| -> PyResult<Bound<'py, PyAny>> {
        Ok(PyArray1::from_vec(py, v).reshape([rows, n])?.into_any())
    };
    Ok((
        PyArray1::from_vec(py, t),
        series.names.clone(),
        mat(series.q)?,
        mat(series.qd)?,
        mat(series.tau)?,
        series.scan.skipped,
    ))
}

/// `velcontact localize`'s options, or an `InvalidInputError` with clap's
/// message (without its `error: ` and `--help` lines).
fn parse(argv: &[String]) -> PyResult<Args> {
    parse_args(argv).map_err(|m| {
        let m: Vec<&str> = m
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
            .collect();
        let m = m.join(" ");
        invalid(
            "options",
            "what `velcontact localize` accepts",
            m.strip_prefix("error: ").unwrap_or(&m).to_string(),
        )
    })
}

/// What the run's thread sends.
enum Message {
    /// A batch of rows.
    Batch(Table),
    /// The end: what the file gave, or why it failed.
    Done(anyhow::Result<Outcome>),
}

/// The command's pipeline over one log, on its own thread: iterate it for
/// batches (dicts of column arrays), then read :meth:`summary`.
#[pyclass(module = "velcontact._velcontact")]
pub struct LogRun {
    rx: Mutex<Option<Receiver<Message>>>,
    thread: Mutex<Option<JoinHandle<()>>>,
    bar: indicatif::ProgressBar,
    columns: Vec<(&'static str, Kind)>,
    summary: Mutex<Option<Outcome>>,
}

/// The run on its thread: prepare the model and surfaces, then every row
/// into a table sent each `batch` rows.
fn run(
    s: Settings,
    model: Option<velcontact_core::model::Model>,
    path: PathBuf,
    batch: usize,
    bar: indicatif::ProgressBar,
    tx: SyncSender<Message>,
) {
    let result = (|| {
        let p = match model {
            Some(m) => prepare_model(&s, m)?,
            None => prepare(&s)?,
        };
        let (lay, names) = layout(&s, &p);
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let mut table = Table::new(lay, &names);
        let gone = || anyhow::anyhow!("the run was dropped before its end");
        let out = process(&s, &p, &path, Some(&bar), |e| {
            match e {
                Emit::Track(row, ..) => table.push_row(row),
                Emit::Estimate(t_ns, _, c) => table.push_step(t_ns, c),
            }
            if table.len() >= batch {
                tx.send(Message::Batch(table.take())).map_err(|_| gone())?;
            }
            Ok(())
        })?;
        if !table.is_empty() {
            tx.send(Message::Batch(table)).map_err(|_| gone())?;
        }
        Ok(out)
    })();
    let _ = tx.send(Message::Done(result));
}

/// The Python name of a column kind.
fn kind_name(k: Kind) -> &'static str {
    match k {
        Kind::I64 => "int64",
        Kind::F64 => "float64",
        Kind::Seconds => "seconds",
        Kind::Bool => "bool",
        Kind::Str => "string",
    }
}

#[pymethods]
impl LogRun {
    /// Starts the command's pipeline on ``path``: ``argv`` are
    /// ``velcontact localize``'s options (the log first), ``model`` a
    /// loaded robot used instead of ``--urdf``, ``batch_size`` the rows per
    /// batch.
    #[new]
    #[pyo3(signature = (argv, model = None, batch_size = 65536))]
    fn new(
        argv: Vec<String>,
        model: Option<PyRef<'_, RobotModel>>,
        batch_size: usize,
    ) -> PyResult<Self> {
        if batch_size == 0 {
            return Err(invalid(
                "batch_size",
                "a positive number of rows",
                "0".into(),
            ));
        }
        let args = parse(&argv)?;
        for (given, flag) in [
            (args.output.is_some(), "-o"),
            (args.csv.is_some(), "--csv"),
            (args.parquet.is_some(), "--parquet"),
        ] {
            if given {
                return Err(invalid(
                    "options",
                    "no output file (the rows are returned)",
                    flag.into(),
                ));
            }
        }
        if args.inputs.len() != 1 {
            return Err(invalid(
                "path",
                "one log",
                format!("{} inputs", args.inputs.len()),
            ));
        }
        let s = Settings::resolve(&args).map_err(|e| log_error(&e))?;
        let model = model.map(|m| (*m.model()).clone());
        let bar = indicatif::ProgressBar::hidden();
        let columns = layout_of(&s).columns();
        let (tx, rx) = sync_channel(2);
        let path = args.inputs[0].clone();
        let thread_bar = bar.clone();
        let thread = std::thread::Builder::new()
            .name("velcontact-log".into())
            .spawn(move || run(s, model, path, batch_size, thread_bar, tx))
            .map_err(|e| PyValueError::new_err(format!("starting the log's thread: {e}")))?;
        Ok(Self {
            rx: Mutex::new(Some(rx)),
            thread: Mutex::new(Some(thread)),
            bar,
            columns,
            summary: Mutex::new(None),
        })
    }

    /// The columns' names and kinds (``int64``, ``float64`` with NaN for
    /// no value, ``seconds``, ``bool``, ``string``), in order.
    #[getter]
    fn columns(&self) -> Vec<(&'static str, &'static str)> {
        self.columns
            .iter()
            .map(|&(n, k)| (n, kind_name(k)))
            .collect()
    }

    /// ``(steps done, steps in the log)``; the second is 0 until the log
    /// is decoded.
    fn progress(&self) -> (u64, u64) {
        (self.bar.position(), self.bar.length().unwrap_or(0))
    }

    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    /// The next batch: a dict of column arrays (a string column as
    /// ``(indices, dictionary)``); raises ``StopIteration`` at the end, or
    /// the run's error.
    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut guard = self
            .rx
            .lock()
            .map_err(|_| PyValueError::new_err("poisoned"))?;
        let Some(mut rx) = guard.take() else {
            return Err(PyStopIteration::new_err(()));
        };
        let msg = loop {
            // Waiting with the GIL released (the receiver moves to the
            // waiting side and back), and back every 50 ms for Ctrl-C.
            let (back, got) = py.detach(move || {
                let got = rx.recv_timeout(Duration::from_millis(50));
                (rx, got)
            });
            rx = back;
            match got {
                Ok(m) => break m,
                Err(RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        *guard = Some(rx);
                        return Err(e);
                    }
                }
                Err(RecvTimeoutError::Disconnected) => {
                    break Message::Done(Err(anyhow::anyhow!("the log's thread ended early")));
                }
            }
        };
        if matches!(msg, Message::Batch(_)) {
            *guard = Some(rx);
        }
        match msg {
            Message::Batch(t) => batch_dict(py, &t),
            Message::Done(r) => {
                if let Some(h) = self.thread.lock().ok().and_then(|mut t| t.take()) {
                    let _ = py.detach(|| h.join());
                }
                match r {
                    Ok(out) => {
                        *self
                            .summary
                            .lock()
                            .map_err(|_| PyValueError::new_err("poisoned"))? = Some(out);
                        Err(PyStopIteration::new_err(()))
                    }
                    Err(e) => Err(log_error(&e)),
                }
            }
        }
    }

    /// What the log gave, once iterated to its end: ``steps``,
    /// ``in_contact``, ``estimates``, ``skipped`` (messages and steps, with
    /// their reasons), ``extra_names`` (logged joints the model lacks) and
    /// ``notes`` (what ran); ``None`` before.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let guard = self
            .summary
            .lock()
            .map_err(|_| PyValueError::new_err("poisoned"))?;
        guard.as_ref().map(|o| outcome_dict(py, o)).transpose()
    }
}

impl Drop for LogRun {
    /// Hangs up the channel, so the thread stops at its next batch.
    fn drop(&mut self) {
        if let Ok(mut rx) = self.rx.lock() {
            rx.take();
        }
    }
}

/// A table as a dict of numpy arrays.
fn batch_dict<'py>(py: Python<'py>, t: &Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let dict = PyList::new(py, t.dictionary())?;
    for (name, _, v) in t.columns() {
        match v {
            Values::I64(v) => d.set_item(name, PyArray1::from_slice(py, v))?,
            Values::F64(v) => d.set_item(name, PyArray1::from_slice(py, v))?,
            Values::Bool(v) => d.set_item(name, PyArray1::from_slice(py, v))?,
            Values::Str(v) => d.set_item(name, (PyArray1::from_slice(py, v), dict.clone()))?,
        }
    }
    Ok(d)
}

/// Runs ``velcontact localize`` on one log to the output files its
/// ``argv`` name (``--parquet``, ``--csv``, ``-o``; the log first), as the
/// command does (temporary files renamed at the end), and returns the
/// summary dict of :meth:`LogRun.summary`. Raises as :class:`LogRun` does.
/// The GIL is released meanwhile. For the fleet runner, which needs each
/// log's counts, not only its exit code.
#[pyfunction]
pub fn localize_file<'py>(py: Python<'py>, argv: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
    let args = parse(&argv)?;
    if args.inputs.len() != 1 {
        return Err(invalid(
            "argv",
            "one log",
            format!("{} inputs", args.inputs.len()),
        ));
    }
    let out = py
        .detach(|| -> anyhow::Result<Outcome> {
            let s = Settings::resolve(&args)?;
            let resolve = |o: &Option<PathBuf>, flag: &str| {
                o.as_deref()
                    .map(|p| velcontact_cli::io::outfile::Target::resolve(p, flag))
                    .transpose()
            };
            let outputs = velcontact_cli::commands::localize::Outputs {
                csv: resolve(&args.csv, "--csv")?,
                mcap: resolve(&args.output, "-o")?,
                parquet: resolve(&args.parquet, "--parquet")?,
            };
            let p = prepare(&s)?;
            velcontact_cli::commands::localize::localize_file(
                &s,
                &p,
                &args.inputs[0],
                &outputs,
                None,
            )
        })
        .map_err(|e| log_error(&e))?;
    outcome_dict(py, &out)
}

/// An outcome as the summary dict.
fn outcome_dict<'py>(py: Python<'py>, o: &Outcome) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("steps", o.steps)?;
    d.set_item("in_contact", o.in_contact)?;
    d.set_item("estimates", o.estimates)?;
    d.set_item("skipped", PyList::new(py, &o.skipped)?)?;
    d.set_item("extra_names", PyList::new(py, &o.extra_names)?)?;
    d.set_item("notes", PyList::new(py, &o.notes)?)?;
    Ok(d)
}
