//! Property tests of every reader of user input and of decode-plus-pipeline: random bytes and
//! near-valid inputs (a valid table with one cell, row or byte changed) never panic, an error
//! names the file (and, for a cell that is not a number, its row and column), and the pipeline
//! on random frames gives readings within their ranges or a reason `width.csv` documents. The
//! same readers are fuzzed for longer by the targets in `fuzz/` (docs/reliability.md).

use std::io::Cursor;
use std::path::Path;

use beadscope::config::{Config, DEFAULT_CONFIG_TOML};
use beadscope::estimation::observations::read_observations_from;
use beadscope::estimation::wire::WireAngles;
use beadscope::io::source::folder::read_timestamps_from;
use beadscope::io::source::{bag, FrameData, FrameRef, InputKind, InputOptions};
use beadscope::kinematics::joints::{JointLog, JointParams, JointUnit};
use beadscope::kinematics::placement::Polyline;
use beadscope::layer::bead_geometry::MeasuredProfile;
use beadscope::quality::macrograph::read_macro_from;
use beadscope::vision::{FrameAnalysis, Pipeline, Reason};
use proptest::prelude::*;

/// The name every in-memory input is read under.
const SOURCE: &str = "property-input.csv";

/// Cases per property: enough to vary every mutation, few enough that each property runs in
/// well under two seconds in release.
const CASES: u32 = 256;

/// Every reader of a named-column table, run on `bytes`: the error's message, if any.
fn read_table(reader: Table, bytes: &[u8]) -> Result<(), String> {
    let path = Path::new(SOURCE);
    let cursor = || Cursor::new(bytes.to_vec());
    let err = |e: &dyn std::fmt::Display| e.to_string();
    match reader {
        Table::Macrograph => read_macro_from(cursor(), path).map(drop).map_err(|e| err(&e)),
        Table::PlannedPath => Polyline::read_csv_from(cursor(), path).map(drop).map_err(|e| err(&e)),
        Table::Observations => read_observations_from(cursor(), path).map(drop).map_err(|e| err(&e)),
        Table::WireAngles => WireAngles::from_reader(cursor(), path).map(drop).map_err(|e| err(&e)),
        Table::Profile => MeasuredProfile::read_csv_from(cursor(), path).map(drop).map_err(|e| err(&e)),
        Table::Timestamps => read_timestamps_from(bytes, path).map(drop).map_err(|e| err(&e)),
        Table::JointsPlain => {
            let params = JointParams { unit: Some(JointUnit::Deg), ..JointParams::default() };
            JointLog::from_reader(bytes, path, &params, 6).map(drop).map_err(|e| err(&e))
        }
        Table::JointsRostopic => {
            JointLog::from_reader(bytes, path, &JointParams::default(), 6).map(drop).map_err(|e| err(&e))
        }
    }
}

/// The table readers.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Table {
    Macrograph,
    PlannedPath,
    Observations,
    WireAngles,
    Profile,
    Timestamps,
    JointsPlain,
    JointsRostopic,
}

const TABLES: [Table; 8] = [
    Table::Macrograph,
    Table::PlannedPath,
    Table::Observations,
    Table::WireAngles,
    Table::Profile,
    Table::Timestamps,
    Table::JointsPlain,
    Table::JointsRostopic,
];

