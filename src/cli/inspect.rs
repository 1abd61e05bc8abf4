//! `beadscope inspect`.

use beadscope::io::source::{inspect, InputOptions};

use super::InspectArgs;

/// Prints what the input holds, as text or JSON.
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
    let info = inspect(&args.input, &InputOptions::default())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        print!("{info}");
    }
    Ok(())
}
