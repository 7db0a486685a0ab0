//! Cross-checks against independent implementations: scipy, python-control and numpy as
//! peers, mpmath (50 digits) as referee, on the cases of `tests/peers/*.json`.
//!
//! The JSON files are made by `python tools/peers/generate.py` with the versions pinned in
//! `tools/peers/requirements.txt` (random cases with fixed seeds, the hard cases of scipy's
//! own test suites, and the known defect cases); `.ci/peers` regenerates them and fails if a
//! committed file changed. No Python is needed here.
//!
//! Each check compares ultrapose with the mpmath reference under a tolerance derived from the
//! problem's conditioning (written beside each check), and prints one summary line (see it
//! with `--nocapture`): cases, the largest error against the peer and against the
//! reference, and the cases where the peer is the inaccurate side (its own error against the
//! reference beyond the tolerance ultrapose is held to). Cases that ultrapose gets wrong or
//! refuses today live in `known_defect_*` functions.

use nalgebra::{Complex, DMatrix};
use serde_json::Value;
use ultrapose_lti::*;
use ultrapose_peers_data::{cases, load, mat, name, num, nums};

const EPS: f64 = f64::EPSILON;

/// `||x - r||_F / ||r||_F` (absolute for a zero reference).
fn rel(x: &DMatrix<f64>, r: &DMatrix<f64>) -> f64 {
    assert_eq!(x.shape(), r.shape(), "shapes differ");
    let d = (x - r).norm();
    let n = r.norm();
    if n > 0.0 { d / n } else { d }
}

/// `max_k |x_k - r_k| / max_k |r_k|` for ascending coefficients, zero-padded.
fn coef_err(x: &[f64], r: &[f64]) -> f64 {
    let n = x.len().max(r.len());
    let at = |v: &[f64], k: usize| v.get(k).copied().unwrap_or(0.0);
    let scale = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scale = if scale > 0.0 { scale } else { 1.0 };
    (0..n)
        .map(|k| (at(x, k) - at(r, k)).abs())
        .fold(0.0, f64::max)
        / scale
}

/// A transfer function's coefficients, ascending, with a monic denominator.
fn monic_coeffs(tf: &TransferFunction) -> (Vec<f64>, Vec<f64>) {
    let lead = tf.den().leading();
    let n: Vec<f64> = tf.num().ascending().iter().map(|v| v / lead).collect();
    let d: Vec<f64> = tf.den().ascending().iter().map(|v| v / lead).collect();
    (n, d)
}

/// Per-check figures: printed, and the failures asserted, by [`Summary::finish`].
struct Summary {
    check: String,
    cases: usize,
    max_vs_peer: f64,
    max_vs_reference: f64,
    worst_case: String,
    peer_inaccurate: Vec<String>,
    failures: Vec<String>,
}

impl Summary {
    fn new(check: &str) -> Self {
        Self {
            check: check.into(),
            cases: 0,
            max_vs_peer: 0.0,
            max_vs_reference: 0.0,
            worst_case: String::new(),
            peer_inaccurate: Vec::new(),
            failures: Vec::new(),
        }
    }

    /// One case: ultrapose's error against the peer and the reference, the tolerance it is
    /// held to against the reference, and the peer's own error against the reference.
    fn record(&mut self, case: &Value, vs_peer: f64, vs_ref: f64, tol: f64) {
        self.cases += 1;
        self.max_vs_peer = self.max_vs_peer.max(vs_peer);
        if vs_ref > self.max_vs_reference {
            self.max_vs_reference = vs_ref;
            self.worst_case = name(case).to_string();
        }
        if vs_ref.is_nan() || vs_ref > tol {
            self.failures.push(format!(
                "{}: error {vs_ref:.2e} against the reference, tolerance {tol:.2e}",
                name(case)
            ));
        }
        if let Some(p) = case["peer_err_vs_reference"].as_f64()
            && p > tol
        {
            self.peer_inaccurate.push(format!(
                "{} (peer error {p:.1e}, tolerance {tol:.1e})",
                name(case)
            ));
        }
    }

    fn fail(&mut self, case: &Value, why: String) {
        self.cases += 1;
        self.failures.push(format!("{}: {why}", name(case)));
    }

