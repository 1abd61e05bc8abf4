//! Golden output: width.csv of a small NIT recording, regenerated on purpose with
//! `REGENERATE=1 cargo test golden`. A missing golden file fails.
//!
//! Tolerance: every numeric column within 1e-6 of the golden value (platform float
//! differences), every other column identical.

use super::util::{read_width, root, synth_and_measure};

#[test]
fn nit_recording_matches_golden_width_csv() {
    let tmp = tempfile::tempdir().unwrap();
    let out = synth_and_measure(
        tmp.path(),
        &["--camera", "nit", "--frames", "40", "--seed", "7", "--saturation-rate", "0.1"],
    );
    let golden = root().join("fixtures/golden/nit_seed7_width.csv");
    if std::env::var_os("REGENERATE").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        std::fs::copy(out.join("width.csv"), &golden).unwrap();
    }
    assert!(golden.exists(), "missing golden file {}; create it with REGENERATE=1", golden.display());
    let got = read_width(&out.join("width.csv"));
    let want = read_width(&golden);
    assert_eq!(got.len(), want.len());
    let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() < 1e-6,
        (None, None) => true,
        _ => false,
    };
    for (g, w) in got.iter().zip(&want) {
        assert!(
            g.frame == w.frame
                && g.file == w.file
                && g.valid == w.valid
                && g.reason == w.reason
                && (g.time_s - w.time_s).abs() < 1e-9
                && close(g.width_px, w.width_px)
                && close(g.width_mm, w.width_mm)
                && close(g.center_u, w.center_u)
                && close(g.center_v, w.center_v)
                && close(g.width_filtered_mm, w.width_filtered_mm),
            "frame {} differs from the golden file:\n got {g:?}\nwant {w:?}",
            g.frame
        );
    }
}
