//! `beadscope check`: a run's outputs judged against a spec, a verdict per bead and for the
//! layer, and the exit code a CI job or a cell's script stops on.

use std::path::{Path, PathBuf};

use beadscope::config::spec::SpecParams;
use beadscope::io::sink::set::Manifest;
use beadscope::recording::defects::{judge_files, DefectRow, SpecFindings, Verdict};

/// Arguments of `beadscope check`.
#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// The folder `beadscope measure --out` wrote.
    #[arg(value_name = "OUT")]
    pub out: PathBuf,
    /// A TOML file with a `[spec]` table (a config file will do); without it, the spec of the
    /// config the run used (recorded in its run.json).
    #[arg(long, value_name = "S.toml")]
    pub spec: Option<PathBuf>,
    /// Print the verdict as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The run's outputs cannot be judged: not a complete set, a file changed since, or missing
/// what the spec checks (exit 3).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Incomplete(pub String);

/// Judges the run in `args.out`; `Status::SomeFailed` (exit 1) when it is out of spec.
pub fn run(args: &CheckArgs) -> anyhow::Result<super::Status> {
    let out = &args.out;
    anyhow::ensure!(out.is_dir(), "{}: no such output folder", out.display());
    // The spec first: a bad spec file is a usage error whatever the outputs.
    let given = args.spec.as_deref().map(SpecParams::load).transpose()?;
    let manifest = Manifest::open(out).map_err(|e| Incomplete(format!("{e} (an unfinished or interrupted run?)")))?;
    let spec = match given {
        Some(spec) => spec,
        None => run_spec(&manifest, out)?,
    };
    anyhow::ensure!(
        !spec.is_empty(),
        "nothing to check: {} (keys: {})",
        args.spec.as_deref().map_or_else(
            || "the run's config has no [spec] table; give --spec S.toml".to_string(),
            |p| format!("the [spec] table of {} names no key", p.display())
        ),
        beadscope::config::spec::KEYS.join(", ")
    );
    let trusted = |name: &str| manifest.trusted(out, name).map_err(|e| Incomplete(e.to_string()));
    let width = trusted("width.csv")?
        .ok_or_else(|| Incomplete(format!("{}: the run's set holds no width.csv", out.display())))?;
    let placement = trusted("placement.csv")?;
    let findings = judge_files(&width, placement.as_deref(), spec)?;
    if findings.beads.is_empty() {
        return Err(Incomplete(format!("{}: width.csv holds no bead to judge", width.display())).into());
    }
    if !findings.unchecked.is_empty() {
        return Err(Incomplete(format!(
            "{}: the outputs lack what the spec checks: {} (they need placement.csv: measure --joints)",
            out.display(),
            findings.unchecked.iter().map(|k| format!("spec.{k}")).collect::<Vec<_>>().join(", ")
        ))
        .into());
    }
    if args.json {
        println!("{}", verdict_json(out, &spec, &findings));
    } else {
        print_verdict(out, &findings);
    }
    Ok(if findings.in_spec() { super::Status::AllGood } else { super::Status::SomeFailed })
}

/// The spec the run's config held, from its manifest.
fn run_spec(manifest: &Manifest, out: &Path) -> anyhow::Result<SpecParams> {
    SpecParams::from_options(&manifest.options).ok_or_else(|| {
        Incomplete(format!("{}: run.json's spec.* options do not read back", out.join("run.json").display())).into()
    })
}

/// `check --json`: the verdict, the layer's and each bead's, and every defect row.
fn verdict_json(out: &Path, spec: &SpecParams, f: &SpecFindings) -> serde_json::Value {
    let mut json = f.to_json();
    if let Some(object) = json.as_object_mut() {
        object.insert("out".into(), serde_json::json!(out.display().to_string()));
        object.insert("spec".into(), serde_json::json!(spec));
        object.insert("defect_rows".into(), serde_json::json!(f.defects));
        object.insert("layer".into(), serde_json::json!({ "beads": f.beads.len(), "in_spec": f.in_spec() }));
    }
    json
}

fn print_verdict(out: &Path, f: &SpecFindings) {
    println!("{}:", out.display());
    for b in &f.beads {
        let share = b.valid_share.map_or("no valid frame".to_string(), |s| format!("{:.1} % valid", 100.0 * s));
        let defects: Vec<String> = b.defects.iter().map(|(k, n)| format!("{} {n}", k.code())).collect();
        let what = if defects.is_empty() { String::new() } else { format!(": {}", defects.join(", ")) };
        let verdict = if b.in_spec { "in spec" } else { "OUT OF SPEC" };
        println!("  bead {}: {verdict} ({share}, {} frames){what}", b.bead, b.frames);
    }
    for d in &f.defects {
        println!("    {}", describe(d));
    }
    let verdict = if f.in_spec() { "in spec" } else { "OUT OF SPEC" };
    let bad = f.beads.iter().filter(|b| !b.in_spec).count();
    let out = if bad > 0 { format!(", {} out", beads(bad)) } else { String::new() };
    println!("layer ({}): {verdict}{out}", beads(f.beads.len()));
}

/// The verdict in one line: in spec, or how many beads and defects of each kind are not.
pub(super) fn verdict_line(findings: &SpecFindings) -> String {
    let kinds: Vec<String> = findings.by_kind().iter().map(|(k, n)| format!("{k} {n}")).collect();
    let bad = findings.beads.iter().filter(|b| !b.in_spec).count();
    match findings.verdict() {
        Verdict::InSpec => format!("spec: in spec ({}, no defect)", beads(findings.beads.len())),
        Verdict::NotJudged => {
            let keys: Vec<String> = findings.unchecked.iter().map(|k| format!("spec.{k}")).collect();
            format!("spec: not judged: {} need placement (--joints)", keys.join(", "))
        }
        Verdict::OutOfSpec => format!(
            "spec: OUT OF SPEC: {} of {}, {} defects{}",
            bad,
            beads(findings.beads.len()),
            findings.defects.len(),
            if kinds.is_empty() { String::new() } else { format!(" ({})", kinds.join(", ")) }
        ),
    }
}

/// `1 bead`, `3 beads`.
pub(super) fn beads(n: usize) -> String {
    format!("{n} bead{}", if n == 1 { "" } else { "s" })
}

/// One line of a defect: bead, kind, where and how bad.
fn describe(d: &DefectRow) -> String {
    let span = match (d.start_mm, d.end_mm) {
        (Some(a), Some(b)) => format!("{a:.1}–{b:.1} mm"),
        _ => format!("frames {}–{}", d.start_frame, d.end_frame),
    };
    let worst = match (d.worst, d.limit) {
        (Some(w), Some(l)) => {
            format!(", worst {w:.3} (limit {l:.3}) at frame {}", d.worst_frame.unwrap_or(d.start_frame))
        }
        _ => d.reason.as_ref().map(|r| format!(", mostly {r}")).unwrap_or_default(),
    };
    let place = match (d.worst_x_mm, d.worst_y_mm, d.worst_z_mm) {
        (Some(x), Some(y), Some(z)) => format!(" [{x:.1}, {y:.1}, {z:.1}] mm"),
        _ => String::new(),
    };
    format!(
        "bead {} {}: {span} ({:.2}–{:.2} s, {} frames){worst}{place}",
        d.bead,
        d.kind.code(),
        d.start_s,
        d.end_s,
        d.frames
    )
}
