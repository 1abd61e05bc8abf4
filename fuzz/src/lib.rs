//! Helpers shared by the fuzz targets: a scratch file per process for the readers that take a
//! path, and the checks every target makes of an error or a result.

use std::path::{Path, PathBuf};

/// The name every in-memory input is read under, so that errors can be checked for it.
pub const SOURCE: &str = "fuzz-input.csv";

/// `bytes` written to this process's scratch file `name` (one file per name and process,
/// rewritten on every call), and its path.
///
/// # Panics
/// When the temporary folder cannot be written: the harness cannot run.
pub fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("beadscope-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temporary folder");
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("scratch file");
    path
}

/// Panics unless `err`'s message names `path` (its file name is enough): a reader's error
/// must say which file it is about.
pub fn assert_names(err: &dyn std::fmt::Display, path: &Path) {
    let text = err.to_string();
    let name = path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    assert!(text.contains(&name), "error does not name {name}: {text}");
}

/// A reader over a copy of `data` (the table readers take `'static` readers).
pub fn reader(data: &[u8]) -> std::io::Cursor<Vec<u8>> {
    std::io::Cursor::new(data.to_vec())
}

/// A joint log's parameters picked by one byte (unit, names `{prefix}1…`, time zero) and the
/// robot's joint count (1 to 6), so that one input reaches every branch of the readers.
pub fn joint_params(byte: u8, prefix: &str) -> (beadscope::kinematics::joints::JointParams, usize) {
    use beadscope::kinematics::joints::{JointParams, JointUnit, TimeZero};
    // Bits 0–4: the joint count and the unit; bit 5 is the targets' (header written or not).
    let low = byte & 0x1f;
    let dof = 1 + usize::from(low % 6);
    let unit = match (low / 6) % 3 {
        0 => None,
        1 => Some(JointUnit::Deg),
        _ => Some(JointUnit::Rad),
    };
    let names = if byte & 0x40 != 0 { (1..=dof).map(|k| format!("{prefix}{k}")).collect() } else { Vec::new() };
    let time_zero = if byte & 0x80 != 0 { TimeZero::Absolute } else { TimeZero::FirstSample };
    let params = JointParams { unit, names, time_zero, clock_offset_s: 0.25, ..JointParams::default() };
    (params, dof)
}

/// Reads `body` as a joint log with the parameters `byte` picks (joint names `{prefix}1…`
/// when it picks names), and asks a parsed log for its
/// joints at and between its samples: no panic, every error names the file, and every
/// interpolated joint is finite.
pub fn joint_log(byte: u8, prefix: &str, body: &[u8]) {
    use beadscope::kinematics::joints::JointLog;
    let (params, dof) = joint_params(byte, prefix);
    let path = Path::new(SOURCE);
    let log = match JointLog::from_reader(body, path, &params, dof) {
        Ok(log) => log,
        Err(e) => return assert_names(&e, path),
    };
    assert_eq!(log.dof(), dof);
    let times: Vec<f64> = log
        .samples()
        .map(|(t, q)| {
            assert_eq!(q.len(), dof);
            assert!(t.is_finite() && q.iter().all(|v| v.is_finite()), "sample at {t}: {q:?}");
            t
        })
        .collect();
    assert!(!times.is_empty(), "a log without samples was accepted");
    let (first, last) = log.frame_time_span_s();
    let _ = log.warnings(first, last, 1);
    for pair in times.windows(2).take(64) {
        for t in [pair[0], 0.5 * (pair[0] + pair[1])] {
            if let Ok(q) = log.at(log.frame_time(t)) {
                assert!(q.len() == dof && q.iter().all(|v| v.is_finite()), "joints at {t}: {q:?}");
            }
        }
    }
    for t in [f64::NAN, f64::INFINITY, -1e300, first - 1.0, last + 1.0] {
        let _ = log.at(t);
    }
}

