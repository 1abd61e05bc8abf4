//! `[spec]`, `defects.csv` and `check` through the binary, on robot depositions with planted
//! defects (`synth --path line --defect …`): each planted defect gives its row, within 1 mm of
//! travel of where the truth leaves the spec, and a clean deposition gives none; `check` exits
//! 0 on the clean one, 1 on each defective one, 3 when the outputs are incomplete, 2 without a
//! spec.

use std::path::{Path, PathBuf};

use beadscope::recording::defects::{DefectKind, DefectRow};

use crate::util::beadscope;

/// The deposition's frame rate: 10 mm/s of travel gives a frame every 0.4 mm.
const FPS: &str = "25";
/// The tolerance of a segment's ends against the truth's, mm of travel.
const END_TOLERANCE_MM: f64 = 1.0;

/// The truth of `synth --path`: what the spec is judged on.
#[derive(serde::Deserialize)]
struct Truth {
    tcp_x_mm: f64,
    tcp_y_mm: f64,
    measurable: u8,
    deviation_mm: f64,
    width_mm: f64,
}

/// One planted condition: the `--defect`, the spec to judge it by, and which truth frames are
/// out of that spec.
struct Case {
    name: &'static str,
    defect: Option<&'static str>,
    spec: &'static str,
    kind: Option<DefectKind>,
    out_of_spec: fn(&Truth) -> bool,
}

const BAND: &str = "width_nominal_mm = 6.5\nwidth_tolerance_mm = 0.4\nmin_length_mm = 1.0\n";

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "clean",
            defect: None,
            spec: "width_nominal_mm = 6.5\nwidth_tolerance_mm = 0.4\nmax_width_rate = 0.3\nmax_deviation_mm = 0.8\nmin_valid_share = 0.9\nmin_length_mm = 1.0\n",
            kind: None,
            out_of_spec: |_| false,
        },
        Case {
            name: "narrow",
            defect: Some("narrow:22:34:0.8"),
            spec: BAND,
            kind: Some(DefectKind::TooNarrow),
            out_of_spec: |t| t.width_mm < 6.1,
        },
        Case {
            name: "wide",
            defect: Some("wide:22:34:0.8"),
            spec: BAND,
            kind: Some(DefectKind::TooWide),
            out_of_spec: |t| t.width_mm > 6.9,
        },
        Case {
            name: "wander",
            defect: Some("wander:22:34:1.2"),
            spec: "max_deviation_mm = 0.8\nmin_length_mm = 1.0\n",
            kind: Some(DefectKind::OffPath),
            out_of_spec: |t| t.deviation_mm.abs() > 0.8,
        },
        Case {
            name: "fumes",
            defect: Some("fumes:24:30"),
            spec: "min_valid_share = 0.5\nmin_length_mm = 1.0\n",
            kind: Some(DefectKind::Unmeasured),
            out_of_spec: |t| t.measurable == 0,
        },
    ]
}

