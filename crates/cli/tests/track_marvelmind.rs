//! `ultrapose track --format marvelmind` end to end: a Marvelmind hedgehog's byte stream
//! (built here from the protocol's layout, with garbage, other datagrams and a corrupted one
//! in between) gives, sample for sample, the output of the same readings written as a
//! `distance_m` CSV file; and read live from a pseudo-terminal that goes away and comes back
//! (`--reconnect`), the same output again.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use ultrapose_ingest::csv::{write_csv_record, write_distance_csv_header};
use ultrapose_ingest::marvelmind::{
    CODE_BEACON_POSITIONS_CM, CODE_BEACON_POSITIONS_MM, CODE_RAW_DISTANCES,
    beacon_positions_payload, raw_distances_payload, write_datagram,
};

/// The stationary beacons (the microphones), mm, with their addresses.
const BEACONS: [(u8, [i32; 3]); 4] = [
    (2, [0, 0, 2000]),
    (3, [3000, 0, 2000]),
    (4, [0, 3000, 2500]),
    (5, [3000, 3000, 1500]),
];
/// The sound speed the device assumed: 23 degC by (1.4), m/s.
fn speed() -> f64 {
    331.4 * (1.0f64 + 23.0 / 273.0).sqrt()
}
const SAMPLES: u32 = 60;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_ultrapose")
}

fn dir(name: &str) -> common::TempDir {
    common::TempDir::new(&format!("mm-{name}"))
}

/// MICS.toml with the beacons as microphones `B<address>`, in the device's air (23 degC)
/// and without hardware delay (the device's distances are already corrected for it).
fn write_mics(d: &Path) {
    let mut mics = String::from("temperature_c = 23.0\nhardware_delay_s = 0.0\ntof_std_s = 3e-6\n");
    for (a, p) in BEACONS {
        mics += &format!(
            "[[microphone]]\nname = \"B{a}\"\nposition_m = [{}, {}, {}]\n",
            f64::from(p[0]) / 1000.0,
            f64::from(p[1]) / 1000.0,
            f64::from(p[2]) / 1000.0
        );
    }
    std::fs::write(d.join("mics.toml"), mics).unwrap();
}

/// Sample `k`: time (ms) and the distances (mm) from the hedgehog on a 20 cm circle at
/// 0.5 m height to the beacons.
fn sample(k: u32) -> (u32, [(u8, u32); 4]) {
    let t = 0.05 * f64::from(k);
    let w = 2.0 * std::f64::consts::PI * 0.1;
    let p = [1.5 + 0.2 * (w * t).cos(), 1.5 + 0.2 * (w * t).sin(), 0.5];
    let d = BEACONS.map(|(a, b)| {
        let s: f64 = (0..3)
            .map(|i| (p[i] - f64::from(b[i]) / 1000.0).powi(2))
            .sum();
        (a, (s.sqrt() * 1000.0).round() as u32)
    });
    (5000 + 50 * k, d)
}

/// The device's stream of `samples`: beacon positions, then one raw distances datagram per
/// sample, with garbage, another data code and a corrupted copy in between.
fn stream(samples: std::ops::Range<u32>) -> Vec<u8> {
    let mut s = b"\x00\x13 boot \xff\xff".to_vec();
    write_datagram(
        &mut s,
        CODE_BEACON_POSITIONS_MM,
        &beacon_positions_payload(&BEACONS),
    );
    for k in samples {
        let (ms, d) = sample(k);
        let payload = raw_distances_payload(9, &d, ms);
        if k % 7 == 3 {
            let start = s.len();
            write_datagram(&mut s, CODE_RAW_DISTANCES, &payload);
            s[start + 9] ^= 0x40; // corrupted: dropped by its CRC
            s.extend_from_slice(b"\xff\x47");
        }
        write_datagram(&mut s, CODE_RAW_DISTANCES, &payload);
        if k % 5 == 0 {
            write_datagram(&mut s, 0x0011, &[0u8; 22]);
        }
    }
    s
}

