//! The needle forces follow their phases on a scripted insertion through both blocks: stiffness
//! before each puncture, a force peak at each puncture, cutting and friction while inserting,
//! friction alone (reversed) on extraction, and lateral stiffness against sideways motion.

mod common;

use nalgebra::Vector3;
use sim_plant::kinematics::NeedleState;
use sim_plant::tissue::{INNER, OUTER, Tissue, TissueWrench};

const LENGTH: f64 = 200.0;

fn needle(tip: Vector3<f64>) -> NeedleState {
    let axis = Vector3::x();
    NeedleState {
        front: tip - axis * 80.0,
        hub: tip - axis * LENGTH,
        axis,
        tip,
    }
}

/// Moves the tip along x from `from` to `to` at `speed` mm/s in 0.1 ms steps, at lateral offset
/// `y`, recording (tip x, wrench).
fn sweep(t: &mut Tissue, from: f64, to: f64, speed: f64, y: f64) -> Vec<(f64, TissueWrench)> {
    let dt = 1e-4;
    let steps = ((to - from).abs() / (speed.abs() * dt)).round() as usize;
    let v = Vector3::new(speed * (to - from).signum(), 0.0, 0.0);
    (0..=steps)
        .map(|k| {
            let x = from + (to - from) * k as f64 / steps as f64;
            (x, t.wrench(&needle(Vector3::new(x, y, 0.0)), &v, LENGTH))
        })
        .collect()
}

#[test]
fn forces_follow_the_phases_through_both_blocks() {
    let cfg = common::plant_config();
    let (outer, inner) = (&cfg.tissue.outer, &cfg.tissue.inner);
    let mut t = Tissue::new(&cfg.tissue);
    let path = sweep(&mut t, 90.0, 112.0, 2.0, 0.0);
    let axial = |w: &TissueWrench| -w.force.x;

    // Free space: nothing.
    for (x, w) in path.iter().filter(|(x, _)| *x < outer.min[0]) {
        assert_eq!(w.force, Vector3::zeros(), "x = {x}");
    }
    // Stiffness: rising with indentation until the outer puncture, then the surface relaxes.
    let puncture_outer = path
        .iter()
        .position(|(_, w)| w.inserted[OUTER] > 0.0)
        .expect("the outer block is punctured");
    let (x_p, _) = path[puncture_outer];
    let before = &path[puncture_outer - 1].1;
    assert!(
        before.contact[OUTER] > 0.9 * outer.puncture_force,
        "{before:?}"
    );
    let x_ind = x_p - outer.min[0];
    let expected = outer.stiffness * x_ind + outer.stiffness_quadratic * x_ind * x_ind;
    assert!(
        (expected - outer.puncture_force).abs() < 0.01,
        "punctured at {x_p} mm"
    );
    let contact: Vec<f64> = path[..puncture_outer]
        .iter()
        .filter(|(x, _)| *x > outer.min[0])
        .map(|(_, w)| axial(w))
        .collect();
    assert!(
        contact.windows(2).all(|p| p[1] >= p[0]),
        "stiffness rises monotonically"
    );
    assert!(contact.iter().all(|f| *f > 0.0));
    // The puncture is a force peak: the force right after is lower than right before.
    let after = &path[puncture_outer + 1].1;
    assert!(
        axial(after) < axial(before) - 0.03,
        "{} then {}",
        axial(before),
        axial(after)
    );
    assert_eq!(after.contact[OUTER], 0.0);
    // Cutting and friction in the outer block: cutting is the configured constant, friction grows
    // with the inserted length.
    let mid: Vec<&TissueWrench> = path
        .iter()
        .filter(|(x, _)| *x > x_p + 0.5 && *x < inner.min[0] - 0.1)
        .map(|(_, w)| w)
        .collect();
    assert!(!mid.is_empty());
    for w in &mid {
        let cut = outer.cutting_force * (2.0f64 / cfg.tissue.velocity_epsilon).tanh();
        assert!((w.cutting[OUTER] - cut).abs() < 1e-9, "{w:?}");
        let l = w.inserted[OUTER];
        let fric = l
            * (outer.friction * (2.0f64 / cfg.tissue.velocity_epsilon).tanh()
                + outer.viscous_friction * 2.0);
        assert!((w.friction[OUTER] - fric).abs() < 1e-9);
        assert!((axial(w) - cut - fric).abs() < 1e-9);
        assert!(
            w.lateral[OUTER] < 1e-9,
            "straight insertion has no lateral force"
        );
    }
    assert!(mid.last().unwrap().friction[OUTER] > mid[0].friction[OUTER]);
    // The inner block: stiffness on its face, then a second puncture peak above the first.
    let puncture_inner = path
        .iter()
        .position(|(_, w)| w.inserted[INNER] > 0.0)
        .expect("the inner block is punctured");
    let before_inner = &path[puncture_inner - 1].1;
    let after_inner = &path[puncture_inner + 1].1;
    assert!(before_inner.contact[INNER] > 0.9 * inner.puncture_force);
    assert!(
        axial(before_inner) > axial(before),
        "second peak higher than the first"
    );
    assert!(axial(after_inner) < axial(before_inner) - 0.03);
    assert!((after_inner.cutting[INNER] - inner.cutting_force).abs() < 2e-3 * inner.cutting_force);
    assert_eq!(
        after_inner.cutting[OUTER], 0.0,
        "the tip now cuts the inner block only"
    );
    assert_eq!(t.punctures(), [1, 1]);

    // Hold: nothing is cut and the smoothed friction vanishes at zero speed.
    let hold = t.wrench(
        &needle(Vector3::new(112.0, 0.0, 0.0)),
        &Vector3::zeros(),
        LENGTH,
    );
    assert_eq!(hold.cutting, [0.0, 0.0]);
    assert!(hold.force.norm() < 1e-9, "{hold:?}");

    // Lateral stiffness: a sideways offset of the whole needle is pushed back.
    let side = t.wrench(
        &needle(Vector3::new(112.0, 0.2, 0.0)),
        &Vector3::zeros(),
        LENGTH,
    );
    let l_inner = 112.0 - inner.min[0];
    let l_outer = inner.min[0] - outer.min[0];
    let expected_y = -0.2 * (inner.lateral_stiffness * l_inner + outer.lateral_stiffness * l_outer);
    assert!(
        (side.force.y - expected_y).abs() < 1e-9,
        "{} vs {expected_y}",
        side.force.y
    );
    assert!(side.force.x.abs() < 1e-12 && side.force.z.abs() < 1e-12);
    // A pure offset pulls evenly along the shaft: the moment about the tip is that of the
    // distributed load, centred mid-way along each inserted part.
    assert!(side.moment.z.abs() > 0.0);

    // Extraction: friction reverses, nothing is cut, no new puncture on the way out or back in.
    let out = sweep(&mut t, 112.0, 100.0, 2.0, 0.0);
    for (x, w) in out.iter().skip(1) {
        assert_eq!(w.cutting, [0.0, 0.0], "x = {x}");
        assert!(
            w.force.x > 0.0,
            "friction resists extraction at x = {x}: {w:?}"
        );
    }
    let back_in = sweep(&mut t, 100.0, 110.0, 2.0, 0.0);
    assert_eq!(
        t.punctures(),
        [1, 1],
        "re-insertion follows the existing track"
    );
    for (x, w) in back_in.iter().skip(1) {
        assert_eq!(
            w.cutting,
            [0.0, 0.0],
            "no uncut material before 112 mm (x = {x})"
        );
        assert_eq!(w.contact, [0.0, 0.0]);
    }
}

