//! Fuzz target: the scenario loader (`Scenario::from_toml_str`) on arbitrary text. It must
//! never panic: every problem is an error naming the line, column and field.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ultrapose_sim::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let load = |name: &str| -> Result<String, String> {
            // Waypoint files named by the scenario: a small valid one, or nothing.
            if name.ends_with(".csv") {
                Ok("t_s,x_m,y_m,z_m\n0,0.5,0.149,0\n1,0.5,0.149,0.1\n".into())
            } else {
                Err(format!("{name}: not found"))
            }
        };
        let _ = Scenario::from_toml_str(text, "fuzz.toml", &load);
    }
});
