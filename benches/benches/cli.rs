//! `velcontact localize` throughput on an in-memory MCAP of 12-joint
//! `sensor_msgs/msg/JointState` messages (CDR, zstd chunks, as `ros2 bag
//! record -s mcap` writes): decoding alone, and the whole pipeline (decode,
//! kinematics, Algorithm 1 over a ~2,000-sample surface, the tracker, a CSV
//! row per step), from memory and from a file (streamed, and with the
//! series decoded whole first). Goals: 1,000,000 and 250,000 messages per
//! second; streaming no slower than the series in memory.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::io::Cursor;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use velcontact_cli::commands::localize::{self, Args, Settings};
use velcontact_cli::commands::log::{self, Msg, Topics};
use velcontact_cli::pipeline::file::{Emit, process, process_in_memory};

const JOINTS: usize = 12;

/// A serial chain of 12 revolute joints (alternating z and y axes), box links.
fn urdf() -> String {
    let mut s = String::from("<robot name=\"chain\"><link name=\"l0\"/>");
    for k in 1..=JOINTS {
        let axis = if k % 2 == 0 { "0 1 0" } else { "0 0 1" };
        s += &format!(
            "<joint name=\"j{k}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{k}\"/>\
             <origin xyz=\"0.05 0 0\"/><axis xyz=\"{axis}\"/><limit lower=\"-3\" upper=\"3\" effort=\"1\" velocity=\"1\"/></joint>\
             <link name=\"l{k}\"><collision><origin xyz=\"0.1 0 0\"/><geometry><box size=\"0.2 0.02 0.02\"/></geometry></collision></link>",
            k - 1
        );
    }
    s + "</robot>"
}

fn joint_state(t_ns: i64, k: usize, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[0, 1, 0, 0]);
    let put = |out: &mut Vec<u8>, b: &[u8], align: usize| {
        while !(out.len() - 4).is_multiple_of(align) {
            out.push(0);
        }
        out.extend_from_slice(b);
    };
    put(out, &((t_ns / 1_000_000_000) as i32).to_le_bytes(), 4);
    put(out, &((t_ns % 1_000_000_000) as u32).to_le_bytes(), 4);
    put(out, &1u32.to_le_bytes(), 4);
    out.push(0);
    put(out, &(JOINTS as u32).to_le_bytes(), 4);
    for j in 1..=JOINTS {
        let name = format!("j{j}\0");
        put(out, &(name.len() as u32).to_le_bytes(), 4);
        out.extend_from_slice(name.as_bytes());
    }
    let t = k as f64 * 1e-3;
    for d in [0, 1] {
        put(out, &(JOINTS as u32).to_le_bytes(), 4);
        for j in 0..JOINTS {
            let w = 1.0 + 0.1 * j as f64;
            let v = if d == 0 {
                0.3 * (w * t).sin()
            } else {
                0.3 * w * (w * t).cos()
            };
            put(out, &v.to_le_bytes(), 8);
        }
    }
    put(out, &0u32.to_le_bytes(), 4);
}

fn log(n: usize) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("ros2")
        .create(Cursor::new(Vec::new()))
        .expect("writer");
    let schema = w
        .add_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
        .expect("schema");
    let ch = w
        .add_channel(schema, "/joint_states", "cdr", &BTreeMap::new())
        .expect("channel");
    let mut buf = Vec::new();
    for k in 0..n {
        let t = 1_700_000_000_000_000_000i64 + k as i64 * 1_000_000;
        joint_state(t, k, &mut buf);
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: k as u32,
                log_time: t as u64,
                publish_time: t as u64,
            },
            &buf,
        )
        .expect("message");
    }
    w.finish().expect("finish");
    w.into_inner().into_inner()
}