/// A valid table for `reader`: its header and rows of cells, and the columns whose cells must
/// be numbers (a non-number there is an error naming the row and the column).
fn valid(reader: Table) -> (Vec<&'static str>, Vec<Vec<String>>, Vec<usize>) {
    let rows = |n: usize, f: &dyn Fn(usize) -> Vec<String>| (0..n).map(f).collect::<Vec<_>>();
    let num = |v: f64| format!("{v}");
    match reader {
        Table::Macrograph => (
            vec!["section", "distance_mm", "width_mm"],
            rows(4, &|k| vec![format!("S{k}"), num(10.0 * k as f64 + 5.0), num(6.0 + 0.1 * k as f64)]),
            vec![1, 2],
        ),
        Table::PlannedPath => (
            vec!["x_mm", "y_mm", "z_mm"],
            rows(4, &|k| vec![num(25.0 * k as f64), num(k as f64), num(5.0)]),
            vec![0, 1, 2],
        ),
        Table::Observations => (
            vec!["t_s", "v_mm_s", "omega_rad_s", "z_x_mm", "z_y_mm", "z_theta_rad"],
            rows(4, &|k| {
                let t = 0.1 * k as f64;
                vec![num(t), num(5.0), num(0.01), num(0.5 * t), num(0.01), num(0.002)]
            }),
            vec![0, 1, 2, 3, 4, 5],
        ),
        Table::WireAngles => (
            vec!["time_s", "wire_angle_deg"],
            rows(4, &|k| vec![num(0.5 * k as f64), num(10.0 + k as f64)]),
            vec![0, 1],
        ),
        Table::Profile => (
            vec!["x_mm", "y_mm"],
            rows(7, &|k| {
                let x = k as f64 - 3.0;
                vec![num(x), num((9.0 - x * x).max(0.0) / 4.0)]
            }),
            vec![0, 1],
        ),
        Table::Timestamps => {
            (vec!["file", "time_s"], rows(4, &|k| vec![format!("f{k}.png"), num(0.02 * k as f64)]), vec![1])
        }
        // A bad joint cell is a frame's reason, not an error: no column is checked for its row.
        Table::JointsPlain => (
            vec!["time_s", "j1", "j2", "j3", "j4", "j5", "j6"],
            rows(5, &|k| {
                let t = 0.004 * k as f64;
                vec![num(t), num(10.0), num(-80.0), num(100.0), num(0.0), num(70.0 + k as f64), num(-20.0)]
            }),
            vec![],
        ),
        Table::JointsRostopic => {
            let mut header = vec!["%time", "field.header.seq", "field.header.stamp", "field.header.frame_id"];
            header.extend(["field.name0", "field.name1", "field.name2", "field.name3", "field.name4", "field.name5"]);
            header.extend([
                "field.position0",
                "field.position1",
                "field.position2",
                "field.position3",
                "field.position4",
                "field.position5",
            ]);
            let table = rows(5, &|k| {
                let ns = 1_702_396_800_000_000_000u64 + k as u64 * 4_000_000;
                let mut row = vec![ns.to_string(), k.to_string(), ns.to_string(), String::new()];
                row.extend((1..=6).map(|j| format!("joint_a{j}")));
                row.extend([num(0.17), num(-1.39), num(1.74), num(0.0), num(1.22 + 0.001 * k as f64), num(-0.35)]);
                row
            });
            (header, table, vec![])
        }
    }
}

fn csv_text(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&r.join(","));
        s.push('\n');
    }
    s
}

/// Texts that are not finite numbers.
const NOT_NUMBERS: [&str; 9] = ["abc", "nan", "NaN", "inf", "-inf", "1e400", "1,5", "--1", "0x10"];

/// One change to a valid table.
#[derive(Clone, Debug)]
enum Mutation {
    /// A number cell (row, column index into the checked columns) replaced by text that is not
    /// a finite number.
    NotANumber { row: usize, checked: usize, text: usize },
    /// Any cell replaced by arbitrary text.
    Cell { row: usize, col: usize, text: String },
    /// A row duplicated, dropped or cut short.
    Row { row: usize, op: u8 },
    /// The text cut after `at` bytes, or a byte overwritten there.
    Byte { at: usize, byte: Option<u8> },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0usize..8, 0usize..8, 0..NOT_NUMBERS.len()).prop_map(|(row, checked, text)| Mutation::NotANumber {
            row,
            checked,
            text
        }),
        (0usize..8, 0usize..20, "[ -~]{0,12}").prop_map(|(row, col, text)| Mutation::Cell { row, col, text }),
        (0usize..8, 0u8..3).prop_map(|(row, op)| Mutation::Row { row, op }),
        (0usize..2000, proptest::option::of(any::<u8>())).prop_map(|(at, byte)| Mutation::Byte { at, byte }),
    ]
}

