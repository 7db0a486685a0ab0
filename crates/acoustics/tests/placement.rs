//! Microphone placement, Sec. 7.1 and Table 7.1.
//! Run: `cargo test -p ultrapose-acoustics --release --test placement`.

use nalgebra::{Point3, Vector3};
use ultrapose_acoustics::placement::{
    Aggregate, Mount, PlacementOptions, direction_from_angles, optimize_directions,
    optimize_for_region, region_costs, trace_pss,
};

fn opts() -> PlacementOptions {
    PlacementOptions {
        starts: 30,
        ..Default::default()
    }
}

#[test]
fn table_7_1() {
    // thesis Table 7.1: J = 3.00, 2.25, 1.83, 1.50 for 3, 4, 5, 6 microphones, the 4-6 cases
    // insensitive to common-mode delay (directions summing to zero). Tolerance 0.005: the
    // thesis prints two decimals. The optima are also lower bounds we can prove: without the
    // constraint J >= 9/m (trace(H^T H) = m), reached by tight frames: 3, 2.25, 1.8, 1.5.
    let three = optimize_directions(3, false, &opts()).unwrap();
    assert!((three.cost - 3.00).abs() < 0.005, "3: {}", three.cost);
    assert!(
        (three.cost - 3.0).abs() < 1e-8,
        "orthogonal directions reach 9/3 exactly"
    );
    for (m, j) in [(4usize, 2.25), (5, 1.83), (6, 1.50)] {
        let p = optimize_directions(m, true, &opts()).unwrap();
        assert!((p.cost - j).abs() < 0.005, "{m}: {}", p.cost);
        assert!(
            p.common_mode_residual() < 1e-9,
            "{m} sum {}",
            p.common_mode_residual()
        );
        // the reported cost is the cost of the reported directions
        let dirs: Vec<Vector3<f64>> = p.directions.iter().map(|d| d.into_inner()).collect();
        assert!((trace_pss(&dirs).unwrap() - p.cost).abs() < 1e-12);
    }
}

#[test]
fn five_microphones_unconstrained_beats_the_thesis() {
    // The unconstrained 5-microphone optimum is the tight-frame bound 9/5 = 1.80, below the
    // thesis's 1.83, which holds only with the common-mode constraint. (A 5-vector unit tight
    // frame summing to zero would need a unit vector q with q_i^2 = 1/5 orthogonal to (1,..,1):
    // impossible with 5 entries +-1/sqrt 5, so the constrained optimum is strictly above 1.8.)
    let free = optimize_directions(5, false, &opts()).unwrap();
    assert!((free.cost - 1.8).abs() < 1e-8, "{}", free.cost);
    let cm = optimize_directions(5, true, &opts()).unwrap();
    assert!(cm.cost > 1.8 + 1e-3, "{}", cm.cost);
    eprintln!(
        "5 microphones: unconstrained J = {:.6}, common-mode J = {:.6}",
        free.cost, cm.cost
    );
}

#[test]
fn thesis_configurations_evaluate_to_their_j() {
    // Table 7.1's printed angles: 3 orthogonal axes (J = 3), the tetrahedron (M1 on z, three at
    // theta = -19.47 deg, 120 deg apart; printed -19.6: J = 2.2501), the octahedron (J = 1.5).
    let d = |p: f64, t: f64| direction_from_angles(p.to_radians(), t.to_radians());
    assert!((trace_pss(&[d(0.0, 90.0), d(0.0, 0.0), d(90.0, 0.0)]).unwrap() - 3.0).abs() < 1e-12);
    let tetra = trace_pss(&[
        d(0.0, 90.0),
        d(0.0, -19.6),
        d(120.0, -19.6),
        d(-120.0, -19.6),
    ])
    .unwrap();
    assert!((tetra - 2.25).abs() < 0.005, "{tetra}");
    let octa = [
        d(0.0, 90.0),
        d(0.0, 0.0),
        d(90.0, 0.0),
        d(-90.0, 0.0),
        d(0.0, -90.0),
        d(180.0, 0.0),
    ];
    assert!((trace_pss(&octa).unwrap() - 1.5).abs() < 1e-12);
    // coplanar directions: singular, None (not NaN)
    assert!(trace_pss(&[Vector3::x(), Vector3::y(), -Vector3::x()]).is_none());
}