fn bench(c: &mut Criterion) {
    let n = 100_000;
    let bytes = log(n);
    let dir = std::env::temp_dir().join(format!("velcontact-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let urdf_path = dir.join("chain.urdf");
    std::fs::write(&urdf_path, urdf()).expect("urdf");
    let args = Args {
        inputs: vec![dir.join("x.mcap")],
        urdf: Some(urdf_path),
        links: vec![format!("l{JOINTS}")],
        spacing: Some(0.0029),
        // The tracker, as before the per-link default: the chain's last
        // link moves spatially, so the default would run the particle
        // filter, a different pipeline (timed by the filter benches).
        filter: Some("none".into()),
        ..Default::default()
    };
    let s = Settings::resolve(&args).expect("settings");
    let p = localize::prepare(&s).expect("prepare");
    eprintln!(
        "surface: {} samples; log: {} messages, {} bytes",
        p.links[0].1.surface().len(),
        n,
        bytes.len()
    );
    {
        let series = localize::decode(&bytes, "bench", &s, &p.model).expect("decode");
        let mut total = 0usize;
        localize::localize(&s, &p, &series, "bench", None, |r, _, _| {
            total += r.n_candidates;
            Ok(())
        })
        .expect("localize");
        eprintln!("mean candidates per step: {:.1}", total as f64 / n as f64);
    }
    let mut g = c.benchmark_group("cli");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    let topics = Topics {
        joint: "/joint_states",
        ..Default::default()
    };
    g.bench_function("decode_joint_states", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            log::scan_bytes(&bytes, "bench", &topics, |m, _| {
                if let Msg::Joint(js) = m {
                    sum += js.position[0];
                }
                Ok(())
            })
            .expect("scan");
            black_box(sum)
        })
    });
    // The same decoding through the mcap crate's own reader (record
    // framing, chunk decompression, CRCs; one thread), for the choice
    // between it and the scan (`docs/BENCHMARKS.md`).
    g.bench_function("decode_joint_states_mcap_crate", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            let mut js = log::JointState::default();
            let stream = mcap::MessageStream::new_with_options(
                &bytes,
                mcap::read::Options::ValidateChunkCrcs.into(),
            )
            .expect("stream");
            for m in stream {
                let m = m.expect("message");
                if m.channel.topic == "/joint_states" {
                    log::decode_joint_state_cdr(&m.data, &mut js).expect("cdr");
                    sum += js.position[0];
                }
            }
            black_box(sum)
        })
    });
    let sampled = Settings::resolve(&Args {
        sampled: true,
        ..args.clone()
    })
    .expect("settings");
    let ps = localize::prepare(&sampled).expect("prepare");
    g.bench_function("localize_sampled_to_csv", |b| {
        let mut csv = Vec::with_capacity(200 * n);
        b.iter(|| {
            csv.clear();
            let series = localize::decode(&bytes, "bench", &sampled, &ps.model).expect("decode");
            let out = localize::localize(&sampled, &ps, &series, "bench", None, |r, _, _| {
                localize::write_csv_row(&mut csv, "l12", r)?;
                Ok(())
            })
            .expect("localize");
            black_box((out.estimates, csv.len()))
        })
    });
    g.bench_function("localize_to_csv", |b| {
        let mut csv = Vec::with_capacity(200 * n);
        b.iter(|| {
            csv.clear();
            let series = localize::decode(&bytes, "bench", &s, &p.model).expect("decode");
            let out = localize::localize(&s, &p, &series, "bench", None, |r, _, _| {
                localize::write_csv_row(&mut csv, "l12", r)?;
                Ok(())
            })
            .expect("localize");
            black_box((out.estimates, csv.len()))
        })
    });
    // The command's own path from a file on disk: streamed (a survey,
    // then the steps through bounded buffers) against the whole series
    // decoded in memory first, the same rows to the bit.
    let file = dir.join("x.mcap");
    std::fs::write(&file, &bytes).expect("log file");
    for (label, streamed) in [
        ("localize_file_in_memory", false),
        ("localize_file_streamed", true),
    ] {
        g.bench_function(label, |b| {
            let mut csv = Vec::with_capacity(200 * n);
            b.iter(|| {
                csv.clear();
                let emit = |e: Emit<'_>| {
                    if let Emit::Track(r, _, _) = e {
                        localize::write_csv_row(&mut csv, "l12", r)?;
                    }
                    Ok(())
                };
                let out = if streamed {
                    process(&s, &p, &file, None, emit)
                } else {
                    process_in_memory(&s, &p, &file, None, emit)
                }
                .expect("localize");
                black_box((out.estimates, csv.len()))
            })
        });
    }
    g.finish();
    std::fs::remove_dir_all(&dir).ok();
}

criterion_group!(benches, bench);
criterion_main!(benches);