    fn finish(self) {
        println!(
            "PEERS {}: {} cases, max error vs peer {:.2e}, vs mpmath {:.2e} ({}); peer \
             inaccurate: [{}]",
            self.check,
            self.cases,
            self.max_vs_peer,
            self.max_vs_reference,
            self.worst_case,
            self.peer_inaccurate.join("; ")
        );
        assert!(
            self.failures.is_empty(),
            "{}: {} of {} cases fail:\n{}",
            self.check,
            self.failures.len(),
            self.cases,
            self.failures.join("\n")
        );
    }
}

// --------------------------------------------------------------------------------------
// expm
// --------------------------------------------------------------------------------------

/// exp(A) against mpmath. Tolerance `64 (cond + 1) eps`: a backward-stable exponential errs
/// by the relative Frechet condition number `cond` (scipy's `expm_cond`) times its backward
/// error, below the unit roundoff for the Padé/scaling-squaring method (Higham 2005); the
/// factor 64 covers the dimension-dependent constants of the squaring phase (n <= 6).
#[test]
fn expm_matches_peers() {
    let doc = load!("expm.json");
    let mut s = Summary::new("expm");
    for c in cases(&doc, &["random", "hard"]) {
        let e = expm(&mat(&c["a"])).unwrap();
        let tol = 64.0 * (num(&c["cond"]) + 1.0) * EPS;
        s.record(
            c,
            rel(&e, &mat(&c["peer"])),
            rel(&e, &mat(&c["reference"])),
            tol,
        );
    }
    s.finish();
}

// --------------------------------------------------------------------------------------
// c2d
// --------------------------------------------------------------------------------------

/// c2d of state-space models (ZOH, Tustin) against mpmath, per matrix. Tolerance
/// `64 (cond + 1) eps`: `cond` is the exponential's condition number of the block
/// `[[A, B], [0, 0]] Ts` for ZOH and `cond_2(I - A Ts/2)` for Tustin (the one solve).
#[test]
fn c2d_ss_matches_peers() {
    let doc = load!("c2d.json");
    let mut s = Summary::new("c2d (state space, ZOH and Tustin)");
    for c in cases(&doc, &["random", "thesis", "hard"]) {
        if c["kind"] != "ss" {
            continue;
        }
        let method = match c["method"].as_str().unwrap() {
            "zoh" => Method::ZeroOrderHold,
            _ => Method::Tustin,
        };
        let sys = StateSpace::new(
            mat(&c["a"]),
            mat(&c["b"]),
            mat(&c["c"]),
            mat(&c["d"]),
            TimeBase::Continuous,
        )
        .unwrap();
        let d = sys.c2d(num(&c["ts"]), method).unwrap();
        let parts = |v: &Value| [mat(&v["a"]), mat(&v["b"]), mat(&v["c"]), mat(&v["d"])];
        let mine = [d.a.clone(), d.b.clone(), d.c.clone(), d.d.clone()];
        let (p, r) = (parts(&c["peer"]), parts(&c["reference"]));
        let vs_peer = (0..4).map(|i| rel(&mine[i], &p[i])).fold(0.0, f64::max);
        let vs_ref = (0..4).map(|i| rel(&mine[i], &r[i])).fold(0.0, f64::max);
        s.record(c, vs_peer, vs_ref, 64.0 * (num(&c["cond"]) + 1.0) * EPS);
    }
    s.finish();
}

/// The tf cases of `c2d.json` in `groups`, discretized by ultrapose and compared with the
/// reference coefficient by coefficient (each polynomial relative to its largest
/// coefficient). Tolerance `tol` (see the callers).
fn c2d_tf_check(groups: &[&str], tol: f64, check: &str) {
    let doc = load!("c2d.json");
    let mut s = Summary::new(check);
    for c in cases(&doc, groups) {
        if c["kind"] != "tf" {
            continue;
        }
        let method = match c["method"].as_str().unwrap() {
            "zoh" => Method::ZeroOrderHold,
            _ => Method::Tustin,
        };
        let mut n = nums(&c["num_asc"]);
        let mut d = nums(&c["den_asc"]);
        n.reverse();
        d.reverse();
        let tf = TransferFunction::continuous(&n, &d).unwrap();
        let out = match tf.c2d(num(&c["ts"]), method) {
            Ok(t) => t,
            Err(e) => {
                s.fail(c, format!("refused: {e}"));
                continue;
            }
        };
        let (mn, md) = monic_coeffs(&out);
        let err = |v: &Value| {
            coef_err(&mn, &nums(&v["num_asc"])).max(coef_err(&md, &nums(&v["den_asc"])))
        };
        s.record(c, err(&c["peer"]), err(&c["reference"]), tol);
    }
    s.finish();
}