/// Renders and measures every case, in parallel; each case's folder.
fn measured(root: &Path) -> Vec<PathBuf> {
    let cases = cases();
    std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .iter()
            .map(|case| {
                let dir = root.join(case.name);
                s.spawn(move || {
                    let mut synth = beadscope();
                    synth.arg("synth").arg(&dir).args(["--path", "line", "--path-fps", FPS]);
                    if let Some(d) = case.defect {
                        synth.args(["--defect", d]);
                    }
                    synth.assert().success();
                    let config = dir.join("config.toml");
                    let text = std::fs::read_to_string(&config).unwrap() + "\n[spec]\n" + case.spec;
                    std::fs::write(&config, text).unwrap();
                    beadscope()
                        .arg("measure")
                        .arg(dir.join("frames"))
                        .arg("--config")
                        .arg(&config)
                        .arg("--joints")
                        .arg(dir.join("joints.csv"))
                        .arg("--path")
                        .arg(dir.join("path.csv"))
                        .arg("--out")
                        .arg(dir.join("out"))
                        .arg("-q")
                        .assert()
                        .success();
                    dir
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

fn read<T: serde::de::DeserializeOwned>(path: &Path) -> Vec<T> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    r.deserialize().map(|row| row.unwrap()).collect()
}

/// Where the truth leaves the spec, as `(start_mm, end_mm)` of travel from the bead's first
/// valid frame (the origin of `defects.csv`), over the frames the bead is judged on (from the
/// first valid frame to the last one).
fn truth_segment(dir: &Path, out_of_spec: fn(&Truth) -> bool) -> (f64, f64) {
    let truth: Vec<Truth> = read(&dir.join("truth.csv"));
    let width: Vec<beadscope::recording::WidthRow> = read(&dir.join("out/width.csv"));
    let first = width.iter().position(|r| r.valid == 1).unwrap();
    let last = width.iter().rposition(|r| r.valid == 1).unwrap();
    let mut s = 0.0;
    let mut segment: Option<(f64, f64)> = None;
    let mut seen_measurable = false;
    for i in first..=last {
        if i > first {
            s += (truth[i].tcp_x_mm - truth[i - 1].tcp_x_mm).hypot(truth[i].tcp_y_mm - truth[i - 1].tcp_y_mm);
        }
        // Until C0 sees 8 mm of bead the truth calls a frame unmeasurable: not a gap.
        seen_measurable |= truth[i].measurable == 1;
        if seen_measurable && out_of_spec(&truth[i]) {
            segment = Some(segment.map_or((s, s), |(a, _)| (a, s)));
        }
    }
    segment.unwrap_or_else(|| panic!("{}: the truth never leaves the spec", dir.display()))
}

#[test]
fn planted_defects_are_found_where_they_lie_and_a_clean_bead_has_none() {
    let root = tempfile::tempdir().unwrap();
    let dirs = measured(root.path());
    for (case, dir) in cases().iter().zip(&dirs) {
        let out = dir.join("out");
        let defects: Vec<DefectRow> = read(&out.join("defects.csv"));
        let check = beadscope().arg("check").arg(&out).assert();
        let code = check.get_output().status.code();
        let Some(kind) = case.kind else {
            assert!(defects.is_empty(), "{}: {defects:?}", case.name);
            assert_eq!(code, Some(0), "{}: check on the clean deposition", case.name);
            let stdout = String::from_utf8_lossy(&check.get_output().stdout).to_string();
            assert!(stdout.contains("bead 1: in spec") && stdout.contains("layer (1 bead): in spec"), "{stdout}");
            continue;
        };
        assert_eq!(code, Some(1), "{}: check on a defective deposition", case.name);
        assert_eq!(defects.len(), 1, "{}: one segment, of the planted kind: {defects:?}", case.name);
        let d = &defects[0];
        assert_eq!(d.kind, kind, "{}", case.name);
        let (start, end) = truth_segment(dir, case.out_of_spec);
        let (found_start, found_end) = (d.start_mm.unwrap(), d.end_mm.unwrap());
        eprintln!(
            "{}: {} found {found_start:.2}–{found_end:.2} mm, truth {start:.2}–{end:.2} mm (worst {:?} at {:?})",
            case.name,
            kind.code(),
            d.worst,
            (d.worst_x_mm, d.worst_y_mm)
        );
        assert!(
            (found_start - start).abs() <= END_TOLERANCE_MM && (found_end - end).abs() <= END_TOLERANCE_MM,
            "{}: found {found_start:.2}–{found_end:.2} mm, the truth leaves the spec over {start:.2}–{end:.2} mm",
            case.name
        );
        if kind != DefectKind::Unmeasured {
            assert!(d.worst_x_mm.is_some() && d.worst_z_mm.is_some(), "{}: where on the part: {d:?}", case.name);
        } else {
            assert_eq!(d.reason.as_deref().map(|r| r == "obscured" || r == "no_edge_pair"), Some(true), "{d:?}");
        }
        // --json says the same, and a run's spec is in its manifest.
        let json = beadscope().arg("check").arg(&out).arg("--json").assert().code(1);
        let v: serde_json::Value = serde_json::from_slice(&json.get_output().stdout).unwrap();
        assert_eq!(v["in_spec"], false);
        assert_eq!(v["defects_by_kind"][kind.code()], 1);
        let run: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        assert_eq!(run["summary"]["spec"]["in_spec"], false);
    }
    // Judged by another spec the clean run fails: a band that its 6.5 mm does not meet.
    let clean_out = dirs[0].join("out");
    let strict = root.path().join("strict.toml");
    std::fs::write(&strict, "[spec]\nwidth_nominal_mm = 7.5\nwidth_tolerance_mm = 0.2\n").unwrap();
    let narrow = beadscope().arg("check").arg(&clean_out).arg("--spec").arg(&strict).assert().code(1);
    assert!(String::from_utf8_lossy(&narrow.get_output().stdout).contains("too_narrow"));
}

#[test]
fn check_says_when_it_cannot_judge() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("rec");
    crate::util::synth(&dir, &["--frames", "40", "--seed", "4"]);
    let out = dir.join("out");
    crate::util::measure(&dir, &["-q"]).success();
    // No spec in the run's config: nothing to check (2), naming the keys.
    let none = beadscope().arg("check").arg(&out).assert().code(2);
    assert!(String::from_utf8_lossy(&none.get_output().stderr).contains("width_nominal_mm"));
    // A spec on the deviation, but the run has no placement: incomplete (3).
    let spec = root.path().join("dev.toml");
    std::fs::write(&spec, "[spec]\nmax_deviation_mm = 0.5\n").unwrap();
    let unplaced = beadscope().arg("check").arg(&out).arg("--spec").arg(&spec).assert().code(3);
    assert!(String::from_utf8_lossy(&unplaced.get_output().stderr).contains("spec.max_deviation_mm"));
    // A width.csv changed since the run: incomplete (3), naming it.
    let band = root.path().join("band.toml");
    std::fs::write(&band, "[spec]\nwidth_nominal_mm = 6.5\nwidth_tolerance_mm = 2.0\n").unwrap();
    beadscope().arg("check").arg(&out).arg("--spec").arg(&band).assert().code(0);
    let width = out.join("width.csv");
    let text = std::fs::read_to_string(&width).unwrap();
    std::fs::write(&width, text.replacen("\n", "\n\n", 1)).unwrap();
    let changed = beadscope().arg("check").arg(&out).arg("--spec").arg(&band).assert().code(3);
    assert!(String::from_utf8_lossy(&changed.get_output().stderr).contains("width.csv"));
    // A folder that holds no run: incomplete; a typo in the spec file: 2 naming the key.
    let empty = root.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    beadscope().arg("check").arg(&empty).arg("--spec").arg(&band).assert().code(3);
    std::fs::write(&band, "[spec]\nwidth_nominal = 6.5\n").unwrap();
    let typo = beadscope().arg("check").arg(&out).arg("--spec").arg(&band).assert().code(2);
    assert!(String::from_utf8_lossy(&typo.get_output().stderr).contains("width_nominal_mm"));
}