/// The same readings as a `distance_m` CSV file.
fn write_csv(path: &Path) {
    let mut out = Vec::new();
    let names: Vec<String> = BEACONS.iter().map(|(a, _)| format!("B{a}")).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    write_distance_csv_header(&mut out, speed(), &names, false).unwrap();
    for k in 0..SAMPLES {
        let (ms, d) = sample(k);
        let values: Vec<Option<f64>> = d
            .iter()
            .map(|(_, mm)| Some(f64::from(*mm) / 1000.0))
            .collect();
        write_csv_record(&mut out, f64::from(ms) / 1000.0, "H9", &values, None).unwrap();
    }
    std::fs::write(path, out).unwrap();
}

fn track(d: &Path, extra: &[&str]) -> Output {
    let mut c = Command::new(bin());
    c.arg("track")
        .arg("--mics")
        .arg(d.join("mics.toml"))
        .args(["--sample-period-s", "0.05"])
        .args(extra);
    c.output().unwrap()
}

/// The output lines, each without its `line` (where the sample is in the input: a line
/// of the CSV file, a datagram of the stream), which is all that may differ.
fn ok_lines(o: &Output) -> Vec<String> {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            assert!(v.as_object_mut().unwrap().remove("line").is_some(), "{l}");
            v.to_string()
        })
        .collect()
}

