//! ROS 1 bags and MCAP files as inputs: the same frames as a folder measure the same, the
//! joint topic places them as the same joint log as a CSV does, and damaged or mismatched
//! inputs give errors that say what is wrong.
//!
//! The fixtures (`fixtures/bags/`, written by `make_bags.py` with the `rosbags` package) hold
//! the frames of `beadscope synth --camera nit --frames 24 --seed 7`, which the tests render
//! again as a folder.

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::util::{beadscope, config_with, measure_cmd, read_placement, read_width, root, synth};

const SYNTH: &[&str] = &["--camera", "nit", "--frames", "24", "--seed", "7"];

fn fixture(name: &str) -> PathBuf {
    root().join("fixtures/bags").join(name)
}

/// The synth recording as a folder whose `timestamps.csv` counts from the first frame in
/// whole nanoseconds, as the bags' stamps do; returns (frames, config).
fn folder(dir: &Path) -> (PathBuf, PathBuf) {
    synth(dir, SYNTH);
    let frames = dir.join("frames");
    let ts = frames.join("timestamps.csv");
    let text = std::fs::read_to_string(&ts).unwrap();
    let rows: Vec<(&str, f64)> =
        text.lines().skip(1).filter_map(|l| l.split_once(',')).map(|(f, t)| (f, t.parse::<f64>().unwrap())).collect();
    let t0 = rows[0].1;
    let mut out = String::from("file,time_s\n");
    for (f, t) in rows {
        let ns = ((t - t0) * 1e9).round() as i64;
        out.push_str(&format!("{f},{:?}\n", ns as f64 / 1e9));
    }
    std::fs::write(&ts, out).unwrap();
    (frames, dir.join("config.toml"))
}

/// Same rows: frame, validity, reason, bead; times and numbers within `tol`.
fn assert_same_widths(a: &Path, b: &Path, tol: f64) {
    let (a, b) = (read_width(a), read_width(b));
    assert_eq!(a.len(), b.len());
    assert!(a.iter().filter(|r| r.valid == 1).count() >= 12, "too few valid frames to compare");
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.frame, x.valid, &x.reason, x.bead), (y.frame, y.valid, &y.reason, y.bead), "frame {}", x.frame);
        assert!((x.time_s - y.time_s).abs() < 1e-9, "frame {}: {} vs {}", x.frame, x.time_s, y.time_s);
        for (p, q) in [(x.width_mm, y.width_mm), (x.width_filtered_mm, y.width_filtered_mm), (x.center_u, y.center_u)] {
            match (p, q) {
                (Some(p), Some(q)) => assert!((p - q).abs() <= tol, "frame {}: {p} vs {q}", x.frame),
                (p, q) => assert_eq!(p.is_some(), q.is_some(), "frame {}", x.frame),
            }
        }
    }
}

fn measure_bag(bag: &Path, config: &Path, out: &Path, extra: &[&str]) {
    measure_cmd(bag, config, out).args(extra).arg("-q").timeout(Duration::from_secs(120)).assert().success();
}

#[test]
fn ros1_bag_and_mcap_measure_like_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let (frames, config) = folder(dir.path());
    measure_bag(&frames, &config, &dir.path().join("folder"), &[]);
    // The raw big-endian mono16 topic of the ROS 1 bag (its only image topic: picked alone).
    measure_bag(&fixture("nit_mono16.bag"), &config, &dir.path().join("ros1"), &[]);
    // The PNG CompressedImage topic of the MCAP file, named.
    measure_bag(
        &fixture("nit_png.mcap"),
        &config,
        &dir.path().join("mcap"),
        &["--image-topic", "/camera/image_raw/compressed"],
    );
    let folder = dir.path().join("folder/width.csv");
    assert_same_widths(&dir.path().join("ros1/width.csv"), &folder, 1e-9);
    assert_same_widths(&dir.path().join("mcap/width.csv"), &folder, 1e-9);
    assert_eq!(read_width(&dir.path().join("ros1/width.csv"))[0].time_s, 0.0);
}