/// `reader`'s valid table changed by `m`: its bytes, and for a cell made a non-number the
/// 1-based data row and the column the error must name.
fn mutate(reader: Table, m: &Mutation) -> (Vec<u8>, Option<(usize, &'static str)>) {
    let (header, mut rows, checked) = valid(reader);
    let n = rows.len();
    let mut expect = None;
    match m {
        Mutation::NotANumber { row, checked: c, text } => {
            if !checked.is_empty() {
                let (row, col) = (row % n, checked[c % checked.len()]);
                rows[row][col] = NOT_NUMBERS[*text].to_string();
                // A comma splits the cell in two: the row then has more fields than the header,
                // which the table refuses as a whole row.
                if !NOT_NUMBERS[*text].contains(',') {
                    // timestamps.csv has no header: its data rows start at 1 with the header's.
                    let data_row = if reader == Table::Timestamps { row + 2 } else { row + 1 };
                    expect = Some((data_row, header[col]));
                }
            }
        }
        Mutation::Cell { row, col, text } => {
            let row = row % n;
            let col = col % rows[row].len();
            rows[row][col] = text.clone();
        }
        Mutation::Row { row, op } => {
            let row = row % n;
            match op {
                0 => rows.insert(row, rows[row].clone()),
                1 => drop(rows.remove(row)),
                _ => rows[row].truncate(1),
            }
        }
        Mutation::Byte { .. } => {}
    }
    let mut bytes = csv_text(&header, &rows).into_bytes();
    if let Mutation::Byte { at, byte } = m {
        let at = at % (bytes.len() + 1);
        match byte {
            None => bytes.truncate(at),
            Some(b) if at < bytes.len() => bytes[at] = *b,
            Some(b) => bytes.push(*b),
        }
    }
    (bytes, expect)
}

#[test]
fn every_valid_table_is_read() {
    for reader in TABLES {
        let (header, rows, _) = valid(reader);
        let text = csv_text(&header, &rows);
        assert_eq!(read_table(reader, text.as_bytes()), Ok(()), "{reader:?}:\n{text}");
    }
}

#[test]
fn a_cell_that_is_no_number_is_named_by_row_and_column() {
    // The property below, for one case that must fail, so that it can.
    let (bytes, expect) = mutate(Table::WireAngles, &Mutation::NotANumber { row: 2, checked: 1, text: 0 });
    assert_eq!(expect, Some((3, "wire_angle_deg")));
    let e = read_table(Table::WireAngles, &bytes).unwrap_err();
    assert!(e.contains(SOURCE) && e.contains("row 3") && e.contains("wire_angle_deg") && e.contains("`abc`"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_and_errors_name_the_file(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        for reader in TABLES {
            if let Err(e) = read_table(reader, &bytes) {
                prop_assert!(e.contains(SOURCE), "{:?}: {}", reader, e);
            }
        }
    }

    #[test]
    fn random_text_never_panics_and_errors_name_the_file(text in "[-0-9a-z_.,\"\n eE+]{0,300}") {
        for reader in TABLES {
            if let Err(e) = read_table(reader, text.as_bytes()) {
                prop_assert!(e.contains(SOURCE), "{:?}: {}", reader, e);
            }
        }
    }

    #[test]
    fn near_valid_tables_never_panic_and_errors_name_the_file_and_row(m in mutation()) {
        for reader in TABLES {
            let (bytes, expect) = mutate(reader, &m);
            match (read_table(reader, &bytes), expect) {
                (Ok(()), Some((row, column))) => {
                    prop_assert!(false, "{:?}: row {} column {} is no number, yet the table was read", reader, row, column);
                }
                (Ok(()), None) => {}
                (Err(e), expect) => {
                    prop_assert!(e.contains(SOURCE), "{:?}: {}", reader, e);
                    if let Some((row, column)) = expect {
                        prop_assert!(e.contains(&format!("row {row}")) && e.contains(column), "{:?}: {} (expected row {} column {})", reader, e, row, column);
                    }
                }
            }
        }
    }

    #[test]
    fn configs_with_one_value_changed_never_panic_and_errors_name_the_file(
        line in 0usize..400,
        value in prop_oneof![Just("nan".to_string()), Just("-1".to_string()), Just("1e400".to_string()),
                             Just("\"x\"".to_string()), Just("[]".to_string()), Just("0".to_string()),
                             "[ -~]{0,10}"],
    ) {
        let lines: Vec<&str> = DEFAULT_CONFIG_TOML.lines().collect();
        let k = line % lines.len();
        let mut changed: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        if let Some((key, _)) = lines[k].split_once(" = ") {
            changed[k] = format!("{key} = {value}");
        } else {
            changed[k] = value.clone();
        }
        let path = Path::new("property-config.toml");
        match Config::parse(&changed.join("\n"), path) {
            Ok(c) => {
                match Config::parse(&c.to_toml(), path) {
                    Ok(again) => prop_assert_eq!(again, c),
                    Err(e) => prop_assert!(false, "a config read does not print back: {}", e),
                }
            }
            Err(e) => prop_assert!(e.to_string().contains("property-config.toml"), "{}", e),
        }
    }
}

/// The pipeline set up for a `w × h` frame: the default config, the ROI the whole frame, C0 its
/// centre, the measuring line across a vertical bead.
fn pipeline(w: u32, h: u32) -> Pipeline {
    let mut p = Config::default().pipeline_params();
    p.roi = beadscope::vision::roi::RoiParams { x: 0, y: 0, width: w, height: h };
    p.measure.c0_px = [f64::from(w) / 2.0, f64::from(h) / 2.0];
    p.measure.travel_direction_deg = 90.0;
    Pipeline::new(&p, w, h).unwrap()
}

/// The reasons the pipeline itself gives (the measurement filter's come later).
fn pipeline_reason(reason: &Reason) -> bool {
    !matches!(reason, Reason::Outlier | Reason::WarmUp | Reason::NewNormal)
}

/// Whether `a` is a reading the pipeline may give: finite widths not negative, no wider than
/// the ROI, the points inside it; or a reason whose code reads back.
fn in_range(pipeline: &Pipeline, a: &FrameAnalysis) -> Result<(), String> {
    let roi = pipeline.roi;
    match &a.outcome {
        Ok(m) => {
            let diagonal = f64::from(roi.width).hypot(f64::from(roi.height));
            if ![m.width_px, m.width_mm, m.width_u_px].iter().all(|v| v.is_finite() && *v >= 0.0) {
                return Err(format!("{m:?}"));
            }
            if m.width_px > diagonal + 1.0 {
                return Err(format!("width {} px in a ROI of diagonal {diagonal}", m.width_px));
            }
            for p in [m.p1, m.p2, m.center] {
                let inside = (-1.0..=f64::from(roi.width) + 1.0).contains(&(p.x - f64::from(roi.x)))
                    && (-1.0..=f64::from(roi.height) + 1.0).contains(&(p.y - f64::from(roi.y)));
                if !inside {
                    return Err(format!("point {p:?} outside the ROI {roi:?}"));
                }
            }
        }
        Err(reason) => {
            if Reason::from_code(&reason.code()).is_none() || !pipeline_reason(reason) {
                return Err(format!("reason {reason:?} (`{}`)", reason.code()));
            }
        }
    }
    match a.raw_level {
        Some(level) if !(0.0..=255.0).contains(&level) => Err(format!("raw level {level}")),
        _ => Ok(()),
    }
}

/// A frame with a bright vertical band (`left..left + width`) over a darker ground, plus noise.
fn band(w: u32, h: u32, left: u32, width: u32, ground: u8, bright: u8, noise: &[u8]) -> image::DynamicImage {
    let img = image::GrayImage::from_fn(w, h, |x, y| {
        let base = if (left..left + width).contains(&x) { bright } else { ground };
        let n = noise[((y * w + x) as usize) % noise.len()];
        image::Luma([base.saturating_add(n / 8)])
    });
    image::DynamicImage::ImageLuma8(img)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn the_pipeline_on_random_frames_stays_in_range(
        w in 8u32..80, h in 8u32..64, pixels in prop::collection::vec(any::<u8>(), 1..2048), sixteen in any::<bool>(),
    ) {
        let frame = if sixteen {
            let img = image::ImageBuffer::from_fn(w, h, |x, y| image::Luma([u16::from(pixels[((y * w + x) as usize) % pixels.len()]) * 257]));
            image::DynamicImage::ImageLuma16(img)
        } else {
            image::DynamicImage::ImageLuma8(image::GrayImage::from_fn(w, h, |x, y| image::Luma([pixels[((y * w + x) as usize) % pixels.len()]])))
        };
        let p = pipeline(w, h);
        let a = p.measure(&frame);
        prop_assert!(in_range(&p, &a).is_ok(), "{:?}", in_range(&p, &a));
    }

    #[test]
    fn the_pipeline_on_random_bands_stays_in_range(
        w in 16u32..96, h in 16u32..64, left in 0u32..60, width in 1u32..40, ground in 0u8..120, bright in 100u8..=255,
        noise in prop::collection::vec(any::<u8>(), 1..512), travel in -180.0f64..180.0,
    ) {
        let frame = band(w, h, left % w, width, ground, bright, &noise);
        let p = pipeline(w, h);
        for a in [p.measure(&frame), p.measure_along(&frame, travel.to_radians())] {
            prop_assert!(in_range(&p, &a).is_ok(), "{:?}", in_range(&p, &a));
        }
    }

    #[test]
    fn decoding_random_bytes_never_panics(head in 0usize..3, bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        // The magic bytes of png, tiff and jpeg first, so the decoders themselves are reached.
        let magic: &[u8] = [&b"\x89PNG\r\n\x1a\n"[..], b"II*\x00", b"\xff\xd8\xff"][head];
        let data: std::sync::Arc<[u8]> = [magic, &bytes].concat().into();
        let frame = FrameRef::new(0, "f.png".into(), 0.0, FrameData::Encoded(data));
        if let Ok(d) = frame.decode_within_budget() {
            let (w, h) = (d.image.width(), d.image.height());
            if w >= 8 && h >= 8 && u64::from(w) * u64::from(h) <= 1 << 16 {
                let p = pipeline(w, h);
                let a = p.measure(&d.image);
                prop_assert!(in_range(&p, &a).is_ok(), "{:?}", in_range(&p, &a));
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn bags_of_random_bytes_never_panic_and_errors_name_the_file(
        mcap in any::<bool>(), bytes in prop::collection::vec(any::<u8>(), 0..600),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let (kind, magic, name) = if mcap {
            (InputKind::Mcap, &b"\x89MCAP0\r\n"[..], "random.mcap")
        } else {
            (InputKind::Ros1Bag, &b"#ROSBAG V2.0\n"[..], "random.bag")
        };
        let path = dir.path().join(name);
        std::fs::write(&path, [magic, &bytes].concat()).unwrap();
        if let Err(e) = bag::inspect(&path, kind) {
            prop_assert!(e.to_string().contains(name), "{}", e);
        }
        if let Err(e) = bag::BagSource::open(&path, kind, &InputOptions::default()) {
            prop_assert!(e.to_string().contains(name), "{}", e);
        }
    }
}

#[test]
fn a_clear_band_is_measured_so_the_range_checks_see_readings() {
    // The properties above check readings only when there are some: a clean band must give one.
    let frame = band(64, 48, 24, 16, 30, 200, &[0]);
    let p = pipeline(64, 48);
    let a = p.measure(&frame);
    let m = a.outcome.as_ref().unwrap_or_else(|r| panic!("{r:?}"));
    assert!((m.width_px - 16.0).abs() < 2.0, "{m:?}");
    assert_eq!(in_range(&p, &a), Ok(()));
}

/// A band crossed obliquely by a measuring line that leaves the ROI before the band's far
/// edge: the refined edge meets the measuring line above the ROI, where it was not seen, so
/// the frame has no edge pair there rather than a reading beyond the ROI.
#[test]
fn no_width_is_read_where_the_measuring_line_has_left_the_roi() {
    let frame = band(67, 16, 29, 23, 0, 100, &[0]);
    let p = pipeline(67, 16);
    let a = p.measure_along(&frame, (-117.43f64).to_radians());
    assert!(in_range(&p, &a).is_ok(), "{:?}", in_range(&p, &a));
    assert_eq!(a.outcome.err(), Some(Reason::NoEdgePair));
}