/// c2d of transfer functions against mpmath (random stable tfs whose poles span three
/// decades, the thesis's double integrator with and without its 20 Hz resonance, and a tf
/// whose poles span six decades). Tolerance 1e-11 of the largest coefficient: with |p| Ts
/// down to 1e-4, `exp(p Ts)` sits near 1 and the denominator's (binomial-like) coefficients
/// carry a cancellation of about 1e4 eps; the numerator comes from an interpolation on a
/// circle (perfectly conditioned) of values with that relative accuracy.
#[test]
fn c2d_tf_matches_peers() {
    c2d_tf_check(
        &["random", "thesis", "hard"],
        1e-11,
        "c2d (transfer functions, ZOH and Tustin)",
    );
}

// --------------------------------------------------------------------------------------
// tf <-> ss
// --------------------------------------------------------------------------------------

/// tf -> ss: the controllable canonical form, the same as scipy's `tf2ss`. Tolerance 8 eps
/// relative to the largest operand: both compute `-a_k / a_0` and `b_k / a_0 - D a_k / a_0`
/// with at most three roundings each.
#[test]
fn tf2ss_matches_peer() {
    let doc = load!("conversions.json");
    let mut s = Summary::new("tf -> ss");
    for c in cases(&doc, &["random"]) {
        if c["kind"] != "tf2ss" {
            continue;
        }
        let mut n = nums(&c["num_asc"]);
        let mut d = nums(&c["den_asc"]);
        n.reverse();
        d.reverse();
        let tf = TransferFunction::continuous(&n, &d).unwrap();
        let ss = StateSpace::from_tf(&tf).unwrap();
        let p = &c["peer"];
        let dscale = d.iter().fold(0.0f64, |m, v| m.max(v.abs())) / d[0].abs();
        let operand = 1.0 + mat(&p["d"]).amax() * dscale;
        let mut worst = 0.0f64;
        for (mine, peer) in [
            (&ss.a, mat(&p["a"])),
            (&ss.b, mat(&p["b"])),
            (&ss.c, mat(&p["c"])),
            (&ss.d, mat(&p["d"])),
        ] {
            let scale = peer.amax().max(1.0) * operand;
            worst = worst.max((mine - &peer).amax() / scale);
        }
        // The peer is the reference here (the same exact formulas).
        s.record(c, worst, worst, 8.0 * EPS);
    }
    s.finish();
}

/// The ss -> tf cases of `conversions.json` in `groups` (see the callers for the tolerance).
fn ss2tf_check(groups: &[&str], check: &str) {
    let doc = load!("conversions.json");
    let mut s = Summary::new(check);
    for c in cases(&doc, groups) {
        if c["kind"] != "ss2tf" {
            continue;
        }
        let sys = StateSpace::new(
            mat(&c["a"]),
            mat(&c["b"]),
            mat(&c["c"]),
            mat(&c["d"]),
            TimeBase::Continuous,
        )
        .unwrap();
        let tf = match sys.to_tf() {
            Ok(t) => t,
            Err(e) => {
                s.fail(c, format!("refused: {e}"));
                continue;
            }
        };
        let (mn, md) = monic_coeffs(&tf);
        let err = |v: &Value| {
            coef_err(&mn, &nums(&v["num_asc"])).max(coef_err(&md, &nums(&v["den_asc"])))
        };
        // Tolerance: 1e3 eps times the cancellation ratio `cond` of the numerator (the
        // largest coefficient of the terms whose difference it is, over its own): the
        // denominator from the eigenvalues errs by about n^2 eps of its largest
        // coefficient, and the numerator inherits that relative to the cancelling terms.
        // Poles spanning decades: the small eigenvalues of the (balanced) realization err by
        // about eps ||A|| each, relative eps times the spread max|p| / min|p| (measured
        // 1.4e-12 on a diagonal system spanning seven decades); the zeros inherit it.
        let poles = sys.poles().unwrap();
        let (lo, hi) = poles.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.norm()), hi.max(p.norm()))
        });
        let spread = if lo > 0.0 { hi / lo } else { 1.0 };
        let tol = (1e3 * EPS * num(&c["cond"]).max(1.0)).max(64.0 * EPS * spread);
        s.record(c, err(&c["peer"]), err(&c["reference"]), tol);
    }
    s.finish();
}

