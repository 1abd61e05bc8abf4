//! The edge lands on the bead's toe across the family of edge profiles `synth` renders:
//! brightness across the bead from the flat dome to a half-round cap (`--edge-rounding` 0,
//! 0.5, 1), edge blur σ 0.5, 1.5 and 3 px, image lag 0 and 30 %. Constant 6.5 mm beads, no
//! flashes, short recordings.
//!
//! Targets: at the Xiris' 0.0554 mm/px every profile's |median signed width error| ≤ 0.15 px;
//! on the NIT's 128×128 frames at 0.445 mm/px the median |width error| ≤ 0.1 mm.

use beadscope::synth::evaluate::compare;

use super::util::{read_truth, read_width, synth_and_measure};

/// Frames of each Xiris recording (a few seconds each in release).
const XIRIS_FRAMES: &str = "6";
/// Frames of each NIT recording.
const NIT_FRAMES: &str = "60";

/// The report of one recording of `camera` with the edge profile `rounding`, `blur`, `lag`.
fn measure(
    camera: &str,
    frames: &str,
    rounding: &str,
    blur: &str,
    lag: &str,
) -> beadscope::synth::evaluate::AccuracyReport {
    let tmp = tempfile::tempdir().unwrap();
    let out = synth_and_measure(
        tmp.path(),
        &[
            "--camera",
            camera,
            "--frames",
            frames,
            "--step-width-mm",
            "6.5",
            "--saturation-rate",
            "0",
            "--edge-rounding",
            rounding,
            "--edge-blur-px",
            blur,
            "--image-lag",
            lag,
        ],
    );
    let rows = read_width(&out.join("width.csv"));
    let truth = read_truth(&tmp.path().join("truth.csv"));
    compare(&rows, &truth)
}

/// Every rounding and lag at one Xiris blur: |median signed error| ≤ 0.15 px, and at least
/// half the frames valid (the median is of valid frames).
fn xiris_at_blur(blur: &str) {
    for rounding in ["0", "0.5", "1"] {
        for lag in ["0", "0.3"] {
            let r = measure("xiris", XIRIS_FRAMES, rounding, blur, lag);
            let label = format!("rounding {rounding}, blur {blur} px, lag {lag}: {r:?}");
            assert!(r.valid_share() >= 0.5, "{label}");
            assert!(r.median_error_px.abs() <= 0.15, "{label}");
        }
    }
}

#[test]
fn xiris_edges_sit_on_the_toe_at_a_sharp_edge() {
    xiris_at_blur("0.5");
}

#[test]
fn xiris_edges_sit_on_the_toe_at_a_soft_edge() {
    xiris_at_blur("1.5");
}

#[test]
fn xiris_edges_sit_on_the_toe_at_a_very_soft_edge() {
    xiris_at_blur("3");
}

/// NIT-like frames (0.445 mm/px): median |width error| ≤ 0.1 mm for the flat and the
/// half-rounded bead, sharp and soft, with and without lag.
#[test]
fn nit_edges_are_within_a_tenth_of_a_millimetre() {
    let mm_per_px = 0.445;
    for rounding in ["0", "0.5"] {
        for blur in ["0.6", "1.5"] {
            for lag in ["0", "0.3"] {
                let r = measure("nit", NIT_FRAMES, rounding, blur, lag);
                let label = format!("rounding {rounding}, blur {blur} px, lag {lag}: {r:?}");
                assert!(r.valid_share() >= 0.9, "{label}");
                assert!(r.median_abs_error_px * mm_per_px <= 0.1, "{label}");
            }
        }
    }
}