#[test]
fn a_marvelmind_stream_tracks_as_its_distance_csv() {
    let d = dir("file");
    write_mics(&d);
    std::fs::write(d.join("run.bin"), stream(0..SAMPLES)).unwrap();
    write_csv(&d.join("run.csv"));
    let speed = format!("{:?}", speed());
    let from_stream = ok_lines(&track(
        &d,
        &[
            "--input",
            d.join("run.bin").to_str().unwrap(),
            "--format",
            "marvelmind",
            "--assumed-speed-m-s",
            &speed,
        ],
    ));
    let from_csv = ok_lines(&track(
        &d,
        &["--input", d.join("run.csv").to_str().unwrap()],
    ));
    assert_eq!(from_stream.len(), SAMPLES as usize);
    assert_eq!(from_stream, from_csv);
    // The device's temperature gives the same speed by (1.4), to the bit.
    let from_temperature = ok_lines(&track(
        &d,
        &[
            "--input",
            d.join("run.bin").to_str().unwrap(),
            "--format",
            "marvelmind",
            "--assumed-temperature-c",
            "23",
        ],
    ));
    assert_eq!(from_temperature, from_csv);
    // The estimates are the hedgehog's positions (mm-rounded distances: within 1 cm).
    let last: serde_json::Value = serde_json::from_str(from_csv.last().unwrap()).unwrap();
    let p = last["position_m"].as_array().unwrap();
    let t = 0.05 * f64::from(SAMPLES - 1);
    let w = 2.0 * std::f64::consts::PI * 0.1;
    let truth = [1.5 + 0.2 * (w * t).cos(), 1.5 + 0.2 * (w * t).sin(), 0.5];
    for i in 0..3 {
        let e = (p[i].as_f64().unwrap() - truth[i]).abs();
        assert!(e < 0.01, "axis {i}: {e} m off: {last}");
    }
    // Without the device's speed, and with it for a file that carries its own: refused.
    let o = track(
        &d,
        &[
            "--input",
            d.join("run.bin").to_str().unwrap(),
            "--format",
            "marvelmind",
        ],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--assumed-temperature-c"));
    let o = track(
        &d,
        &[
            "--input",
            d.join("run.csv").to_str().unwrap(),
            "--assumed-speed-m-s",
            "343",
        ],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("are for --format marvelmind"));
    // A negative give-up time is refused (not taken as never giving up).
    let o = track(
        &d,
        &["--input", "-", "--reconnect", "--reconnect-give-up-s=-1"],
    );
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("reconnect_give_up_s = -1 is outside"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // A regular file is not a live input.
    let o = track(
        &d,
        &[
            "--input",
            d.join("run.csv").to_str().unwrap(),
            "--reconnect",
        ],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("is a regular file"));
    let _ = std::fs::remove_dir_all(&d);
}

/// The payload of a beacon positions datagram in centimetres (0x0002), from the protocol:
/// the beacon count, then per beacon its address, x, y, z (i16 little-endian, cm) and one
/// reserved byte.
fn beacon_positions_cm_payload(beacons: &[(u8, [i16; 3])]) -> Vec<u8> {
    let mut p = vec![beacons.len() as u8];
    for (a, xyz) in beacons {
        p.push(*a);
        for c in xyz {
            p.extend_from_slice(&c.to_le_bytes());
        }
        p.push(0);
    }
    p
}

#[test]
fn beacon_positions_far_from_mics_toml_get_one_warning_each() {
    let d = dir("beacons");
    write_mics(&d);
    let speed = format!("{:?}", speed());
    let run = |name: &str, bytes: &[u8]| {
        std::fs::write(d.join(name), bytes).unwrap();
        track(
            &d,
            &[
                "--input",
                d.join(name).to_str().unwrap(),
                "--format",
                "marvelmind",
                "--assumed-speed-m-s",
                &speed,
            ],
        )
    };
    let warnings = |o: &Output| -> Vec<String> {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr)
            .lines()
            .filter(|l| l.starts_with("warning: ") && l.contains("the device places beacon"))
            .map(str::to_string)
            .collect()
    };
    // The device's positions equal MICS.toml's: no warning.
    let same = run("same.bin", &stream(0..SAMPLES));
    assert_eq!(warnings(&same), Vec::<String>::new());

    // B3 100 mm off in x and B4 20 mm off in z (within the device's 2 cm) at the start, the
    // same again later (no second warning), then B5 5 cm off in y in a centimetre datagram.
    let mut moved = BEACONS;
    moved[1].1[0] += 100;
    moved[2].1[2] += 20;
    let cm: Vec<(u8, [i16; 3])> = moved
        .iter()
        .map(|(a, p)| {
            let mut c = p.map(|v| (v / 10) as i16);
            if *a == 5 {
                c[1] += 5;
            }
            (*a, c)
        })
        .collect();
    let mut bytes = b"\x00\x13 boot \xff\xff".to_vec();
    let mm = beacon_positions_payload(&moved);
    write_datagram(&mut bytes, CODE_BEACON_POSITIONS_MM, &mm);
    for k in 0..SAMPLES {
        if k == SAMPLES / 2 {
            write_datagram(&mut bytes, CODE_BEACON_POSITIONS_MM, &mm);
            write_datagram(
                &mut bytes,
                CODE_BEACON_POSITIONS_CM,
                &beacon_positions_cm_payload(&cm),
            );
        }
        let (ms, dist) = sample(k);
        write_datagram(
            &mut bytes,
            CODE_RAW_DISTANCES,
            &raw_distances_payload(9, &dist, ms),
        );
    }
    let o = run("moved.bin", &bytes);
    let w = warnings(&o);
    assert_eq!(w.len(), 2, "{w:?}");
    let mics = d.join("mics.toml").display().to_string();
    assert!(
        w[0].contains(&format!(
            "the device places beacon B3 at (3.100, 0.000, 2.000) m, 100.0 mm from microphone \
             B3 of {mics} at (3.000, 0.000, 2.000) m (more than the 30 mm"
        )),
        "{w:?}"
    );
    assert!(
        w[1].contains("beacon B5 at (3.000, 3.050, 1.500) m, 50.0 mm from microphone B5"),
        "{w:?}"
    );
    // The summary lists them too; tracking uses MICS.toml's positions, so the estimates are
    // those of the stream without the moved positions.
    let stderr = String::from_utf8_lossy(&o.stderr);
    let summary: serde_json::Value = serde_json::from_str(stderr.lines().last().unwrap()).unwrap();
    let listed = summary["summary"]["warnings"].as_array().unwrap();
    assert_eq!(
        listed
            .iter()
            .filter(|v| v.as_str().unwrap().contains("the device places beacon"))
            .count(),
        2,
        "{summary}"
    );
    assert_eq!(ok_lines(&o), ok_lines(&same));
}

#[cfg(target_os = "linux")] // pseudo-terminals opened close-on-exec
#[test]
fn a_live_device_that_goes_away_and_comes_back_tracks_as_the_file() {
    use std::io::Write;
    use std::os::fd::OwnedFd;
    use std::time::Duration;

    use rustix::pty::{OpenptFlags, grantpt, openpt, ptsname, unlockpt};

    /// A raw pseudo-terminal pair: (master, slave kept open, slave path).
    fn pty() -> (std::fs::File, std::fs::File, PathBuf) {
        let master: OwnedFd =
            openpt(OpenptFlags::RDWR | OpenptFlags::NOCTTY | OpenptFlags::CLOEXEC).unwrap();
        grantpt(&master).unwrap();
        unlockpt(&master).unwrap();
        let path = PathBuf::from(ptsname(&master, Vec::new()).unwrap().to_str().unwrap());
        let slave = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .unwrap();
        let mut t = rustix::termios::tcgetattr(&slave).unwrap();
        t.make_raw();
        rustix::termios::tcsetattr(&slave, rustix::termios::OptionalActions::Now, &t).unwrap();
        (std::fs::File::from(master), slave, path)
    }
    /// Waits (up to 20 s) until the reader has taken every byte written so far out of the
    /// terminal's input queue: a hangup discards what is still queued, and on a loaded
    /// machine the reader may not have run yet.
    fn wait_until_read(slave: &std::fs::File) {
        let start = std::time::Instant::now();
        while rustix::io::ioctl_fionread(slave).unwrap() > 0 {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "the reader stopped reading"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    fn point(link: &Path, target: &Path) {
        let tmp = link.with_extension("new");
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(target, &tmp).unwrap();
        std::fs::rename(&tmp, link).unwrap();
    }

    let d = dir("live");
    write_mics(&d);
    let half = SAMPLES / 2;
    // The file: the samples without the one the reset cuts (sample `half`).
    let mut file = stream(0..half);
    file.extend_from_slice(&stream(half + 1..SAMPLES));
    std::fs::write(d.join("run.bin"), &file).unwrap();
    let from_file = ok_lines(&track(
        &d,
        &[
            "--input",
            d.join("run.bin").to_str().unwrap(),
            "--format",
            "marvelmind",
            "--assumed-temperature-c",
            "23",
        ],
    ));

    let link = d.join("ttyACM0");
    let (mut master, slave, path) = pty();
    point(&link, &path);
    let child = Command::new(bin())
        .arg("track")
        .arg("--mics")
        .arg(d.join("mics.toml"))
        .args([
            "--sample-period-s",
            "0.05",
            "--format",
            "marvelmind",
            "--assumed-temperature-c",
            "23",
        ])
        .arg("--input")
        .arg(&link)
        // Ten times the 300 ms outage, for a loaded machine's scheduling delays.
        .args(["--reconnect", "--reconnect-give-up-s", "3"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The first half, written in pieces with pauses, then half a datagram and the reset.
    let first = stream(0..half);
    for chunk in first.chunks(333) {
        master.write_all(chunk).unwrap();
        std::thread::sleep(Duration::from_millis(30));
    }
    let cut = stream(half..half + 1);
    master.write_all(&cut[cut.len() - 20..]).unwrap();
    wait_until_read(&slave);
    std::thread::sleep(Duration::from_millis(200));
    drop(master);
    drop(slave);
    std::thread::sleep(Duration::from_millis(300));
    // Back as another terminal behind the same path: it boots (garbage, beacon positions)
    // and streams on.
    let (mut master, slave, path) = pty();
    point(&link, &path);
    master.write_all(&stream(half + 1..SAMPLES)).unwrap();
    wait_until_read(&slave);
    std::thread::sleep(Duration::from_millis(200));
    drop(master);
    drop(slave);
    let o = child.wait_with_output().unwrap();
    let live = ok_lines(&o);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("reconnected after"), "{stderr}");
    assert!(stderr.contains("gave up reconnecting"), "{stderr}");
    assert_eq!(live, from_file);
    let _ = std::fs::remove_dir_all(&d);
}