#[test]
fn ss2tf_matches_peers() {
    ss2tf_check(&["random"], "ss -> tf");
}

/// `StateSpace::to_tf` on poles spanning seven decades: the constant numerator
/// coefficient comes back with the wrong sign (the DC gain's sign flips).
#[test]
fn known_defect_ss2tf_poles_spanning_decades() {
    ss2tf_check(&["defect_decades"], "ss -> tf (poles spanning decades)");
}

// --------------------------------------------------------------------------------------
// Lyapunov
// --------------------------------------------------------------------------------------

/// Continuous and discrete Lyapunov equations against mpmath. Tolerance `64 cond eps`
/// with `cond` the 2-norm condition number of the Kronecker operator: the Bartels-Stewart
/// solution has a small backward error in `Q` (its residual is checked to rounding), which
/// the operator's inverse amplifies by at most `cond`.
#[test]
fn lyapunov_matches_peers() {
    let doc = load!("lyapunov.json");
    let mut s = Summary::new("Lyapunov (continuous and discrete)");
    for c in cases(&doc, &["random", "unstable", "near_singular"]) {
        let (a, q) = (mat(&c["a"]), mat(&c["q"]));
        let x = if c["discrete"].as_bool().unwrap() {
            lyap_discrete(&a, &q)
        } else {
            lyap_continuous(&a, &q)
        };
        match x {
            Ok(x) => s.record(
                c,
                rel(&x, &mat(&c["peer"])),
                rel(&x, &mat(&c["reference"])),
                64.0 * num(&c["cond"]) * EPS,
            ),
            Err(e) => s.fail(c, format!("refused: {e}")),
        }
    }
    s.finish();
}

// --------------------------------------------------------------------------------------
// DARE and Kalman
// --------------------------------------------------------------------------------------

/// DARE cases of `groups` against the mpmath reference (X and K). Tolerance
/// `64 cond eps`, `cond` the first-order condition estimate in the JSON (closed-loop Stein
/// operator inverse times the size of the data terms, over ||X||).
fn dare_check(groups: &[&str], check: &str) {
    let doc = load!("dare.json");
    let mut s = Summary::new(check);
    for c in cases(&doc, groups) {
        let (a, b, q, r) = (mat(&c["a"]), mat(&c["b"]), mat(&c["q"]), mat(&c["r"]));
        if c["reference"].is_null() {
            s.fail(
                c,
                "no reference (the peer found no stabilizing solution)".into(),
            );
            continue;
        }
        match dare(&a, &b, &q, &r) {
            Ok(sol) => {
                let rx = mat(&c["reference"]["x"]);
                let rk = mat(&c["reference"]["k"]);
                let vs_ref = rel(&sol.x, &rx).max(rel(&sol.k, &rk));
                // scipy may fail where ultrapose solves (a LinAlgError at b = 1e-13).
                let vs_peer = if c["peer"].is_null() {
                    f64::NAN
                } else {
                    rel(&sol.x, &mat(&c["peer"]["x"])).max(rel(&sol.k, &mat(&c["peer"]["k"])))
                };
                s.record(c, vs_peer, vs_ref, 64.0 * num(&c["cond"]) * EPS);
            }
            Err(e) => s.fail(c, format!("refused: {e}")),
        }
    }
    s.finish();
}

#[test]
fn dare_matches_peers() {
    dare_check(
        &["random", "darex"],
        "DARE (random, scipy's darex benchmark)",
    );
}