#[test]
fn joint_topic_places_like_the_joint_log() {
    let dir = tempfile::tempdir().unwrap();
    let (frames, config) = folder(dir.path());
    let robot = std::fs::read_to_string(fixture("robot.toml")).unwrap();
    let bag_config = config_with(&config, "bag.toml", &robot);
    // The CSV log starts at its first sample, 0.1 s before the first frame.
    let folder_config =
        config_with(&config, "folder.toml", &format!("[joints]\nunit = \"deg\"\nclock_offset_s = 0.1\n\n{robot}"));
    measure_cmd(&frames, &folder_config, &dir.path().join("folder"))
        .arg("--joints")
        .arg(fixture("joints_deg.csv"))
        .arg("-q")
        .assert()
        .success();
    let expected = read_placement(&dir.path().join("folder/placement.csv"));
    assert!(expected.iter().filter(|r| r.valid == 1).count() >= 12, "the fixture's placement should mostly succeed");
    for (bag, name) in [("nit_mono16.bag", "ros1"), ("nit_png.mcap", "mcap")] {
        let out = dir.path().join(name);
        measure_bag(&fixture(bag), &bag_config, &out, &["--joint-topic", "/joint_states"]);
        let got = read_placement(&out.join("placement.csv"));
        assert_eq!(got.len(), expected.len(), "{bag}");
        for (g, e) in got.iter().zip(&expected) {
            assert_eq!((g.frame, g.valid, &g.reason), (e.frame, e.valid, &e.reason), "{bag} frame {}", g.frame);
            for (p, q) in [(g.x_mm, e.x_mm), (g.y_mm, e.y_mm), (g.tcp_x_mm, e.tcp_x_mm), (g.tcp_z_mm, e.tcp_z_mm)] {
                match (p, q) {
                    (Some(p), Some(q)) => assert!((p - q).abs() < 1e-6, "{bag} frame {}: {p} vs {q}", g.frame),
                    (p, q) => assert_eq!(p.is_some(), q.is_some(), "{bag} frame {}", g.frame),
                }
            }
        }
    }
}

/// `measure` on `input` fails; its stderr.
fn measure_fails(input: &Path, extra: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), &["--camera", "nit", "--frames", "1"]);
    let out = measure_cmd(input, &dir.path().join("config.toml"), &dir.path().join("out"))
        .args(extra)
        .timeout(Duration::from_secs(60))
        .assert()
        .failure();
    String::from_utf8_lossy(&out.get_output().stderr).into_owned()
}

#[test]
fn a_missing_topic_lists_the_topics_there_are() {
    let e = measure_fails(&fixture("nit_mono16.bag"), &["--image-topic", "/camera/nope"]);
    assert!(e.contains("/camera/nope") && e.contains("nit_mono16.bag"), "{e}");
    assert!(
        e.contains("/camera/image_raw [sensor_msgs/Image]") && e.contains("/joint_states [sensor_msgs/JointState]"),
        "{e}"
    );
    let e = measure_fails(&fixture("nit_png.mcap"), &["--image-topic", "/joint_states"]);
    assert!(e.contains("/joint_states is sensor_msgs/msg/JointState"), "{e}");
    // Three image topics and none named.
    let e = measure_fails(&fixture("encodings.mcap"), &[]);
    assert!(
        e.contains("3 image topics") && e.contains("/mono8") && e.contains("/bgr8") && e.contains("--image-topic"),
        "{e}"
    );
    let e = measure_fails(&fixture("nit_png.mcap"), &["--joint-topic", "/joints", "--robot", "kr90_r2900"]);
    assert!(e.contains("no topic /joints") && e.contains("/joint_states"), "{e}");
    // Re-timed frames would no longer share the joints' clock.
    let e = measure_fails(
        &fixture("nit_png.mcap"),
        &["--joint-topic", "/joint_states", "--robot", "kr90_r2900", "--fps", "55"],
    );
    assert!(e.contains("--fps with --joint-topic"), "{e}");
}

