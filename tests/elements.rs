//! Invariants of the nonlinear elements (cohesive bonds, frictional contacts) and of the
//! quasi-static solver, checked with proptest.

use fracfit_dem::bond_law::{CohesiveLaw, CohesiveParameters, Softening};
use fracfit_dem::cohesive::{CohesiveBond, CohesiveState};
use fracfit_dem::contact::{ContactState, FrictionalContact};
use fracfit_dem::element::{Element, ElementLaw};
use fracfit_dem::kinematics::BondGeometry;
use fracfit_specimen::Scene;
use fracfit_specimen::validation::strip::{CrackOrientation, run_strip};
use proptest::prelude::*;

pub(crate) fn softening() -> impl Strategy<Value = Softening> {
    prop_oneof![
        Just(Softening::Linear),
        Just(Softening::PETERSSON),
        Just(Softening::Exponential),
        (0.05..0.95f64, 0.05..0.95f64).prop_map(|(w, s)| Softening::Bilinear {
            kink_opening_ratio: w,
            kink_force_ratio: s,
        }),
    ]
}

/// A cohesive bond with W well above the elastic energy ½S²/k.
pub(crate) fn cohesive() -> impl Strategy<Value = CohesiveBond> {
    (
        1e6..1e9f64,
        0.0..1.0f64,
        1.0..200.0f64,
        2.0..200.0f64,
        softening(),
        0.0..1.0f64,
    )
        .prop_map(|(k, ks_ratio, s, w_ratio, softening, friction)| {
            let elastic_j = 0.5 * s * s / k;
            let law = CohesiveLaw::new(CohesiveParameters {
                stiffness_n_per_m: k,
                strength_n: s,
                work_to_failure_j: w_ratio * elastic_j,
                softening,
            })
            .expect("valid law");
            CohesiveBond {
                law,
                ks_n_per_m: ks_ratio * k,
                friction,
            }
        })
}

pub(crate) fn contact() -> impl Strategy<Value = FrictionalContact> {
    (1e6..1e9f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1e-6f64).prop_map(|(kn, r, mu, gap)| {
        FrictionalContact {
            kn_n_per_m: kn,
            ks_n_per_m: r * kn,
            friction: mu,
            gap_m: gap,
        }
    })
}

fn law() -> impl Strategy<Value = ElementLaw> {
    prop_oneof![
        cohesive().prop_map(ElementLaw::Cohesive),
        contact().prop_map(ElementLaw::Contact)
    ]
}

pub(crate) fn element(law: ElementLaw, angle: f64) -> Element {
    let g = BondGeometry::new(
        [0.1, -0.2],
        [0.1 + 1e-3 * angle.cos(), -0.2 + 1e-3 * angle.sin()],
        4e-4,
        6e-4,
    )
    .expect("distinct centres");
    Element {
        i: 0,
        j: 1,
        geometry: g,
        law,
    }
}