/// R = 0 and an indefinite Q (darex #3, #4) are outside `dare`'s documented domain: it must
/// refuse them with the error that names the matrix, not panic or return garbage.
#[test]
fn dare_refuses_outside_its_domain() {
    let doc = load!("dare.json");
    for c in cases(&doc, &["outside_domain"]) {
        let (a, b, q, r) = (mat(&c["a"]), mat(&c["b"]), mat(&c["q"]), mat(&c["r"]));
        match dare(&a, &b, &q, &r) {
            Err(LtiError::NotPositiveDefinite { .. }) => {}
            other => panic!("{}: expected NotPositiveDefinite, got {other:?}", name(c)),
        }
    }
}

/// Existence tests that depend on the absolute scale of B, Q, R.
#[test]
fn known_defect_dare_scale() {
    dare_check(&["defect_scale"], "DARE (Q, R scaled down; tiny B)");
}

/// Q = 0 with an unstable A: scipy returns the stabilizing solution.
#[test]
fn known_defect_dare_q_zero() {
    dare_check(&["defect_q_zero"], "DARE (Q = 0, A unstable)");
}

fn kalman_check(groups: &[&str], check: &str) {
    let doc = load!("kalman.json");
    let mut s = Summary::new(check);
    for c in cases(&doc, groups) {
        let (a, cc, q, r) = (mat(&c["a"]), mat(&c["c"]), mat(&c["q"]), mat(&c["r"]));
        match kalman_discrete(&a, &cc, &q, &r) {
            Ok(kf) => {
                let rf = &c["reference"];
                let vs_ref = rel(&kf.p_prior, &mat(&rf["p_prior"]))
                    .max(rel(&kf.gain, &mat(&rf["gain"])))
                    .max(rel(&kf.predictor_gain, &mat(&rf["predictor_gain"])));
                let vs_peer = rel(&kf.p_prior, &mat(&c["peer"]["p_prior"]))
                    .max(rel(&kf.predictor_gain, &mat(&c["peer"]["predictor_gain"])));
                s.record(c, vs_peer, vs_ref, 64.0 * num(&c["cond"]) * EPS);
            }
            Err(e) => s.fail(c, format!("refused: {e}")),
        }
    }
    s.finish();
}

/// Steady-state Kalman gains against python-control's `dlqe` and the mpmath dual DARE.
/// Tolerance as for the DARE (the dual problem's condition estimate).
#[test]
fn kalman_matches_peers() {
    kalman_check(&["random"], "Kalman gains");
}

/// The thesis's double integrator at q_a = 3e-10 m^2/s^3 with R from 1e-12 to 1e-6.
#[test]
fn known_defect_kalman_scale() {
    kalman_check(
        &["defect_scale"],
        "Kalman gains (double integrator, small q_a and R)",
    );
}

// --------------------------------------------------------------------------------------
// Roots
// --------------------------------------------------------------------------------------

fn croots(v: &Value) -> Vec<Complex<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| Complex::new(num(&p[0]), num(&p[1])))
        .collect()
}

/// `||lead prod (x - r_i) - p||_2 / ||p||_2` (descending coefficients, complex expansion in
/// f64) and the rounding bound of that expansion, `||prod (x + |r_i|)||_2 |lead| / ||p||_2`.
fn backward_error(desc: &[f64], roots: &[Complex<f64>]) -> (f64, f64) {
    let mut poly = vec![Complex::new(1.0, 0.0)];
    let mut absp = vec![1.0f64];
    for r in roots {
        let mut next = vec![Complex::new(0.0, 0.0); poly.len() + 1];
        let mut nexta = vec![0.0; poly.len() + 1];
        for (i, c) in poly.iter().enumerate() {
            next[i] += c;
            next[i + 1] -= c * r;
            nexta[i] += absp[i];
            nexta[i + 1] += absp[i] * r.norm();
        }
        poly = next;
        absp = nexta;
    }
    let lead = desc[0];
    let pn = desc.iter().map(|v| v * v).sum::<f64>().sqrt();
    let d = desc
        .iter()
        .zip(&poly)
        .map(|(p, q)| (q * lead - p).norm_sqr())
        .sum::<f64>()
        .sqrt();
    let bound = absp.iter().map(|v| v * v).sum::<f64>().sqrt() * lead.abs() / pn;
    (d / pn, bound)
}

