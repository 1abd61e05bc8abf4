//! Bad input through the binary: each case asserts no panic or abort, the documented exit code
//! (0 all good, 1 some frames or items failed, 2 usage or config error before any work), a
//! message naming the file, row, column or key, and one width.csv row per frame file.

use std::path::Path;

use crate::util::{beadscope, read_width};

const FRAMES: usize = 6;

/// A 64×64 frame with a bright vertical band (the bead) around u = 32.
fn frame() -> image::GrayImage {
    image::GrayImage::from_fn(64, 64, |x, _| image::Luma([if (24..40).contains(&x) { 200 } else { 30 }]))
}

const CONFIG: &str = "[camera]\nfocal_length_mm = 32.0\npixel_size_um = 50.0\ndistance_mm = 285.0\n\
[roi]\nx = 0\ny = 0\nwidth = 64\nheight = 64\n\
[measure]\nc0_px = [32.0, 32.0]\ntravel_direction_deg = 90.0\nmax_saturated_fraction = 0.2\n\
[gaussian]\nkernel_size = 5\nsigma_px = 1.0\n\
[canny]\nlow_threshold = 50.0\nhigh_threshold = 150.0\n\
[hough]\nrho_resolution_px = 1.0\ntheta_resolution_deg = 0.5\n\
[lines]\nmerge_theta_deg = 3.0\n\
[width]\nmin_width_px = 3.0\nmax_width_px = 0.0\nmin_support = 0.5\n\
[layer]\narc_on_level = 25.0\nmin_speed_mm_s = 0.0\nmax_heading_off_deg = 60.0\n";

/// A recording folder: `frames/` with six frames, `config.toml`.
fn recording() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("frames")).unwrap();
    for i in 0..FRAMES {
        frame().save(dir.path().join(format!("frames/f{i:02}.png"))).unwrap();
    }
    std::fs::write(dir.path().join("config.toml"), CONFIG).unwrap();
    dir
}

/// A plain joint log (degrees) of a still pose, `time_s` from `t0` every `dt` for `n` samples.
fn joints(t0: f64, dt: f64, n: usize) -> String {
    let mut s = String::from("time_s,a1,a2,a3,a4,a5,a6\n");
    for k in 0..n {
        s.push_str(&format!("{},0,-90,90,0,45,0\n", t0 + k as f64 * dt));
    }
    s
}

/// What a case expects.
struct Expect {
    code: i32,
    says: &'static str,
    /// width.csv rows (one per frame file), when the run measures.
    rows: Option<usize>,
}

fn run(name: &str, dir: &Path, args: &[String], expect: &Expect) {
    let out = beadscope().args(args).current_dir(dir).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let code = out.status.code().unwrap_or(-1);
    assert!(!stderr.contains("panicked") && code != 101 && code != 134, "{name}: panic or abort ({code}): {stderr}");
    assert_eq!(code, expect.code, "{name}: exit code; stdout {stdout}; stderr {stderr}");
    let text = format!("{stdout}{stderr}");
    assert!(text.contains(expect.says), "{name}: says {:?}? {text}", expect.says);
    if let Some(rows) = expect.rows {
        let width = read_width(&dir.join("out/width.csv"));
        assert_eq!(width.len(), rows, "{name}: rows");
    }
}