proptest! {
    #[test]
    fn element_forces_are_equal_and_opposite_with_balanced_moments(
        law in law(),
        angle in 0.0..std::f64::consts::TAU,
        q in prop::array::uniform6(-1e-5..1e-5f64),
    ) {
        let e = element(law, angle);
        let (r, _) = e.evaluate(&q, e.initial_state());
        let f = e.geometry.generalised_force(r.normal_n, r.shear_n);
        let scale = f.iter().fold(1e-9, |m: f64, v| m.max(v.abs()));
        prop_assert!((f[0] + f[3]).abs() <= 1e-12 * scale);
        prop_assert!((f[1] + f[4]).abs() <= 1e-12 * scale);
        // Moments about particle i: both couples plus the lever of j's force.
        let (lx, ly) = (e.geometry.nx * e.geometry.length_m, e.geometry.ny * e.geometry.length_m);
        let m = f[2] + f[5] + lx * f[4] - ly * f[3];
        prop_assert!(m.abs() <= 1e-9 * scale * e.geometry.length_m, "moment {m}");
    }

    #[test]
    fn no_force_at_zero_displacement(law in law(), angle in 0.0..std::f64::consts::TAU) {
        let e = element(law, angle);
        let (r, _) = e.evaluate(&[0.0; 6], e.initial_state());
        prop_assert_eq!(r.normal_n, 0.0);
        prop_assert_eq!(r.shear_n, 0.0);
    }

    #[test]
    fn cohesive_bond_dissipates_its_work_whatever_the_mode_mix(
        bond in cohesive(),
        mix in 0.0..std::f64::consts::FRAC_PI_2,
    ) {
        // Open along a fixed direction in (δn, δs) until the bond fails; integrate F·dδ.
        let fail = bond.law.failure_opening_m();
        let ks_kn = bond.ks_n_per_m / bond.law.stiffness_n_per_m();
        // Scale the path so that the effective opening reaches 1.2·δc.
        let (c, s) = (mix.cos(), mix.sin());
        let per_unit = (c * c + ks_kn * s * s).sqrt().max(1e-12);
        let length = 1.2 * fail / per_unit;
        let n = 20_000;
        let mut state = CohesiveState::default();
        let mut work = 0.0;
        let mut last = (0.0, 0.0, 0.0, 0.0);
        for k in 1..=n {
            let t = length * k as f64 / n as f64;
            let (dn, ds) = (t * c, t * s);
            let (r, next) = bond.response(dn, ds, state);
            work += 0.5 * (r.normal_n + last.2) * (dn - last.0) + 0.5 * (r.shear_n + last.3) * (ds - last.1);
            last = (dn, ds, r.normal_n, r.shear_n);
            state = next;
            let inside = r.stored_j + bond.dissipated_j(&state);
            prop_assert!((work - inside).abs() <= 2e-3 * work.max(1e-30) + 1e-15, "balance at {k}");
        }
        prop_assert!(bond.is_failed(&state));
        let w = bond.law.envelope_work_j(f64::INFINITY);
        prop_assert!((bond.dissipated_j(&state) / w - 1.0).abs() <= 1e-9);
    }

    #[test]
    fn sliding_contact_never_exceeds_coulomb(
        c in contact(),
        dn in -5e-6..0.0f64,
        ds in -5e-5..5e-5f64,
    ) {
        let (r, s) = c.response(dn, ds, ContactState::default());
        prop_assert!(r.normal_n <= 0.0);
        prop_assert!(r.shear_n.abs() <= c.friction * r.normal_n.abs() * (1.0 + 1e-12) + 1e-15);
        prop_assert!(s.friction_j >= 0.0);
    }
}

fn strip_scene() -> Scene {
    Scene::parse("{}", &["packing.radius_mm=1.0".into()]).expect("scene")
}

#[test]
fn quasi_static_run_is_deterministic() {
    let a = run_strip(&strip_scene(), CrackOrientation::AlongLines, 12, 10).expect("strip");
    let b = run_strip(&strip_scene(), CrackOrientation::AlongLines, 12, 10).expect("strip");
    assert_eq!(a, b);
}

#[test]
fn element_order_does_not_change_the_curve() {
    use fracfit_dem::quasi_static;
    use fracfit_specimen::simulate::{build, settings};
    let text = r#"{"specimen": {"type": "dct"}, "packing": {"radius_mm": 1.5},
                   "loading": {"max_cmod_mm": 0.4}}"#;
    let scene = Scene::parse(text, &[]).expect("scene");
    let peak = |reverse: bool| -> f64 {
        let mut model = build(&scene).expect("model");
        if reverse {
            model.elements.reverse();
            model.assembly.bonds.reverse();
        }
        let st = settings(&scene, &model);
        let problem = quasi_static::Problem {
            assembly: &model.assembly,
            elements: &model.elements,
            constraints: &model.constraints,
            load_group: model.load_group,
            gauge: &model.gauge,
        };
        let run = quasi_static::run(&problem, &st, &mut |_| {}).expect("run");
        run.records.iter().map(|r| r.force_n).fold(0.0, f64::max)
    };
    let (a, b) = (peak(false), peak(true));
    assert!((a / b - 1.0).abs() < 1e-4, "peak {a} vs {b} N");
}
