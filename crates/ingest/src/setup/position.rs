//! Plausibility of positions: the bounds shared by `MICS.toml`, `REF.toml`, `CAL.csv`, the
//! geometry file of `noise fit` and the position options of the command line, so that a
//! position typed in millimetres is refused with a hint instead of giving a fix that does
//! not converge.

use nalgebra::Point3;

use super::doc::Accept;

/// The largest |coordinate| accepted for a position, m.
///
/// The sensor reaches about 2 m (thesis Sec. 4.3.1, the time slot of one sender), so an
/// installation spans a few metres about a robot; 50 m leaves room for a base frame far from
/// the work cell, and the millimetre coordinates of a work cell (hundreds to thousands) are
/// beyond it. Smaller millimetre values (a microphone 30 mm from the origin typed as `30`)
/// are caught by [`MAX_MICROPHONE_NEIGHBOUR_M`].
pub const MAX_POSITION_M: f64 = 50.0;

/// Each microphone needs at least two other microphones within this distance, m.
///
/// A microphone contributes to a fix only where the sender is within the sensor's range of
/// it and of two more microphones (three ranges make a fix); with the thesis hardware's
/// range of about 2 m (Sec. 4.3.1) those lie within 4 m of it. 5 m allows hardware that
/// reaches a quarter farther. A microphone farther from the others never hears a sender they
/// hear: a typo (`15` for `1.5`) or a position in millimetres or centimetres.
pub const MAX_MICROPHONE_NEIGHBOUR_M: f64 = 5.0;

/// The range of one coordinate of a position, with the millimetre hint.
pub(crate) const POSITION: Accept =
    Accept::closed(-MAX_POSITION_M, MAX_POSITION_M, "m").with_hint(millimetre_hint);

/// ` (positions are in metres: if this is 1500 mm, write 1.5)`.
fn millimetre_hint(x: f64) -> String {
    let metres = format!("{:.9}", x / 1000.0);
    let metres = metres.trim_end_matches('0').trim_end_matches('.');
    format!(" (positions are in metres: if this is {x} mm, write {metres})")
}

/// Checks one coordinate of a position, m: `None` when it is within
/// [-[`MAX_POSITION_M`], [`MAX_POSITION_M`]], else the message
/// `1500 is outside the accepted range [-50, 50] m (positions are in metres: if this is
/// 1500 mm, write 1.5)`. For positions given on the command line.
///
/// ```
/// use ultrapose_ingest::setup::check_coordinate_m;
/// assert_eq!(check_coordinate_m(0.6), None);
/// assert_eq!(
///     check_coordinate_m(600.0).unwrap(),
///     "600 is outside the accepted range [-50, 50] m \
///      (positions are in metres: if this is 600 mm, write 0.6)"
/// );
/// ```
pub fn check_coordinate_m(x: f64) -> Option<String> {
    if x.is_finite() && x.abs() <= MAX_POSITION_M {
        return None;
    }
    if !x.is_finite() {
        return Some(format!(
            "{x} is not finite; accepted: {}",
            POSITION.describe()
        ));
    }
    Some(format!(
        "{x} is outside the accepted range {}{}",
        POSITION.describe(),
        millimetre_hint(x)
    ))
}

/// The first microphone (in the given order) with fewer than two other microphones within
/// [`MAX_MICROPHONE_NEIGHBOUR_M`], and the message naming its two nearest (`names` names
/// them). `None` with fewer than 3 microphones or when every one has two neighbours.
pub(crate) fn isolated_microphone(
    names: &[String],
    positions: &[Point3<f64>],
) -> Option<(usize, String)> {
    if positions.len() < 3 {
        return None;
    }
    for (i, p) in positions.iter().enumerate() {
        let mut d: Vec<(f64, usize)> = positions
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(j, q)| ((p - q).norm(), j))
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0));
        if d[1].0 > MAX_MICROPHONE_NEIGHBOUR_M {
            let near = |(dist, j): (f64, usize)| format!("{:?} at {dist:.3} m", names[j]);
            return Some((
                i,
                format!(
                    "the nearest other microphones are {} and {}; accepted: at least two other \
                     microphones within {MAX_MICROPHONE_NEIGHBOUR_M} m (the sensor reaches about \
                     2 m, thesis Sec. 4.3.1, so the microphones of one fix are at most 4 m \
                     apart; positions are in metres, not millimetres)",
                    near(d[0]),
                    near(d[1])
                ),
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hint_converts_to_metres() {
        assert_eq!(
            millimetre_hint(1500.03),
            " (positions are in metres: if this is 1500.03 mm, write 1.50003)"
        );
        assert_eq!(
            millimetre_hint(-200.0),
            " (positions are in metres: if this is -200 mm, write -0.2)"
        );
        assert_eq!(check_coordinate_m(50.0), None);
        assert_eq!(check_coordinate_m(-50.0), None);
        assert!(check_coordinate_m(f64::NAN).unwrap().contains("not finite"));
    }

    #[test]
    fn an_isolated_microphone_is_named_with_its_neighbours() {
        let names: Vec<String> = ["M1", "M2", "M3", "M4"].map(String::from).to_vec();
        let mut p = vec![
            Point3::new(1.5, 0.2, 0.8),
            Point3::new(0.5, 1.3, 0.9),
            Point3::new(-0.4, 0.1, 1.0),
            Point3::new(0.5, -0.9, 1.6),
        ];
        assert_eq!(isolated_microphone(&names, &p), None);
        p[2] = Point3::new(-40.0, 10.0, 10.0); // M3 in cm
        let (i, m) = isolated_microphone(&names, &p).unwrap();
        assert_eq!(i, 2, "{m}");
        assert!(
            m.starts_with("the nearest other microphones are \"M2\" at "),
            "{m}"
        );
        // Three microphones 5 m apart pass, 5.01 m do not.
        let tri = |d: f64| {
            vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(d, 0.0, 0.0),
                Point3::new(d / 2.0, d * 3f64.sqrt() / 2.0, 0.0),
            ]
        };
        assert_eq!(isolated_microphone(&names[..3], &tri(4.99)), None);
        assert_eq!(isolated_microphone(&names[..3], &tri(5.01)).unwrap().0, 0);
    }
}
