//! A `[[sensor.fault]]` that would do nothing is refused with a located error (file, line,
//! column, field, accepted values) instead of running as if the scenario had no fault.

use ultrapose_sim::Scenario;

/// A 20 s user installation on a line, with the fault table `fault` appended.
fn scenario(fault: &str) -> String {
    format!(
        "name = \"fault-check\"\nduration_s = 20.0\nseed = 1\n\n\
         [robot]\nmodel = \"puma600\"\n\n\
         [trajectory]\nkind = \"line\"\nfrom_m = [0.5, 0.149, 0.0]\nto_m = [0.6, 0.149, 0.0]\n\
         start_time_s = 1.0\nduration_s = 5.0\n\n\
         [sensor]\nkind = \"ultrasound\"\n\
         microphones_m = [[1.5, 0.149, 0.0], [0.5, 1.149, 0.0], [0.5, 0.149, 1.0], [-0.3, -0.5, 0.8]]\n\
         references_m = [[0.5, 0.149, 0.3]]\n\n\
         [[sensor.fault]]\n{fault}"
    )
}

fn error_of(fault: &str) -> String {
    let text = scenario(fault);
    let no_files = |name: &str| Err(format!("{name}: no files in this test"));
    match Scenario::from_toml_str(&text, "f.toml", &no_files) {
        Ok(_) => panic!("accepted a fault that does nothing: {fault}"),
        Err(e) => e.to_string(),
    }
}

/// The line of the fault table's `key` in the scenario (1-based).
fn line_of(fault: &str, key: &str) -> usize {
    let text = scenario(fault);
    text.lines()
        .position(|l| l.starts_with(&format!("{key} =")) && text.contains("[[sensor.fault]]"))
        .map(|i| i + 1)
        .filter(|&i| i > text.lines().position(|l| l == "[[sensor.fault]]").unwrap())
        .expect("key in the fault table")
}

#[test]
fn a_blocked_fault_with_no_microphones_is_refused() {
    let fault = "kind = \"blocked\"\nmicrophones = []\nfrom_s = 2.0\nto_s = 4.0\n";
    let line = line_of(fault, "microphones");
    assert_eq!(
        error_of(fault),
        format!(
            "f.toml:{line}:15: sensor.fault[0].microphones: an empty list blocks nothing; \
             accepted: a list of microphones, 1 to 4"
        )
    );
}

#[test]
fn a_key_of_another_kind_is_refused_with_the_keys_of_this_kind() {
    let cases = [
        (
            "kind = \"dropout\"\nmicrophone = 1\nfrom_s = 2.0\nto_s = 4.0\ndelta_c = 3.0\n",
            "delta_c",
            "kind = \"dropout\" takes no delta_c (it would do nothing); accepted: kind, \
             microphone, microphones, from_s, to_s",
        ),
        (
            "kind = \"reference-loss\"\nmicrophone = 2\nfrom_s = 2.0\nto_s = 4.0\n",
            "microphone",
            "kind = \"reference-loss\" takes no microphone (it would do nothing); accepted: \
             kind, from_s, to_s",
        ),
        (
            "kind = \"temperature-step\"\nat_s = 3.0\ndelta_c = 2.0\nto_s = 9.0\n",
            "to_s",
            "kind = \"temperature-step\" takes no to_s (it would do nothing); accepted: kind, \
             at_s, delta_c",
        ),
        (
            "kind = \"multipath\"\nmicrophone = 1\nfrom_s = 2.0\nto_s = 4.0\nextra_tof_s = 3e-4\nperiods = 2\n",
            "periods",
            "kind = \"multipath\" takes no periods (it would do nothing); accepted: kind, \
             microphone, microphones, from_s, to_s, extra_tof_s",
        ),
    ];
    for (fault, key, message) in cases {
        let line = line_of(fault, key);
        let column = key.len() + 4;
        assert_eq!(
            error_of(fault),
            format!("f.toml:{line}:{column}: sensor.fault[0].{key}: {message}"),
            "{fault}"
        );
    }
}

#[test]
fn a_fault_of_size_zero_is_refused() {
    let cases = [
        (
            "kind = \"temperature-step\"\nat_s = 3.0\ndelta_c = 0.0\n",
            "delta_c",
            "0 K changes nothing; accepted: a value other than 0",
        ),
        (
            "kind = \"temperature-drift\"\nfrom_s = 3.0\nto_s = 5.0\nrate_c_per_s = 0.0\n",
            "rate_c_per_s",
            "0 K/s changes nothing; accepted: a value other than 0",
        ),
        (
            "kind = \"multipath\"\nmicrophone = 1\nfrom_s = 2.0\nto_s = 4.0\nextra_tof_s = 0.0\n",
            "extra_tof_s",
            "0 s changes nothing; accepted: a value other than 0",
        ),
        (
            "kind = \"carrier-slip\"\nmicrophone = 1\nfrom_s = 2.0\nto_s = 4.0\nperiods = 0\n",
            "periods",
            "0 periods changes nothing; accepted: -100 to 100 periods, not 0",
        ),
    ];
    for (fault, key, message) in cases {
        let line = line_of(fault, key);
        let column = key.len() + 4;
        assert_eq!(
            error_of(fault),
            format!("f.toml:{line}:{column}: sensor.fault[0].{key}: {message}"),
            "{fault}"
        );
    }
}

/// The same faults with a size, and keys of their own kind, are accepted.
#[test]
fn faults_that_act_are_accepted() {
    let no_files = |name: &str| Err(format!("{name}: no files in this test"));
    for fault in [
        "kind = \"blocked\"\nmicrophones = [2, 3]\nfrom_s = 2.0\nto_s = 4.0\n",
        "kind = \"dropout\"\nmicrophones = [1]\nfrom_s = 2.0\nto_s = 4.0\n",
        "kind = \"temperature-step\"\nat_s = 3.0\ndelta_c = -2.0\n",
        "kind = \"carrier-slip\"\nmicrophone = 1\nfrom_s = 2.0\nto_s = 4.0\nperiods = -1\n",
        "kind = \"reference-loss\"\nfrom_s = 2.0\nto_s = 4.0\n",
    ] {
        let text = scenario(fault);
        if let Err(e) = Scenario::from_toml_str(&text, "f.toml", &no_files) {
            panic!("{fault}: {e}");
        }
    }
}
