//! Benchmarks of velcontact live in `benches/`.