/// Roots of the `groups` cases: the forward error of each well-separated reference root,
/// and with `backward` the backward error of the whole set.
///
/// Forward: a backward-stable root finder errs by about `eps kappa(r)`,
/// `kappa(r) = sum |a_k| |r|^k / |p'(r)|` (Wilkinson); tolerance `64 n eps kappa + 4 eps |r|`
/// for roots at least 1e-3 (relative) from every other root (closer ones are a cluster whose
/// members are individually ill-posed; the backward error covers them).
/// Backward: `||lead prod (x - r_i) - p|| / ||p||` within `64 n eps` times the rounding
/// bound of the f64 expansion used to measure it (numpy's roots meet it on every case: the
/// summary shows its worst ratio).
fn roots_check(groups: &[&str], backward: bool, check: &str) {
    let doc = load!("roots.json");
    let mut s = Summary::new(check);
    let mut numpy_worst = 0.0f64;
    for c in cases(&doc, groups) {
        let desc = nums(&c["coeffs_desc"]);
        let n = desc.len() - 1;
        let p = Poly::from_descending(&desc);
        let found = match p.roots() {
            Ok(r) => r,
            Err(e) => {
                s.fail(c, format!("refused: {e}"));
                continue;
            }
        };
        let reference = croots(&c["reference"]);
        let conds = nums(&c["reference_cond"]);
        let peer = croots(&c["peer"]);
        if found.len() != reference.len() {
            s.fail(
                c,
                format!("{} roots, expected {}", found.len(), reference.len()),
            );
            continue;
        }
        let nearest = |set: &[Complex<f64>], r: &Complex<f64>| {
            set.iter()
                .map(|z| (z - r).norm())
                .fold(f64::INFINITY, f64::min)
        };
        // Forward errors as multiples of their tolerance (1 is the limit).
        let mut ratio = 0.0f64;
        for (k, r) in reference.iter().enumerate() {
            let sep = reference
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != k)
                .map(|(_, q)| (q - r).norm())
                .fold(f64::INFINITY, f64::min);
            if sep > 1e-3 * r.norm().max(1.0) {
                let tol = 64.0 * n as f64 * EPS * conds[k] + 4.0 * EPS * r.norm();
                ratio = ratio.max(nearest(&found, r) / tol);
            }
        }
        let mut why = format!("forward error {ratio:.2} x tolerance");
        if backward {
            let (be, bound) = backward_error(&desc, &found);
            // 64 n eps: nalgebra's eigenvalue solver on the companion matrix reached about
            // 26 n eps on Wilkinson's polynomial of degree 20; the Francis QR iteration that
            // replaced it reaches 3.1 n eps (0.048 x tolerance) there (numpy's LAPACK stays
            // within 16 n eps; the summary shows its worst ratio).
            let tol = 64.0 * n as f64 * EPS * bound;
            numpy_worst = numpy_worst.max(num(&c["peer_backward_error"]) / tol);
            why += &format!(
                ", backward error {be:.1e} ({:.2} x tolerance; numpy {:.1e})",
                be / tol,
                num(&c["peer_backward_error"])
            );
            ratio = ratio.max(be / tol);
        }
        let vs_peer = found
            .iter()
            .map(|z| nearest(&peer, z) / z.norm().max(1.0))
            .fold(0.0, f64::max);
        // Recorded as a multiple of the tolerance ("vs mpmath" is that ratio); the failure,
        // with its detail, is pushed below.
        s.record(c, vs_peer, ratio, f64::INFINITY);
        if ratio.is_nan() || ratio > 1.0 {
            s.failures.push(format!("{}: {why}", name(c)));
        }
    }
    if backward {
        println!("PEERS {check}: numpy's worst backward error is {numpy_worst:.2} x tolerance");
        assert!(
            numpy_worst <= 1.0,
            "the backward tolerance is not achievable"
        );
    }
    s.finish();
}

/// Forward accuracy on random coefficients, random real roots, Wilkinson's polynomials,
/// roots of unity, scaled and spread roots, double roots and clusters (their separated
/// roots), the thesis's closed-loop polynomial. The summary's "vs mpmath" figure is the worst
/// error as a multiple of its tolerance.
#[test]
fn roots_match_peers() {
    roots_check(
        &["random", "hard", "cluster", "defect_cluster"],
        false,
        "roots (forward)",
    );
}