fn measure_args(extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> =
        ["measure", "frames", "--config", "config.toml", "--out", "out"].iter().map(|s| s.to_string()).collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn expect(code: i32, says: &'static str, rows: Option<usize>) -> Expect {
    Expect { code, says, rows }
}

/// Replaces `key = …` in `[table]` of the test config.
fn config_with(table: &str, key: &str, value: &str) -> String {
    let mut out = String::new();
    let mut in_table = false;
    let mut done = false;
    for line in CONFIG.lines() {
        if line.starts_with('[') {
            in_table = line == format!("[{table}]");
        }
        if in_table && !done && line.split('=').next().unwrap().trim() == key {
            out.push_str(&format!("{key} = {value}\n"));
            done = true;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !done {
        out.push_str(&format!("[{table}]\n{key} = {value}\n"));
    }
    out
}

#[test]
fn config_values_are_refused_under_their_own_key() {
    let cases: &[(&str, &str, &str)] = &[
        ("hough", "rho_resolution_px", "1e-6"),
        ("hough", "theta_resolution_deg", "1e-9"),
        ("canny", "high_threshold", "nan"),
        ("canny", "low_threshold", "inf"),
        ("width", "max_width_px", "nan"),
        ("width", "min_width_px", "inf"),
        ("lines", "merge_theta_deg", "nan"),
        ("layer", "min_speed_mm_s", "nan"),
        ("layer", "max_heading_off_deg", "nan"),
        ("width", "min_support", "nan"),
        ("measure", "travel_direction_deg", "1e308"),
        ("layer", "arc_on_level", "1e9"),
        ("gaussian", "kernel_size", "99"),
        ("gaussian", "sigma_px", "-1.0"),
        ("camera", "distance_mm", "inf"),
        ("camera", "focal_length_mm", "0.0"),
        ("filter", "queue_size", "0"),
        ("joints", "max_gap_s", "nan"),
        ("placement", "velocity_window_s", "-1.0"),
        ("ekf", "stick_out_mm", "1e308"),
        ("subpixel", "search_px", "1e6"),
        ("measure", "max_saturated_fraction", "2.0"),
    ];
    let dir = recording();
    for (table, key, value) in cases {
        std::fs::write(dir.path().join("bad.toml"), config_with(table, key, value)).unwrap();
        let mut args = measure_args(&[]);
        args[3] = "bad.toml".into();
        let name = format!("{table}.{key} = {value}");
        let says: &'static str = Box::leak(format!("`{table}.{key}`").into_boxed_str());
        run(&name, dir.path(), &args, &expect(2, says, None));
    }
    // min above max, and typos with their nearest key.
    let text = config_with("width", "max_width_px", "10.0").replace("min_width_px = 3.0", "min_width_px = 20.0");
    std::fs::write(dir.path().join("bad.toml"), text).unwrap();
    let mut args = measure_args(&[]);
    args[3] = "bad.toml".into();
    run("min over max width", dir.path(), &args, &expect(2, "`width.min_width_px`", None));
    for (typo, suggestion) in [
        ("kernel_size = 5", "did you mean `kernel_size`?"),
        ("[gaussian]", "did you mean `gaussian`?"),
        ("min_support = 0.5", "did you mean `min_support`?"),
    ] {
        let wrong = typo
            .replace("kernel_size", "kernel_sise")
            .replace("[gaussian]", "[gausian]")
            .replace("min_support", "min_suport");
        std::fs::write(dir.path().join("bad.toml"), CONFIG.replace(typo, &wrong)).unwrap();
        run(&wrong, dir.path(), &args, &expect(2, suggestion, None));
    }
}

#[test]
fn bad_frames_keep_their_rows() {
    use std::os::unix::ffi::OsStrExt;
    type Setup = fn(&Path);
    let cases: &[(&str, Setup, Expect)] = &[
        ("good", |_| {}, expect(0, "6 frames", Some(FRAMES))),
        (
            "corrupt png",
            |f| std::fs::write(f.join("f10.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap(),
            expect(1, "could not be read", Some(FRAMES + 1)),
        ),
        (
            "empty png",
            |f| std::fs::write(f.join("f10.png"), b"").unwrap(),
            expect(1, "could not be read", Some(FRAMES + 1)),
        ),
        (
            "other size",
            |f| image::GrayImage::new(32, 48).save(f.join("f10.png")).unwrap(),
            expect(1, "size_mismatch", Some(FRAMES + 1)),
        ),
        (
            "huge header",
            |f| std::fs::write(f.join("f10.png"), huge_png(100_000, 100_000)).unwrap(),
            expect(1, "size_mismatch", Some(FRAMES + 1)),
        ),
        (
            "declared 23000²",
            |f| std::fs::write(f.join("f10.png"), huge_png(23_000, 23_000)).unwrap(),
            expect(1, "size_mismatch", Some(FRAMES + 1)),
        ),
        (
            "dangling link",
            |f| std::os::unix::fs::symlink(f.join("gone.png"), f.join("f10.png")).unwrap(),
            expect(1, "could not be read", Some(FRAMES + 1)),
        ),
        (
            "link loop",
            |f| std::os::unix::fs::symlink(f.join("f10.png"), f.join("f10.png")).unwrap(),
            expect(1, "could not be read", Some(FRAMES + 1)),
        ),
        (
            "non-UTF-8 name",
            |f| frame().save(f.join(std::ffi::OsStr::from_bytes(b"f10_\xff.png"))).unwrap(),
            expect(0, "7 frames", Some(FRAMES + 1)),
        ),
        (
            "a folder named like a frame",
            |f| std::fs::create_dir(f.join("f10.png")).unwrap(),
            expect(0, "6 frames", Some(FRAMES)),
        ),
        (
            "timestamps backwards",
            |f| std::fs::write(f.join("timestamps.csv"), timestamps(&[0.0, 0.1, 0.2, 0.15, 0.3, 0.4])).unwrap(),
            expect(2, "timestamps.csv, row 4", None),
        ),
        (
            "timestamps all equal",
            |f| std::fs::write(f.join("timestamps.csv"), timestamps(&[0.5; 6])).unwrap(),
            expect(2, "timestamps.csv, row 2", None),
        ),
        (
            "timestamps 1e308",
            |f| std::fs::write(f.join("timestamps.csv"), timestamps(&[0.0, 0.1, 1e308, 0.3, 0.4, 0.5])).unwrap(),
            expect(2, "timestamps.csv, row 3", None),
        ),
        (
            "timestamps nan first",
            |f| std::fs::write(f.join("timestamps.csv"), timestamps(&[f64::NAN, 0.1, 0.2, 0.3, 0.4, 0.5])).unwrap(),
            expect(2, "timestamps.csv, row 1", None),
        ),
        (
            "timestamps missing frame",
            |f| std::fs::write(f.join("timestamps.csv"), "f00.png,0.0\n").unwrap(),
            expect(2, "has no time for frame f01.png", None),
        ),
        (
            "timestamps text",
            |f| {
                std::fs::write(
                    f.join("timestamps.csv"),
                    timestamps(&[0.0, 0.1, 0.2, 0.3, 0.4, 0.5]).replace("0.3", "soon"),
                )
                .unwrap()
            },
            expect(2, "timestamps.csv, row 4", None),
        ),
    ];
    for (name, setup, expect) in cases {
        let dir = recording();
        setup(&dir.path().join("frames"));
        run(name, dir.path(), &measure_args(&[]), expect);
    }
    // A folder of nothing but a non-UTF-8 frame is not empty; an empty one is.
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("frames")).unwrap();
    std::fs::write(dir.path().join("config.toml"), CONFIG).unwrap();
    run("empty folder", dir.path(), &measure_args(&[]), &expect(2, "holds no .png", None));
    frame().save(dir.path().join("frames").join(std::ffi::OsStr::from_bytes(b"\xfe.png"))).unwrap();
    run("only a non-UTF-8 frame", dir.path(), &measure_args(&[]), &expect(0, "1 frames", Some(1)));
}

/// `file,time_s` rows for the six frames.
fn timestamps(times: &[f64]) -> String {
    times.iter().enumerate().map(|(i, t)| format!("f{i:02}.png,{t}\n")).collect()
}

/// A PNG whose header declares `w`×`h` gray pixels, with one tiny (truncated) data chunk.
fn huge_png(w: u32, h: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc32(&body).to_be_bytes());
    }
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &[0x78, 0x9c, 0x03, 0x00]);
    chunk(&mut out, b"IEND", &[]);
    out
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

#[test]
fn joint_logs_say_what_is_wrong() {
    let robot = ["--robot", "kr90_r2700", "--joint-unit", "deg", "--joints", "j.csv"];
    let cases: &[(&str, String, Expect)] = &[
        ("a column before the joints", joints(0.0, 0.01, 20).replace("time_s,", "time_s,seq,"), expect(2, "seq", None)),
        ("a joint at 1e308", joints(0.0, 0.01, 20).replacen(",45,", ",1e308,", 3), expect(2, "outside ±3600", None)),
        ("no time column", joints(0.0, 0.01, 20).replace("time_s", "t"), expect(2, "j.csv", None)),
        ("too few joints", "time_s,a1,a2\n0,1,2\n".to_string(), expect(2, "j.csv", None)),
        ("no good sample", "time_s,a1,a2,a3,a4,a5,a6\nx,1,2,3,4,5,6\n".to_string(), expect(2, "j.csv", None)),
        ("a third of the recording", joints(0.0, 0.01, 4), expect(0, "joints_outside_log", Some(FRAMES))),
        ("milliseconds", joints(0.0, 18.0, 6), expect(0, "looks like milliseconds", Some(FRAMES))),
        (
            "a sample written twice",
            {
                let j = joints(0.0, 0.01, 20);
                let dup = j.lines().nth(3).unwrap().to_string();
                j.replacen(&format!("{dup}\n"), &format!("{dup}\n{dup}\n"), 1)
            },
            expect(0, "written twice", Some(FRAMES)),
        ),
    ];
    for (name, log, expect) in cases {
        let dir = recording();
        std::fs::write(dir.path().join("j.csv"), log).unwrap();
        run(name, dir.path(), &measure_args(&robot), expect);
    }
    // The EKF's wire angles and the planned path, beside a good log.
    let ekf = ["--robot", "kr90_r2700", "--joint-unit", "deg", "--joints", "j.csv", "--ekf", "--wire-angle", "w.csv"];
    for (name, wire, expect) in [
        ("wire angle 1e308", "time_s,wire_angle_deg\n0,1\n0.05,1e308\n0.1,2\n", expect(2, "wire_angle_deg", None)),
        ("wire angle nan", "time_s,wire_angle_deg\n0,1\n0.05,nan\n0.1,2\n", expect(2, "w.csv", None)),
        ("wire angle backwards", "time_s,wire_angle_deg\n0,1\n0.05,2\n0.01,2\n", expect(2, "row 3", None)),
        ("wire angle columns", "t,angle\n0,1\n", expect(2, "time_s,wire_angle_deg", None)),
    ] {
        let dir = recording();
        std::fs::write(dir.path().join("j.csv"), joints(0.0, 0.01, 20)).unwrap();
        std::fs::write(dir.path().join("w.csv"), wire).unwrap();
        run(name, dir.path(), &measure_args(&ekf), &expect);
    }
    let path = ["--robot", "kr90_r2700", "--joint-unit", "deg", "--joints", "j.csv", "--path", "p.csv"];
    for (name, p) in [("path nan", "x_mm,y_mm\n0,0\nnan,1\n"), ("path text", "x_mm,y_mm\n0,0\nfar,1\n")] {
        let dir = recording();
        std::fs::write(dir.path().join("j.csv"), joints(0.0, 0.01, 20)).unwrap();
        std::fs::write(dir.path().join("p.csv"), p).unwrap();
        run(name, dir.path(), &measure_args(&path), &expect(2, "p.csv", None));
    }
}

#[test]
fn ekf_and_macrograph_tables_name_the_row() {
    let obs_head = "t_s,v_mm_s,omega_rad_s,z_x_mm,z_y_mm,z_theta_rad\n";
    let good_rows = "0,0,0,0,0,0\n0.1,10,0,1,0,0\n0.2,10,0,2,0,0\n";
    let cases: &[(&str, String, Expect)] = &[
        ("good", format!("{obs_head}{good_rows}"), expect(0, "", None)),
        (
            "v 1e308",
            format!("{obs_head}0,0,0,0,0,0\n0.1,1e308,0,,,\n0.2,10,0,2,0,0\n"),
            expect(2, "row 2, column v_mm_s", None),
        ),
        ("v nan", format!("{obs_head}0,0,0,0,0,0\n0.1,nan,0,,,\n"), expect(2, "row 2, column v_mm_s", None)),
        ("z 1e300", format!("{obs_head}0,0,0,0,0,0\n0.1,10,0,1e300,0,0\n"), expect(2, "row 2, column z_x_mm", None)),
        (
            "time backwards",
            format!("{obs_head}0,0,0,0,0,0\n0.1,10,0,1,0,0\n0.05,10,0,1,0,0\n"),
            expect(2, "row 3", None),
        ),
        ("missing column", "t_s,v_mm_s\n0,0\n".to_string(), expect(2, "missing column", None)),
        ("first row incomplete", format!("{obs_head}0,0,0,,,\n"), expect(2, "row 1", None)),
    ];
    for (name, obs, expect) in cases {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("obs.csv"), obs).unwrap();
        let args: Vec<String> =
            ["ekf", "--input", "obs.csv", "--out", "est.csv"].iter().map(|s| s.to_string()).collect();
        run(name, dir.path(), &args, expect);
        if expect.code == 0 {
            let est = std::fs::read_to_string(dir.path().join("est.csv")).unwrap();
            assert!(!est.to_lowercase().contains("nan"), "{name}: {est}");
        }
    }

    let dir = recording();
    run("measure for compare", dir.path(), &measure_args(&[]), &expect(0, "6 frames", Some(FRAMES)));
    let compare = |m: &str, e: Expect, name: &str| {
        std::fs::write(dir.path().join("macro.csv"), m).unwrap();
        let args: Vec<String> =
            ["compare", "--width", "out/width.csv", "--macro", "macro.csv", "--travel-speed-mm-s", "10"]
                .iter()
                .map(|s| s.to_string())
                .collect();
        run(name, dir.path(), &args, &e);
    };
    compare("section,width_mm,time_s\nA,5,0.05\n", expect(0, "wrote", None), "cut inside");
    compare("section,width_mm,time_s\nA,5,0.05\nB,5,10\n", expect(1, "cut B is not matched", None), "cut after");
    compare("section,width_mm,time_s\nA,5,-1\n", expect(1, "cut A is not matched", None), "cut before");
    compare("section,width_mm,time_s\nA,1e308,0.05\n", expect(2, "row 1, column width_mm", None), "width 1e308");
    compare("section,width_mm,time_s\nA,nan,0.05\n", expect(2, "macro.csv", None), "width nan");
    compare("section,width_mm\nA,5\n", expect(2, "time_s or a distance_mm", None), "no position");
    compare("section,time_s\nA,5\n", expect(2, "section,width_mm", None), "no width");
    compare("section,width_mm,time_s,distance_mm\nA,5,,\n", expect(2, "row 1", None), "cut without position");
    compare("section,width_mm,distance_mm\nA,5,1e300\n", expect(2, "distance_mm", None), "distance 1e300");
}

#[test]
fn usage_errors_exit_2() {
    let dir = recording();
    for (name, args) in [
        ("unknown flag", vec!["measure", "frames", "--config", "config.toml", "--out", "out", "--bogus"]),
        ("missing config", vec!["measure", "frames", "--config", "nope.toml", "--out", "out"]),
        ("missing input", vec!["measure", "nowhere", "--config", "config.toml", "--out", "out"]),
        ("fps zero", vec!["measure", "frames", "--config", "config.toml", "--out", "out", "--fps", "0"]),
    ] {
        let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        let says = match name {
            "unknown flag" => "--bogus",
            "missing config" => "nope.toml",
            "missing input" => "nowhere",
            _ => "--fps",
        };
        run(name, dir.path(), &args, &expect(2, says, None));
    }
}
