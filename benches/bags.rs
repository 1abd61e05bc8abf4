//! Bags against a PNG folder, end to end (`cargo bench --bench bags`): the same 60 synthetic
//! Xiris frames (1280×1024, 8-bit) as a PNG folder, as raw `mono8` `sensor_msgs/Image`
//! messages in an uncompressed ROS 1 bag, and in an uncompressed MCAP file, each opened with
//! `io::source::open` and measured with `measure_recording` on 2 threads; throughput in
//! frames/s.
//!
//! The inputs are written here, into a temporary folder: the MCAP file with the `mcap`
//! crate's writer, the ROS 1 bag by [`write_ros1_bag`] (format 2.0, one chunk per 4 frames,
//! with its index, no compression), the CDR and ROS 1 messages by hand.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::time::Duration;

use beadscope::config::Config;
use beadscope::io::source::{self, InputOptions};
use beadscope::recording::{measure_recording, MeasureOptions, WidthRow};
use beadscope::synth::{write_recording, SynthCamera, SynthParams, SynthScene};
use beadscope::vision::filter::MeasurementFilter;
use beadscope::vision::Pipeline;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

const FRAMES: usize = 60;
const FPS: f64 = 55.0;
const T0_NS: u64 = 1_700_000_000_000_000_000;

/// One frame's stamp, ns.
fn stamp_ns(i: usize) -> u64 {
    T0_NS + (i as f64 / FPS * 1e9).round() as u64
}

/// A `sensor_msgs/Image` in the ROS 1 serialization.
fn ros1_image(i: usize, img: &image::GrayImage) -> Vec<u8> {
    let t = stamp_ns(i);
    let mut m = Vec::with_capacity(img.as_raw().len() + 64);
    let u32le = |m: &mut Vec<u8>, v: u32| m.extend(v.to_le_bytes());
    u32le(&mut m, i as u32);
    u32le(&mut m, (t / 1_000_000_000) as u32);
    u32le(&mut m, (t % 1_000_000_000) as u32);
    u32le(&mut m, 0); // frame_id
    u32le(&mut m, img.height());
    u32le(&mut m, img.width());
    u32le(&mut m, 5);
    m.extend(b"mono8");
    m.push(0);
    u32le(&mut m, img.width());
    u32le(&mut m, img.as_raw().len() as u32);
    m.extend(img.as_raw());
    m
}

/// The same message in little-endian CDR (every field here falls on its alignment).
fn cdr_image(i: usize, img: &image::GrayImage) -> Vec<u8> {
    let t = stamp_ns(i);
    let mut m = vec![0x00, 0x01, 0x00, 0x00];
    let u32le = |m: &mut Vec<u8>, v: u32| m.extend(v.to_le_bytes());
    u32le(&mut m, (t / 1_000_000_000) as u32);
    u32le(&mut m, (t % 1_000_000_000) as u32);
    u32le(&mut m, 4);
    m.extend(b"cam\0");
    u32le(&mut m, img.height());
    u32le(&mut m, img.width());
    u32le(&mut m, 6);
    m.extend(b"mono8\0");
    m.push(0); // is_bigendian
    m.push(0); // padding to 4
    u32le(&mut m, img.width());
    u32le(&mut m, img.as_raw().len() as u32);
    m.extend(img.as_raw());
    m
}

fn write_mcap(path: &Path, frames: &[image::GrayImage]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).expect("mcap"));
    let mut w = mcap::WriteOptions::new().compression(None).create(file).expect("writer");
    let schema = w.add_schema("sensor_msgs/msg/Image", "ros2msg", b"").expect("schema");
    let channel = w.add_channel(schema, "/camera/image_raw", "cdr", &BTreeMap::new()).expect("channel");
    for (i, img) in frames.iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: stamp_ns(i),
            publish_time: stamp_ns(i),
        };
        w.write_to_known_channel(&header, &cdr_image(i, img)).expect("message");
    }
    w.finish().expect("finish");
}

/// A record: its header fields and its data.
fn record(out: &mut Vec<u8>, fields: &[(&str, &[u8])], data: &[u8]) {
    let header: Vec<u8> = fields
        .iter()
        .flat_map(|(k, v)| {
            let mut f = ((k.len() + 1 + v.len()) as u32).to_le_bytes().to_vec();
            f.extend(k.as_bytes());
            f.push(b'=');
            f.extend(*v);
            f
        })
        .collect();
    out.extend((header.len() as u32).to_le_bytes());
    out.extend(&header);
    out.extend((data.len() as u32).to_le_bytes());
    out.extend(data);
}

fn ros_time(ns: u64) -> [u8; 8] {
    let mut t = [0u8; 8];
    t[..4].copy_from_slice(&((ns / 1_000_000_000) as u32).to_le_bytes());
    t[4..].copy_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
    t
}

fn connection(out: &mut Vec<u8>) {
    let mut data = Vec::new();
    for (k, v) in [
        ("topic", &b"/camera/image_raw"[..]),
        ("type", b"sensor_msgs/Image"),
        ("md5sum", b"060021388200f6f0f447d0fcd9c64743"),
        ("message_definition", b"std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n"),
    ] {
        data.extend(((k.len() + 1 + v.len()) as u32).to_le_bytes());
        data.extend(k.as_bytes());
        data.push(b'=');
        data.extend(v);
    }
    record(out, &[("op", &[0x07]), ("conn", &0u32.to_le_bytes()), ("topic", b"/camera/image_raw")], &data);
}