/// Not backward stable: Newton polishing moves the roots of a cluster (and of Wilkinson's
/// polynomials, double roots, the thesis's closed loop) independently, so the polynomial
/// rebuilt from them is off by far more than rounding ((x + 0.37)^3: 1.5e-6, numpy 4e-17).
#[test]
fn known_defect_roots_backward_stability() {
    roots_check(
        &["random", "hard", "cluster", "defect_cluster"],
        true,
        "roots (backward)",
    );
}

// --------------------------------------------------------------------------------------
// Diophantine
// --------------------------------------------------------------------------------------

/// `A X + B Y = C` against the mpmath solution of the Sylvester system. Tolerance
/// `64 cond eps`, `cond` the Sylvester matrix's condition number (a backward-stable solve).
#[test]
fn diophantine_matches_peers() {
    let doc = load!("diophantine.json");
    let mut s = Summary::new("Diophantine (Sylvester)");
    for c in cases(&doc, &["random", "thesis", "hard"]) {
        let a = Poly::from_ascending(&nums(&c["a_asc"]));
        let b = Poly::from_ascending(&nums(&c["b_asc"]));
        let cc = Poly::from_ascending(&nums(&c["c_asc"]));
        let (x, y) = match solve_diophantine(&a, &b, &cc) {
            Ok(v) => v,
            Err(e) => {
                s.fail(c, format!("refused: {e}"));
                continue;
            }
        };
        let stack = |v: &Value| {
            let mut out = nums(&v["x_asc"]);
            out.extend(nums(&v["y_asc"]));
            DMatrix::from_column_slice(out.len(), 1, &out)
        };
        let nx = nums(&c["reference"]["x_asc"]).len();
        let ny = nums(&c["reference"]["y_asc"]).len();
        let mut mine: Vec<f64> = (0..nx).map(|k| x.coeff(k)).collect();
        mine.extend((0..ny).map(|k| y.coeff(k)));
        let mine = DMatrix::from_column_slice(mine.len(), 1, &mine);
        s.record(
            c,
            rel(&mine, &stack(&c["peer"])),
            rel(&mine, &stack(&c["reference"])),
            64.0 * num(&c["cond"]) * EPS,
        );
    }
    s.finish();
}

// --------------------------------------------------------------------------------------
// RST
// --------------------------------------------------------------------------------------

/// RST pole placement against mpmath (random second and third order plants with and without
/// an integrator in R, and the thesis's inner design of Sec. 3.2.3, whose R and S are the
/// printed R1b). Tolerance `64 cond eps` of each polynomial's largest coefficient, `cond` the
/// Sylvester matrix's condition number (one backward-stable solve, then exact products).
#[test]
fn rst_matches_peers() {
    let doc = load!("rst.json");
    let mut s = Summary::new("RST pole placement");
    for c in cases(&doc, &["random", "thesis"]) {
        let plant = TransferFunction::discrete(
            &nums(&c["plant_num_desc"]),
            &nums(&c["plant_den_desc"]),
            num(&c["ts"]),
        )
        .unwrap();
        let spec = RstSpec::new(
            Poly::from_descending(&nums(&c["am_desc"])),
            Poly::from_descending(&nums(&c["ao_desc"])),
        )
        .with_r_factor(Poly::from_descending(&nums(&c["r_fixed_desc"])));
        let ctrl = match rst_place(&plant, &spec) {
            Ok(k) => k,
            Err(e) => {
                s.fail(c, format!("refused: {e}"));
                continue;
            }
        };
        let err = |v: &Value| {
            [
                ("r_desc", &ctrl.r),
                ("s_desc", &ctrl.s),
                ("t_desc", &ctrl.t),
            ]
            .iter()
            .map(|(k, p)| {
                let mut want = nums(&v[*k]);
                want.reverse();
                coef_err(p.ascending(), &want)
            })
            .fold(0.0, f64::max)
        };
        s.record(
            c,
            err(&c["peer"]),
            err(&c["reference"]),
            64.0 * num(&c["cond"]) * EPS,
        );
    }
    s.finish();
}
