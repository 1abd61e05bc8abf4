//! `Config::parse` on arbitrary text: no panic; an error names the file; a config that parses
//! prints (`to_toml`) to text that parses back to the same config.
#![no_main]

use std::path::Path;

use beadscope::config::Config;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = Path::new("fuzz-config.toml");
    match Config::parse(text, path) {
        Ok(config) => {
            let _ = config.pipeline_params();
            let printed = config.to_toml();
            let again =
                Config::parse(&printed, path).unwrap_or_else(|e| panic!("printed config refused: {e}\n{printed}"));
            assert_eq!(again, config, "printed config parses to another config:\n{printed}");
        }
        Err(e) => beadscope_fuzz::assert_names(&e, path),
    }
});
