//! Subcommands, and the log reading and writing they share.
pub mod demo;
pub mod fixed;
pub mod info;
pub mod inspect;
pub mod localize;
pub mod log;
pub mod output;

/// An error and its causes on one line, each cause once: a cause whose text
/// the message already holds (errors that print their source) is not
/// repeated.
pub fn report(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1) {
        let s = cause.to_string();
        if !out.contains(&s) {
            out.push_str(": ");
            out.push_str(&s);
        }
    }
    out
}