/// Pixels the fuzz targets let one frame declare before decoding it (4 Mpx): the decode
/// budget itself is 512 MiB, and decoding that much on every input would leave no time for
/// anything else. A frame declaring more is still opened and sized, not decoded.
pub const MAX_PIXELS: u64 = 1 << 22;

/// Whether `frame`'s header declares at most [`MAX_PIXELS`].
pub fn small_enough(frame: &beadscope::io::source::FrameRef) -> bool {
    frame.dimensions().is_ok_and(|(w, h)| u64::from(w) * u64::from(h) <= MAX_PIXELS)
}

/// `data` as a bag of `kind` (written to this process's scratch file): its catalog
/// (`inspect`), every frame of its image topic pulled and decoded, and its joint topic read as
/// a joint log. No panic; every error names the file.
pub fn bag(kind: beadscope::io::source::InputKind, file_name: &str, data: &[u8]) {
    use beadscope::io::source::{bag, FrameSource, InputOptions};
    use beadscope::kinematics::joints::JointParams;
    let path = scratch(file_name, data);
    if let Err(e) = bag::inspect(&path, kind) {
        assert_names(&e, &path);
    }
    let options = InputOptions::default();
    match bag::BagSource::open(&path, kind, &options) {
        Ok(mut source) => {
            let (w, h) = source.frame_size();
            assert!(w > 0 && h > 0, "frame size {w}×{h}");
            // Every message is at least a few bytes, so the frames are bounded by the input.
            let mut pulled = 0usize;
            loop {
                match source.next_batch(16) {
                    Ok(batch) if batch.is_empty() => break,
                    Ok(batch) => {
                        for frame in batch {
                            pulled += 1;
                            assert!(pulled <= data.len(), "more frames than bytes");
                            if small_enough(&frame) {
                                let _ = frame.decode_within_budget();
                            }
                        }
                    }
                    Err(e) => {
                        assert_names(&e, &path);
                        break;
                    }
                }
            }
        }
        Err(e) => assert_names(&e, &path),
    }
    let chain = ["joint_a1", "joint_a2", "joint_a3", "joint_a4", "joint_a5", "joint_a6"];
    match bag::joint_log(&path, kind, &options, "/joint_states", &JointParams::default(), &chain) {
        Ok(log) => assert!(log.samples().all(|(t, q)| t.is_finite() && q.iter().all(|v| v.is_finite()))),
        Err(e) => assert_names(&e, &path),
    }
}

/// Panics unless `analysis` is one the pipeline may give: a measurement finite and not
/// negative, no wider than the ROI's diagonal, its points inside the ROI (a pixel of slack
/// for the sub-pixel refinement); a reason whose `width.csv` code reads back.
pub fn check_analysis(pipeline: &beadscope::vision::Pipeline, analysis: &beadscope::vision::FrameAnalysis) {
    use beadscope::vision::Reason;
    let roi = pipeline.roi;
    match &analysis.outcome {
        Ok(m) => {
            let diagonal = f64::from(roi.width).hypot(f64::from(roi.height));
            for v in [m.width_px, m.width_mm, m.width_u_px] {
                assert!(v.is_finite() && v >= 0.0, "{m:?}");
            }
            assert!(m.width_px <= diagonal + 1.0, "width {} px in a ROI of diagonal {diagonal} px", m.width_px);
            for p in [m.p1, m.p2, m.center] {
                let inside = p.x >= f64::from(roi.x) - 1.0
                    && p.y >= f64::from(roi.y) - 1.0
                    && p.x <= f64::from(roi.x + roi.width) + 1.0
                    && p.y <= f64::from(roi.y + roi.height) + 1.0;
                assert!(inside, "point {p:?} outside the ROI {roi:?}");
            }
        }
        Err(reason) => {
            let code = reason.code();
            assert!(Reason::from_code(&code).is_some(), "reason {reason:?} writes `{code}`, which no reason reads");
        }
    }
    if let Some(level) = analysis.raw_level {
        assert!((0.0..=255.0).contains(&level), "raw level {level}");
    }
}
