//! The live input on a pseudo-terminal pair: the test writes into the master side and
//! closes it (a device reset or unplugging), then opens a new pair behind the same path (a
//! symbolic link, as `/dev/serial/by-id/...` is) and writes on; the reader sees one stream:
//! the line cut by the loss and the repeated header are dropped, a pause changes nothing,
//! and after the last loss it gives up and ends.
#![cfg(target_os = "linux")] // pseudo-terminals opened close-on-exec (Linux)

use std::fs::File;
use std::io::Write;
use std::os::fd::OwnedFd;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, mpsc};
use std::time::Duration;

use rustix::pty::{OpenptFlags, grantpt, openpt, ptsname, unlockpt};
use ultrapose_ingest::live::{Framing, LiveInput, Reconnect};
use ultrapose_ingest::marvelmind::{CODE_RAW_DISTANCES, raw_distances_payload, write_datagram};
use ultrapose_ingest::{
    CsvReader, InvalidPolicy, MarvelmindReader, MeasurementSource, ReaderOptions,
};

/// A pseudo-terminal pair in raw mode: the master (written by the test), the slave's path,
/// and the slave kept open by the test so that the pair lives until the master is closed.
struct Pty {
    master: File,
    slave: File,
    path: PathBuf,
}

fn pty() -> Pty {
    let master: OwnedFd =
        openpt(OpenptFlags::RDWR | OpenptFlags::NOCTTY | OpenptFlags::CLOEXEC).unwrap();
    grantpt(&master).unwrap();
    unlockpt(&master).unwrap();
    let name = ptsname(&master, Vec::new()).unwrap();
    let path = PathBuf::from(name.to_str().unwrap());
    let slave = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)
        .unwrap();
    // Raw before the first byte: no echo back to the master, no CR/LF translation.
    let mut t = rustix::termios::tcgetattr(&slave).unwrap();
    t.make_raw();
    rustix::termios::tcsetattr(&slave, rustix::termios::OptionalActions::Now, &t).unwrap();
    Pty {
        master: File::from(master),
        slave,
        path,
    }
}