#[test]
fn region_placement_beats_point_optimum_over_the_region() {
    // Beyond the thesis: four microphones on a 1 m sphere around the workspace centre, placed
    // for a 0.6 m line of sender positions (a trajectory) instead of its centre only. The
    // region-optimized layout has a lower mean cost over the line than the point optimum
    // (tetrahedron), which is optimal only at the centre.
    let centre = Point3::new(0.5, 0.149, 0.0);
    let line: Vec<Point3<f64>> = (0..13)
        .map(|k| centre + Vector3::new(-0.3 + 0.05 * k as f64, 0.0, 0.0))
        .collect();
    let mounts = [Mount::Sphere {
        center_m: centre,
        radius_m: 1.0,
    }; 4];
    let o = PlacementOptions {
        starts: 12,
        ..Default::default()
    };
    let region = optimize_for_region(&mounts, &line, Aggregate::Mean, 0.1, &o).unwrap();
    let tetra = optimize_directions(4, false, &o).unwrap();
    let point_mics: Vec<Point3<f64>> = tetra
        .directions
        .iter()
        .map(|d| centre + d.into_inner())
        .collect();
    let pc = region_costs(&point_mics, &line);
    let point_mean = pc.iter().sum::<f64>() / pc.len() as f64;
    assert!(
        region.cost <= point_mean + 1e-9,
        "region {} vs point {}",
        region.cost,
        point_mean
    );
    let mean = region.per_position.iter().sum::<f64>() / region.per_position.len() as f64;
    assert!((mean - region.cost).abs() < 1e-9);
    // At the centre the tetrahedron is optimal (2.25) and no layout does better there.
    let at_centre = region_costs(&region.mics_m, &[centre])[0];
    assert!(at_centre >= 2.25 - 1e-9);
    // Worst-case design: its worst position is no worse than the mean design's worst.
    let worst = optimize_for_region(&mounts, &line, Aggregate::Worst, 0.1, &o).unwrap();
    let mean_worst = region.per_position.iter().cloned().fold(0.0, f64::max);
    assert!(
        worst.cost <= mean_worst + 1e-6,
        "{} vs {}",
        worst.cost,
        mean_worst
    );
    eprintln!(
        "line trajectory: point optimum mean {point_mean:.4}, region mean {:.4}, min-max worst {:.4}",
        region.cost, worst.cost
    );
}

#[test]
fn wall_mounts() {
    // Microphones on two walls and the ceiling of a room (rectangle mounts), best for a box of
    // sender positions: the result is finite, on the mounts, and no worse than a hand layout
    // at the rectangle centres.
    let mounts = [
        Mount::Rectangle {
            origin_m: Point3::new(2.0, 0.0, 1.0),
            half_u_m: Vector3::new(0.0, 1.5, 0.0),
            half_v_m: Vector3::new(0.0, 0.0, 1.0),
        },
        Mount::Rectangle {
            origin_m: Point3::new(0.0, 2.0, 1.0),
            half_u_m: Vector3::new(1.5, 0.0, 0.0),
            half_v_m: Vector3::new(0.0, 0.0, 1.0),
        },
        Mount::Rectangle {
            origin_m: Point3::new(0.0, 0.0, 2.5),
            half_u_m: Vector3::new(1.5, 0.0, 0.0),
            half_v_m: Vector3::new(0.0, 1.5, 0.0),
        },
        Mount::Rectangle {
            origin_m: Point3::new(0.0, 0.0, 2.5),
            half_u_m: Vector3::new(1.5, 0.0, 0.0),
            half_v_m: Vector3::new(0.0, 1.5, 0.0),
        },
    ];
    let mut box_pts = Vec::new();
    for x in [-0.3, 0.3] {
        for y in [-0.3, 0.3] {
            for z in [0.5, 1.0] {
                box_pts.push(Point3::new(x, y, z));
            }
        }
    }
    let o = PlacementOptions {
        starts: 8,
        ..Default::default()
    };
    let r = optimize_for_region(&mounts, &box_pts, Aggregate::Worst, 0.3, &o).unwrap();
    assert!(r.cost.is_finite() && r.cost < 1e3);
    for (m, mount) in r.mics_m.iter().zip(&mounts) {
        if let Mount::Rectangle {
            origin_m,
            half_u_m,
            half_v_m,
        } = mount
        {
            let d = m - origin_m;
            assert!(d.dot(half_u_m).abs() <= half_u_m.norm_squared() + 1e-9);
            assert!(d.dot(half_v_m).abs() <= half_v_m.norm_squared() + 1e-9);
        }
    }
    let hand = [
        Point3::new(2.0, 0.0, 1.0),
        Point3::new(0.0, 2.0, 1.0),
        Point3::new(1.0, 1.0, 2.5),
        Point3::new(-1.0, -1.0, 2.5),
    ];
    let hand_worst = region_costs(&hand, &box_pts)
        .into_iter()
        .fold(0.0, f64::max);
    assert!(r.cost <= hand_worst + 1e-9, "{} vs {hand_worst}", r.cost);
}