/// An uncompressed ROS 1 bag (format 2.0) of the frames, 4 to a chunk, with its index.
fn write_ros1_bag(path: &Path, frames: &[image::GrayImage]) {
    let mut body = Vec::new();
    let mut chunk_infos = Vec::new();
    let header_end = 13 + 4096;
    for (c, group) in frames.chunks(4).enumerate() {
        let mut chunk = Vec::new();
        connection(&mut chunk);
        let mut index = Vec::new();
        for (k, img) in group.iter().enumerate() {
            let i = c * 4 + k;
            index.extend(ros_time(stamp_ns(i)));
            index.extend((chunk.len() as u32).to_le_bytes());
            record(
                &mut chunk,
                &[("op", &[0x02]), ("conn", &0u32.to_le_bytes()), ("time", &ros_time(stamp_ns(i)))],
                &ros1_image(i, img),
            );
        }
        let pos = (header_end + body.len()) as u64;
        chunk_infos.push((pos, stamp_ns(c * 4), stamp_ns(c * 4 + group.len() - 1), group.len() as u32));
        record(
            &mut body,
            &[("op", &[0x05]), ("compression", b"none"), ("size", &(chunk.len() as u32).to_le_bytes())],
            &chunk,
        );
        let fields: [(&str, &[u8]); 4] = [
            ("op", &[0x04]),
            ("ver", &1u32.to_le_bytes()),
            ("conn", &0u32.to_le_bytes()),
            ("count", &(group.len() as u32).to_le_bytes()),
        ];
        record(&mut body, &fields, &index);
    }
    let index_pos = (header_end + body.len()) as u64;
    connection(&mut body);
    for (pos, start, end, n) in &chunk_infos {
        let mut data = 0u32.to_le_bytes().to_vec();
        data.extend(n.to_le_bytes());
        record(
            &mut body,
            &[
                ("op", &[0x06]),
                ("ver", &1u32.to_le_bytes()),
                ("chunk_pos", &pos.to_le_bytes()),
                ("start_time", &ros_time(*start)),
                ("end_time", &ros_time(*end)),
                ("count", &1u32.to_le_bytes()),
            ],
            &data,
        );
    }
    let mut head = Vec::new();
    let fields: [(&str, &[u8]); 4] = [
        ("op", &[0x03]),
        ("index_pos", &index_pos.to_le_bytes()),
        ("conn_count", &1u32.to_le_bytes()),
        ("chunk_count", &(chunk_infos.len() as u32).to_le_bytes()),
    ];
    record(&mut head, &fields, &[]);
    // The bag header record is padded to 4096 bytes.
    let pad = 4096 - head.len();
    head.clear();
    record(&mut head, &fields, &vec![b' '; pad]);
    let mut file = std::fs::File::create(path).expect("bag");
    file.write_all(b"#ROSBAG V2.0\n").expect("bag");
    file.write_all(&head).expect("bag");
    file.write_all(&body).expect("bag");
}

fn bags(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut p = SynthParams::new(SynthCamera::Xiris);
    p.frames = FRAMES;
    p.saturation_rate = 0.0;
    let out = write_recording(&SynthScene::new(p), dir.path()).expect("synth");
    let cfg = Config::load(&out.config_path).expect("config");
    let folder = dir.path().join("frames");
    let mut names: Vec<_> = std::fs::read_dir(&folder)
        .expect("frames")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    names.sort();
    let frames: Vec<image::GrayImage> = names.iter().map(|p| image::open(p).expect("frame").to_luma8()).collect();
    let bag = dir.path().join("frames.bag");
    let mcap_path = dir.path().join("frames.mcap");
    write_ros1_bag(&bag, &frames);
    write_mcap(&mcap_path, &frames);
    let options = InputOptions { fps: Some(FPS), ..InputOptions::default() };

    let mut g = c.benchmark_group("bags");
    g.sample_size(10).measurement_time(Duration::from_secs(10)).warm_up_time(Duration::from_secs(2));
    g.throughput(Throughput::Elements(FRAMES as u64));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
    for (name, input) in [("png_folder", &folder), ("ros1_bag_mono8", &bag), ("mcap_mono8", &mcap_path)] {
        g.bench_with_input(BenchmarkId::new("xiris_1280x1024_2_threads", name), input, |b, input| {
            b.iter(|| {
                pool.install(|| {
                    let mut source = source::open(input, &options).expect("source");
                    let (w, h) = source.frame_size();
                    let p = Pipeline::new(&cfg.pipeline_params(), w, h).expect("pipeline");
                    let mut filter = MeasurementFilter::new(cfg.filter.clone());
                    let mut rows: Vec<WidthRow> = Vec::with_capacity(FRAMES);
                    measure_recording(
                        source.as_mut(),
                        &p,
                        &mut filter,
                        &mut rows,
                        &MeasureOptions::default(),
                        None,
                        &mut |_| {},
                    )
                    .expect("run");
                    assert_eq!(rows.len(), FRAMES);
                    rows
                })
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bags);
criterion_main!(benches);