impl Pty {
    /// Waits (up to 20 s) until the reader has taken every byte written so far out of the
    /// terminal's input queue: a hangup discards what is still queued, and on a loaded
    /// machine the reader may not have run yet.
    fn wait_until_read(&self) {
        let start = std::time::Instant::now();
        while rustix::io::ioctl_fionread(&self.slave).unwrap() > 0 {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "the reader stopped reading"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// One pseudo-terminal test at a time. The kernel reuses a closed pair's number at once, so
/// while one test's device is gone, a pair opened by a test running beside it can appear
/// behind the stale path and be read by the wrong reader (seen under load: the CSV reader
/// timed out in 1 of 15 parallel runs, 0 of 20 serial ones).
fn one_pty_test_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Points the link `link` at `target` (replacing it atomically).
fn point(link: &Path, target: &Path) {
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp).unwrap();
    std::fs::rename(&tmp, link).unwrap();
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ultrapose-live-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn reconnect() -> Reconnect {
    Reconnect {
        enabled: true,
        // Ten times the test's 300 ms outage, for a loaded machine's scheduling delays.
        give_up_after: Some(Duration::from_millis(3000)),
        initial_backoff: Duration::from_millis(20),
        max_backoff: Duration::from_millis(200),
        max_line_bytes: 256,
        baud_rate: None,
    }
}

const HEADER: &str =
    "# ultrapose-measurements v1 distance_m assumed_speed_m_s=343.2\ntime_s,sender,M1,M2\n";

#[test]
fn csv_over_a_pty_survives_a_pause_a_reset_and_a_reconnection() {
    let _serial = one_pty_test_at_a_time();
    let dir = temp_dir("csv");
    let link = dir.join("device");
    let mut a = pty();
    point(&link, &a.path);
    let input = LiveInput::open(&link, Framing::Lines { header_lines: 2 }, reconnect()).unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        let options = ReaderOptions {
            policy: InvalidPolicy::Skip,
            max_line_bytes: 256,
            ..ReaderOptions::default()
        };
        let mut r = CsvReader::new(input, "device", options).unwrap();
        while let Some(m) = r.next_measurement().unwrap() {
            tx.send((m.time_s, m.values.clone())).unwrap();
        }
        *r.skipped()
    });
    a.master.write_all(HEADER.as_bytes()).unwrap();
    a.master
        .write_all(b"0.00,S,1.0,2.0\n0.02,S,1.1,\n")
        .unwrap();
    let timeout = Duration::from_secs(10);
    assert_eq!(rx.recv_timeout(timeout).unwrap().0, 0.0);
    assert_eq!(rx.recv_timeout(timeout).unwrap().0, 0.02);
    // A pause of 300 ms, then a line longer than the limit (refused, memory bounded), a
    // record and a line cut by the loss.
    std::thread::sleep(Duration::from_millis(300));
    a.master.write_all(&[b'7'; 5000]).unwrap();
    a.master.write_all(b"\n0.04,S,1.2,2.2\n0.06,S,1.").unwrap();
    assert_eq!(rx.recv_timeout(timeout).unwrap().0, 0.04);
    a.wait_until_read();
    std::thread::sleep(Duration::from_millis(200));
    drop(a); // the device goes away
    std::thread::sleep(Duration::from_millis(300));
    // It comes back as another pseudo-terminal behind the same path and starts over with
    // its header.
    let mut b = pty();
    point(&link, &b.path);
    b.master.write_all(HEADER.as_bytes()).unwrap();
    b.master.write_all(b"0.08,S,1.3,2.3\n").unwrap();
    assert_eq!(
        rx.recv_timeout(timeout).unwrap(),
        (0.08, vec![Some(1.3 / 343.2), Some(2.3 / 343.2)])
    );
    std::thread::sleep(Duration::from_millis(200));
    drop(b); // gone for good: the reader gives up after 3 s
    let skipped = reader.join().unwrap();
    assert!(rx.try_recv().is_err(), "no more records");
    // The long line was refused; the cut line `0.06,S,1.` was dropped, not read as a record;
    // the repeated header was not read as records either.
    assert_eq!(skipped.line_too_long, 1, "{skipped:?}");
    assert_eq!(skipped.total(), 1, "{skipped:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_marvelmind_stream_over_a_pty_resynchronizes_after_a_reset() {
    let _serial = one_pty_test_at_a_time();
    let dir = temp_dir("mm");
    let link = dir.join("ttyACM0");
    let mut a = pty();
    point(&link, &a.path);
    let input = LiveInput::open(&link, Framing::Bytes, reconnect()).unwrap();
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        let options = ReaderOptions {
            assumed_speed_m_s: Some(343.2),
            ..ReaderOptions::default()
        };
        let mut r = MarvelmindReader::new(input, "ttyACM0", options, None).unwrap();
        while let Some(m) = r.next_measurement().unwrap() {
            tx.send((m.time_s, m.values.clone())).unwrap();
        }
        r.stats()
    });
    let datagram = |k: u32| {
        let mut d = Vec::new();
        write_datagram(
            &mut d,
            CODE_RAW_DISTANCES,
            &raw_distances_payload(9, &[(2, 1000 + k), (3, 2000 + k)], 100 * k),
        );
        d
    };
    let timeout = Duration::from_secs(10);
    a.master.write_all(&datagram(1)).unwrap();
    assert_eq!(rx.recv_timeout(timeout).unwrap().0, 0.1);
    // Half a datagram, then the reset.
    a.master.write_all(&datagram(2)[..20]).unwrap();
    a.wait_until_read();
    std::thread::sleep(Duration::from_millis(200));
    drop(a);
    std::thread::sleep(Duration::from_millis(300));
    let mut b = pty();
    point(&link, &b.path);
    b.master.write_all(&datagram(3)).unwrap();
    b.master.write_all(&datagram(4)).unwrap();
    assert_eq!(rx.recv_timeout(timeout).unwrap().0, 0.3);
    assert_eq!(
        rx.recv_timeout(timeout).unwrap(),
        (0.4, vec![Some(1.004 / 343.2), Some(2.004 / 343.2)])
    );
    std::thread::sleep(Duration::from_millis(200));
    drop(b);
    let stats = reader.join().unwrap();
    assert!(rx.try_recv().is_err());
    assert_eq!(stats.raw_distances, 3);
    assert!(stats.framing.discarded_bytes >= 20, "{stats:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_reconnection_the_loss_ends_the_stream_and_files_are_refused() {
    let _serial = one_pty_test_at_a_time();
    let dir = temp_dir("once");
    let file = dir.join("run.csv");
    std::fs::write(&file, HEADER).unwrap();
    let e = LiveInput::open(&file, Framing::Bytes, reconnect()).unwrap_err();
    assert!(e.to_string().contains("is a regular file"), "{e}");
    let mut a = pty();
    let input = LiveInput::open(
        &a.path,
        Framing::Lines { header_lines: 2 },
        Reconnect::default(),
    )
    .unwrap();
    a.master
        .write_all(format!("{HEADER}0,S,1,2\n").as_bytes())
        .unwrap();
    let reader = std::thread::spawn(move || {
        let mut r = CsvReader::new(input, "device", ReaderOptions::default()).unwrap();
        let mut n = 0;
        loop {
            match r.next_measurement() {
                Ok(Some(_)) => n += 1,
                Ok(None) => return (n, None),
                Err(e) => return (n, Some(e.to_string())),
            }
        }
    });
    a.wait_until_read();
    std::thread::sleep(Duration::from_millis(300));
    drop(a);
    let (n, error) = reader.join().unwrap();
    assert_eq!(n, 1);
    // A pseudo-terminal whose master is gone reads as an I/O error (EIO) on Linux.
    if let Some(e) = error {
        assert!(e.starts_with("device"), "{e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `baud_rate` sets the terminal's line speed at the opening (the slave's termios shows it),
/// and only the standard rates are accepted.
#[test]
fn the_baud_rate_is_set_on_the_device() {
    let _serial = one_pty_test_at_a_time();
    use ultrapose_ingest::live::{BAUD_RATES, MARVELMIND_DEFAULT_BAUD, check_baud_rate};
    let p = pty();
    for baud in [115_200, MARVELMIND_DEFAULT_BAUD] {
        let _input = LiveInput::open(
            &p.path,
            Framing::Bytes,
            Reconnect {
                baud_rate: Some(baud),
                ..reconnect()
            },
        )
        .unwrap();
        let t = rustix::termios::tcgetattr(&p.slave).unwrap();
        assert_eq!((t.input_speed(), t.output_speed()), (baud, baud));
    }
    // Without a rate the device keeps its speed.
    let _input = LiveInput::open(&p.path, Framing::Bytes, reconnect()).unwrap();
    let t = rustix::termios::tcgetattr(&p.slave).unwrap();
    assert_eq!(t.output_speed(), MARVELMIND_DEFAULT_BAUD);
    assert_eq!(MARVELMIND_DEFAULT_BAUD, 9600);
    for b in BAUD_RATES {
        assert_eq!(check_baud_rate(b).unwrap(), b);
    }
    for b in [0, 300, 9601, 14_400, 1_000_000] {
        let e = check_baud_rate(b).unwrap_err().to_string();
        assert!(e.contains("baud") && e.contains("115200"), "{e}");
    }
}
