//! Accuracy on synthetic recordings against the generator's truth, with the config `synth`
//! writes (defaults everywhere else). The accuracy targets: median |width error|
//! ≤ 0.5 px, 95th percentile ≤ 1.5 px, valid on ≥ 98 % of measurable frames, ≥ 90 % of
//! short-circuit flashes rejected.

use beadscope::synth::evaluate::compare;

use super::util::{read_truth, read_width, synth_and_measure};

fn check(camera: &str, frames: &str, seed: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let out = synth_and_measure(
        tmp.path(),
        &["--camera", camera, "--frames", frames, "--seed", seed, "--saturation-rate", "0.1"],
    );
    let rows = read_width(&out.join("width.csv"));
    let truth = read_truth(&tmp.path().join("truth.csv"));
    let r = compare(&rows, &truth);
    let label = format!("{camera} seed {seed}: {r:?}");
    assert!(r.unmeasurable > 0, "{label}: no flashes rendered, the rejection check would be empty");
    assert!(r.median_abs_error_px <= 0.5, "{label}");
    assert!(r.p95_abs_error_px <= 1.5, "{label}");
    assert!(r.valid_share() >= 0.98, "{label}");
    assert!(r.rejected_share() >= 0.9, "{label}");
}

/// Xiris (1280×1024, 8-bit), 160 frames at 55 frames/s, seed 1, 10 % short-circuit flashes;
/// the module's thresholds.
#[test]
fn xiris_recording_meets_the_accuracy_targets() {
    check("xiris", "160", "1");
}

/// As [`xiris_recording_meets_the_accuracy_targets`] with seed 2: the targets hold on more
/// than one lucky draw of the noise.
#[test]
fn xiris_second_seed_meets_the_accuracy_targets() {
    check("xiris", "160", "2");
}

/// NIT (128×128, 14-bit), 400 frames at 55 frames/s, seed 3, 10 % short-circuit flashes; the
/// module's thresholds.
#[test]
fn nit_recording_meets_the_accuracy_targets() {
    check("nit", "400", "3");
}