#[test]
fn lateral_force_and_moment_match_a_numerical_integral() {
    let cfg = common::plant_config();
    let mut t = Tissue::new(&cfg.tissue);
    sweep(&mut t, 90.0, 102.0, 2.0, 0.0);
    // Tilt the needle about the tip slightly and shift it: the offset then varies along the shaft.
    let tip = Vector3::new(102.0, 0.3, -0.1);
    let axis = Vector3::new(1.0, 0.01, -0.005).normalize();
    let n = NeedleState {
        front: tip - axis * 80.0,
        hub: tip - axis * LENGTH,
        axis,
        tip,
    };
    let w = t.wrench(&n, &Vector3::zeros(), LENGTH);
    let track = t.blocks()[OUTER].track.unwrap();
    let k = cfg.tissue.outer.lateral_stiffness;
    // Midpoint rule over the inserted shaft.
    let (mut f, mut m) = (Vector3::zeros(), Vector3::zeros());
    let steps = 200_000;
    let entry_sigma = (tip.x - cfg.tissue.outer.min[0]) / axis.x;
    let ds = entry_sigma / steps as f64;
    for i in 0..steps {
        let s = (i as f64 + 0.5) * ds;
        let p = tip - axis * s;
        let rel = p - track.entry;
        let delta = rel - track.direction * rel.dot(&track.direction);
        let q = -delta * k;
        f += q * ds;
        m += (p - tip).cross(&q) * ds;
    }
    assert!(
        (w.force - f).norm() < 1e-6 * f.norm().max(1e-3),
        "{} vs {f}",
        w.force
    );
    assert!(
        (w.moment - m).norm() < 1e-5 * m.norm().max(1e-3),
        "{} vs {m}",
        w.moment
    );
}