#[test]
fn encodings_mono8_bgr8_and_an_unsupported_one() {
    let e = measure_fails(&fixture("encodings.mcap"), &["--image-topic", "/bayer"]);
    assert!(e.contains("bayer_rggb8") && e.contains("not supported"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), &["--camera", "nit", "--frames", "1"]);
    let config = dir.path().join("config.toml");
    for topic in ["/mono8", "/bgr8"] {
        measure_bag(&fixture("encodings.mcap"), &config, &dir.path().join(&topic[1..]), &["--image-topic", topic]);
    }
    let (mono, bgr) = (read_width(&dir.path().join("mono8/width.csv")), read_width(&dir.path().join("bgr8/width.csv")));
    assert_eq!(mono.len(), 4);
    assert!(mono.iter().any(|r| r.valid == 1), "{mono:?}");
    for (m, b) in mono.iter().zip(&bgr) {
        assert_eq!((m.valid, m.width_mm, &m.reason), (b.valid, b.width_mm, &b.reason), "frame {}", m.frame);
    }
    // Zero stamps: the times are the log times, from the first frame's.
    assert_eq!(mono[0].time_s, 0.0);
    assert!((mono[1].time_s - 0.017631681).abs() < 1e-9, "{}", mono[1].time_s);
}

#[test]
fn truncated_files_are_errors_naming_the_file_never_a_hang_or_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), &["--camera", "nit", "--frames", "1"]);
    let config = dir.path().join("config.toml");
    for name in ["nit_mono16.bag", "nit_png.mcap"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        for k in 1..=10 {
            let cut = bytes.len() * k / 11 + k; // not on a record boundary by design
            let path = dir.path().join(format!("cut_{k}_{name}"));
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let out = measure_cmd(&path, &config, &dir.path().join(format!("out_{k}_{name}")))
                .arg("-q")
                .timeout(Duration::from_secs(60))
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(!stderr.contains("panicked"), "{name} cut at {cut}: {stderr}");
            assert!(out.status.code().is_some(), "{name} cut at {cut}: killed (timeout?)");
            if !out.status.success() {
                assert!(stderr.contains(&format!("cut_{k}_{name}")), "{name} cut at {cut}: {stderr}");
            }
            let inspect = beadscope().arg("inspect").arg(&path).timeout(Duration::from_secs(60)).output().unwrap();
            assert!(!String::from_utf8_lossy(&inspect.stderr).contains("panicked"), "inspect {name} cut at {cut}");
            assert!(inspect.status.code().is_some(), "inspect {name} cut at {cut}: killed (timeout?)");
        }
    }
}

#[test]
fn inspect_lists_topics_as_text_and_json() {
    let out = beadscope().arg("inspect").arg(fixture("nit_mono16.bag")).assert().success();
    let text = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
    assert!(text.contains("ros1 bag, 175 messages"), "{text}");
    assert!(
        text.contains("/camera/image_raw [sensor_msgs/Image]: 24 messages, 1702396800.002 s to 1702396800.420 s"),
        "{text}"
    );
    assert!(text.contains("/joint_states [sensor_msgs/JointState]: 151 messages, 1702396799.901 s"), "{text}");
    let out = beadscope().arg("inspect").arg("--json").arg(fixture("nit_png.mcap")).assert().success();
    let v: serde_json::Value = serde_json::from_slice(&out.get_output().stdout).unwrap();
    assert_eq!(v["kind"], "bag");
    assert_eq!(v["format"], "mcap");
    assert_eq!(v["messages"], 175);
    let topics = v["topics"].as_array().unwrap();
    let cam = topics.iter().find(|t| t["topic"] == "/camera/image_raw/compressed").unwrap();
    assert_eq!(cam["type"], "sensor_msgs/msg/CompressedImage");
    assert_eq!(cam["count"], 24);
    assert!((cam["start_s"].as_f64().unwrap() - 1702396800.0).abs() < 0.01, "{cam}");
}
