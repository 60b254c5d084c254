//! Independent continuum checks of both specimens, sharing no code with the particle model,
//! only the scene's inputs: a plane-stress finite-element model of half the SE(B) (bilinear
//! quadrilaterals, h = 0.5 mm) with Hillerborg's fictitious crack on the symmetry plane above
//! the notch (linear softening, the scene's σt and Gf), driven by CMOD; and the elastic
//! compliance of half the DC(T) on a voxel mesh of the same elements, loaded by a rigid pin.
//!
//! The elastic part is condensed onto the crack-line DOFs once (one sparse Cholesky, faer);
//! each CMOD step is then a Newton iteration on those 51 openings and the load.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use fracfit_specimen::Scene;
use fracfit_specimen::scene::SpecimenSpec;
use fracfit_specimen::simulate::simulate;
use fracfit_tests::{example, guinea_slope_n_per_m};
use nalgebra::{DMatrix, DVector};

/// The beam, in metres and pascals.
#[derive(Debug, Clone, Copy)]
struct Beam {
    half_length_m: f64,
    half_span_m: f64,
    depth_m: f64,
    notch_m: f64,
    thickness_m: f64,
    gauge_half_m: f64,
    youngs_pa: f64,
    poisson: f64,
    strength_pa: f64,
    fracture_energy_j_m2: f64,
}

/// Element size (m).
const H: f64 = 0.5e-3;

/// Stiffness of a square plane-stress Q4 element of side H (2×2 Gauss), DOFs
/// [x0, y0, x1, y1, x2, y2, x3, y3] counter-clockwise from the lower left.
fn element_stiffness(b: &Beam) -> [[f64; 8]; 8] {
    q4_stiffness(plane_stress(b.youngs_pa, b.poisson), b.thickness_m)
}

/// The plane-stress elasticity matrix.
fn plane_stress(youngs_pa: f64, poisson: f64) -> [[f64; 3]; 3] {
    let c = youngs_pa / (1.0 - poisson * poisson);
    [
        [c, c * poisson, 0.0],
        [c * poisson, c, 0.0],
        [0.0, 0.0, c * (1.0 - poisson) / 2.0],
    ]
}

/// The plane-strain elasticity matrix.
fn plane_strain(youngs_pa: f64, poisson: f64) -> [[f64; 3]; 3] {
    let c = youngs_pa / ((1.0 + poisson) * (1.0 - 2.0 * poisson));
    [
        [c * (1.0 - poisson), c * poisson, 0.0],
        [c * poisson, c * (1.0 - poisson), 0.0],
        [0.0, 0.0, c * (1.0 - 2.0 * poisson) / 2.0],
    ]
}

/// Square Q4 element of side H and thickness `thickness_m` with elasticity `d`.
fn q4_stiffness(d: [[f64; 3]; 3], thickness_m: f64) -> [[f64; 8]; 8] {
    let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    let g = 1.0 / 3f64.sqrt();
    let mut k = [[0.0; 8]; 8];
    for (xi, eta) in [(-g, -g), (g, -g), (g, g), (-g, g)] {
        // dN/dx = (2/H) dN/dξ for a square element; det J = H²/4.
        let mut bm = [[0.0; 8]; 3];
        for (a, (xa, ya)) in corners.iter().enumerate() {
            let dx = 0.25 * xa * (1.0 + ya * eta) * 2.0 / H;
            let dy = 0.25 * ya * (1.0 + xa * xi) * 2.0 / H;
            bm[0][2 * a] = dx;
            bm[1][2 * a + 1] = dy;
            bm[2][2 * a] = dy;
            bm[2][2 * a + 1] = dx;
        }
        let w = thickness_m * H * H / 4.0;
        for i in 0..8 {
            for j in 0..8 {
                let mut s = 0.0;
                for p in 0..3 {
                    for q in 0..3 {
                        s += bm[p][i] * d[p][q] * bm[q][j];
                    }
                }
                k[i][j] += w * s;
            }
        }
    }
    k
}

/// The condensed half beam: for the crack-line x DOFs c, the load and the gauge,
/// u_c = F q + a P and CMOD = 2(g·q + g_p P), with q the springs' correction forces.
struct Condensed {
    f: DMatrix<f64>,
    a: DVector<f64>,
    g: DVector<f64>,
    g_p: f64,
    /// Penalty stiffness of each crack-line spring in K0 (N/m) and its tributary area (m²).
    spring_n_per_m: Vec<f64>,
    area_m2: Vec<f64>,
}

fn condense(b: &Beam) -> Condensed {
    let (nx, ny) = (
        (b.half_length_m / H).round() as usize,
        (b.depth_m / H).round() as usize,
    );
    let node = |i: usize, j: usize| j * (nx + 1) + i;
    let n = 2 * (nx + 1) * (ny + 1);
    let ke = element_stiffness(b);
    let mut triplets = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let nodes = [
                node(i, j),
                node(i + 1, j),
                node(i + 1, j + 1),
                node(i, j + 1),
            ];
            let dofs: Vec<usize> = nodes.iter().flat_map(|&m| [2 * m, 2 * m + 1]).collect();
            for (r, &dr) in dofs.iter().enumerate() {
                for (s, &ds) in dofs.iter().enumerate() {
                    if dr >= ds {
                        triplets.push(Triplet::new(dr, ds, ke[r][s]));
                    }
                }
            }
        }
    }
    // Crack line: x DOFs of the symmetry-plane nodes from the notch tip to the top, each on a
    // spring to the plane; an initially rigid crack, approximated by a penalty far stiffer
    // than an element (1000 E/H per unit area).
    let tip = (b.notch_m / H).round() as usize;
    let crack: Vec<usize> = (tip..=ny).map(|j| 2 * node(0, j)).collect();
    let area_m2: Vec<f64> = (tip..=ny)
        .map(|j| b.thickness_m * if j == tip || j == ny { H / 2.0 } else { H })
        .collect();
    let penalty_pa_per_m = 1e3 * b.youngs_pa / H;
    let spring_n_per_m: Vec<f64> = area_m2.iter().map(|a| 2.0 * a * penalty_pa_per_m).collect();
    for (&d, &k) in crack.iter().zip(&spring_n_per_m) {
        triplets.push(Triplet::new(d, d, k));
    }
    // The roller: uy = 0 at the support, by a penalty as stiff as the crack's.
    let support = 2 * node((b.half_span_m / H).round() as usize, 0) + 1;
    triplets.push(Triplet::new(
        support,
        support,
        1e3 * b.youngs_pa * b.thickness_m,
    ));
    let k0 = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).expect("pattern");
    let llt: Llt<usize, f64> = k0
        .sp_cholesky(Side::Lower)
        .expect("K0 is positive definite");
    // Right-hand sides: a unit x force at each crack DOF, then the load P on the half beam
    // (P/2 down at the top of the symmetry plane).
    let m = crack.len();
    let load = 2 * node(0, ny) + 1;
    let mut z = Mat::<f64>::zeros(n, m + 1);
    for (k, &d) in crack.iter().enumerate() {
        z[(d, k)] = 1.0;
    }
    z[(load, m)] = -0.5;
    llt.solve_in_place(z.as_mut());
    let gauge = 2 * node((b.gauge_half_m / H).round() as usize, 0);
    Condensed {
        f: DMatrix::from_fn(m, m, |r, c| z[(crack[r], c)]),
        a: DVector::from_fn(m, |r, _| z[(crack[r], m)]),
        g: DVector::from_fn(m, |c, _| z[(gauge, c)]),
        g_p: z[(gauge, m)],
        spring_n_per_m,
        area_m2,
    }
}

/// Traction (Pa) and its derivative at opening w (m) from the largest opening κ: rigid-like
/// penalty up to σt, linear softening to zero at wc = 2Gf/σt, unloading to the origin.
fn traction(b: &Beam, penalty: f64, w: f64, kappa: f64) -> (f64, f64) {
    let w0 = b.strength_pa / penalty;
    let wc = 2.0 * b.fracture_energy_j_m2 / b.strength_pa;
    let envelope = |w: f64| -> (f64, f64) {
        if w <= w0 {
            (penalty * w, penalty)
        } else if w < wc {
            let slope = -b.strength_pa / (wc - w0);
            (b.strength_pa + slope * (w - w0), slope)
        } else {
            (0.0, 0.0)
        }
    };
    if w <= 0.0 {
        return (penalty * w, penalty);
    }
    if w >= kappa || kappa <= w0 {
        return envelope(w);
    }
    let secant = envelope(kappa).0 / kappa;
    (secant * w, secant)
}

/// The force–CMOD curve to `max_cmod_m` in `steps` equal steps: (CMOD m, P N) pairs.
fn curve(b: &Beam, max_cmod_m: f64, steps: usize) -> Vec<(f64, f64)> {
    let c = condense(b);
    let m = c.a.len();
    let penalty = 1e3 * b.youngs_pa / H;
    let mut u = DVector::<f64>::zeros(m);
    let mut p = 0.0;
    let mut kappa = vec![0.0; m];
    let mut out = vec![(0.0, 0.0)];
    for step in 1..=steps {
        let target = max_cmod_m * step as f64 / steps as f64;
        for _ in 0..50 {
            let mut q = DVector::<f64>::zeros(m);
            let mut dq = DVector::<f64>::zeros(m);
            for i in 0..m {
                let (t, dt) = traction(b, penalty, 2.0 * u[i], kappa[i]);
                q[i] = c.spring_n_per_m[i] * u[i] - c.area_m2[i] * t;
                dq[i] = c.spring_n_per_m[i] - 2.0 * c.area_m2[i] * dt;
            }
            let r = &u - &c.a * p - &c.f * &q;
            let cmod = 2.0 * (c.g.dot(&q) + c.g_p * p);
            let mut jac = DMatrix::<f64>::identity(m + 1, m + 1);
            for i in 0..m {
                for k in 0..m {
                    jac[(i, k)] -= c.f[(i, k)] * dq[k];
                }
                jac[(i, m)] = -c.a[i];
                jac[(m, i)] = 2.0 * c.g[i] * dq[i];
            }
            jac[(m, m)] = 2.0 * c.g_p;
            let mut rhs = DVector::<f64>::zeros(m + 1);
            rhs.rows_mut(0, m).copy_from(&(-&r));
            rhs[m] = target - cmod;
            let delta = jac
                .lu()
                .solve(&rhs)
                .expect("the bordered tangent is regular");
            u += delta.rows(0, m);
            p += delta[m];
            if delta.rows(0, m).amax() <= 1e-9 * u.amax().max(1e-12) {
                break;
            }
        }
        for i in 0..m {
            kappa[i] = f64::max(kappa[i], 2.0 * u[i]);
        }
        out.push((target, p));
    }
    out
}

fn gregoire_beam(scene: &Scene) -> Beam {
    let SpecimenSpec::Seb(g) = &scene.specimen else {
        panic!("the example is an SE(B)")
    };
    let mm = |v: f64| 1e-3 * v;
    Beam {
        half_length_m: mm(0.5 * g.length_mm),
        half_span_m: mm(0.5 * g.span_mm),
        depth_m: mm(g.depth_mm),
        notch_m: mm(g.notch_depth_mm),
        thickness_m: mm(g.thickness_mm),
        gauge_half_m: mm(g
            .cmod_gauge_half_distance_mm
            .expect("the example has a gauge")),
        youngs_pa: 1e9 * scene.material.youngs_modulus_gpa,
        poisson: scene.material.poisson_ratio,
        strength_pa: 1e6 * scene.material.strength_mpa,
        fracture_energy_j_m2: scene.material.fracture_energy_j_m2,
    }
}

/// README: the particle model's SE(B) peak within 5 % of this continuum model's (measured
/// 0.4 % below at R = 0.4 mm: 1343 against 1348 N), and the continuum model's own elastic
/// slope within 2 % of the handbook's (measured 1.6 % above; Guinea et al., as in
/// `tests/objectivity.rs`).
#[test]
fn seb_peak_matches_a_continuum_cohesive_model() {
    let set = [
        "packing.radius_mm=0.4".to_string(),
        "loading.max_cmod_mm=0.1".to_string(),
    ];
    let scene = Scene::parse(&example("seb_gregoire2013.json"), &set).expect("scene");
    let beam = gregoire_beam(&scene);
    let fe = curve(&beam, 1e-4, 200);
    let (fe_cmod_m, fe_peak_n) = fe
        .iter()
        .copied()
        .fold((0.0, 0.0), |best, pt| if pt.1 > best.1 { pt } else { best });
    let fe_slope = fe[1].1 / fe[1].0;
    let dem = simulate(&scene, &mut |_| {}).expect("runs").summary;
    let error = dem.peak_force_n / fe_peak_n - 1.0;
    println!(
        "continuum: peak {fe_peak_n:.1} N at CMOD {:.4} mm, slope {:.1} kN/mm; particles: \
         {:.1} N at {:.4} mm ({:+.2} %)",
        1e3 * fe_cmod_m,
        1e-6 * fe_slope,
        dem.peak_force_n,
        dem.cmod_at_peak_mm,
        100.0 * error
    );
    assert!(error.abs() <= 0.05, "{:.2} %", 100.0 * error);
    // The continuum model checked on its own against the handbook.
    let handbook = guinea_slope_n_per_m(
        beam.youngs_pa,
        (
            beam.thickness_m,
            beam.depth_m,
            2.0 * beam.half_span_m,
            beam.notch_m,
        ),
    );
    let fe_error = fe_slope / handbook - 1.0;
    assert!(
        fe_error.abs() <= 0.02,
        "continuum slope {:.2} % off",
        100.0 * fe_error
    );
}

/// The DC(T) of a scene, in metres.
#[derive(Debug, Clone, Copy)]
struct Disk {
    radius_m: f64,
    centre_x_m: f64,
    face_x_m: f64,
    notch_m: f64,
    hole_r_m: f64,
    hole_y_m: f64,
    thickness_m: f64,
    youngs_pa: f64,
    poisson: f64,
}

/// Elastic F–CMOD slope (N/m) of the half DC(T) (y ≥ 0, symmetric about the notch axis) on a
/// voxel mesh of side H: a rigid frictionless pin in the hole, in unilateral contact with the
/// rim (the contact arc found by an active set), moved by δ; the ligament (x ≥ a) on the
/// symmetry plane; CMOD = 2·u_y at the notch mouth on the flat face.
fn dct_slope_n_per_m(d: &Disk) -> f64 {
    let x0 = d.face_x_m;
    let (nx, ny) = (
        ((d.centre_x_m + d.radius_m - x0) / H).ceil() as usize,
        (d.radius_m / H).ceil() as usize,
    );
    let node = |i: usize, j: usize| j * (nx + 1) + i;
    let at = |i: usize, j: usize| (x0 + i as f64 * H, j as f64 * H);
    let kept = |i: usize, j: usize| {
        let (x, y) = (x0 + (i as f64 + 0.5) * H, (j as f64 + 0.5) * H);
        (x - d.centre_x_m).hypot(y) <= d.radius_m && x.hypot(y - d.hole_y_m) >= d.hole_r_m
    };
    let ke = q4_stiffness(plane_strain(d.youngs_pa, d.poisson), d.thickness_m);
    let n = 2 * (nx + 1) * (ny + 1) + 1;
    let pin = n - 1;
    let mut base = Vec::new();
    let mut used = vec![false; (nx + 1) * (ny + 1)];
    for j in 0..ny {
        for i in 0..nx {
            if !kept(i, j) {
                continue;
            }
            let nodes = [
                node(i, j),
                node(i + 1, j),
                node(i + 1, j + 1),
                node(i, j + 1),
            ];
            nodes.iter().for_each(|&m| used[m] = true);
            let dofs: Vec<usize> = nodes.iter().flat_map(|&m| [2 * m, 2 * m + 1]).collect();
            for (r, &dr) in dofs.iter().enumerate() {
                for (s, &ds) in dofs.iter().enumerate() {
                    if dr >= ds {
                        base.push(Triplet::new(dr, ds, ke[r][s]));
                    }
                }
            }
        }
    }
    let stiff = 1e3 * d.youngs_pa * d.thickness_m;
    for (m, &u) in used.iter().enumerate() {
        // Unused nodes and the ligament's uy (symmetry) are held by a stiff spring; so is the
        // pin, whose displacement δ = 1 is imposed by a force on that spring.
        let (i, j) = (m % (nx + 1), m / (nx + 1));
        if !u {
            base.push(Triplet::new(2 * m, 2 * m, stiff));
            base.push(Triplet::new(2 * m + 1, 2 * m + 1, stiff));
        } else if j == 0 && at(i, j).0 >= d.notch_m {
            base.push(Triplet::new(2 * m + 1, 2 * m + 1, stiff));
        }
    }
    base.push(Triplet::new(pin, pin, stiff));
    // Rim nodes: used nodes within one element of the hole, with their outward normals.
    let rim: Vec<(usize, [f64; 2])> = (0..used.len())
        .filter(|&m| used[m])
        .filter_map(|m| {
            let (x, y) = at(m % (nx + 1), m / (nx + 1));
            let r = x.hypot(y - d.hole_y_m);
            (r <= d.hole_r_m + 0.75 * H).then(|| (m, [x / r, (y - d.hole_y_m) / r]))
        })
        .collect();
    // Start with the rim the pin pushes on; drop nodes pulled on, until the set settles.
    let mut active: Vec<bool> = rim.iter().map(|(_, nrm)| nrm[1] > 0.0).collect();
    let contact = stiff;
    loop {
        let mut t = base.clone();
        for ((m, nrm), _) in rim.iter().zip(&active).filter(|(_, a)| **a) {
            // ½k((u − δ e_y)·n)²: node block, node–pin coupling, pin diagonal.
            let (ux, uy) = (2 * m, 2 * m + 1);
            t.push(Triplet::new(ux, ux, contact * nrm[0] * nrm[0]));
            t.push(Triplet::new(uy, ux, contact * nrm[1] * nrm[0]));
            t.push(Triplet::new(uy, uy, contact * nrm[1] * nrm[1]));
            t.push(Triplet::new(pin, ux, -contact * nrm[0] * nrm[1]));
            t.push(Triplet::new(pin, uy, -contact * nrm[1] * nrm[1]));
            t.push(Triplet::new(pin, pin, contact * nrm[1] * nrm[1]));
        }
        let k = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &t).expect("pattern");
        let llt: Llt<usize, f64> = k.sp_cholesky(Side::Lower).expect("positive definite");
        let mut u = Mat::<f64>::zeros(n, 1);
        u[(pin, 0)] = stiff; // δ ≈ 1 on the pin's spring
        llt.solve_in_place(u.as_mut());
        let delta = u[(pin, 0)];
        let forces: Vec<f64> = rim
            .iter()
            .map(|(m, nrm)| {
                // Compression (the pin pushing the rim outward) is a positive closure.
                let gap = (u[(2 * m, 0)]) * nrm[0] + (u[(2 * m + 1, 0)] - delta) * nrm[1];
                -contact * gap
            })
            .collect();
        let next: Vec<bool> = forces.iter().map(|f| *f > 0.0).collect();
        if next == active {
            let p: f64 = forces
                .iter()
                .zip(&rim)
                .zip(&active)
                .filter(|(_, a)| **a)
                .map(|((f, (_, nrm)), _)| f * nrm[1])
                .sum();
            let mouth = node(0, 0);
            let cmod = 2.0 * u[(2 * mouth + 1, 0)];
            return p / cmod;
        }
        active = next;
    }
}

/// README: the DC(T)'s elastic F–CMOD slope at R = 0.35 mm within 5 % of a continuum model with
/// a frictionless rigid pin in unilateral contact (measured 3.1 % below: 39.2 against
/// 40.5 kN/mm; the particle model's pins have friction but let the arms roll).
#[test]
fn dct_elastic_compliance_matches_a_continuum_model() {
    let set = [
        "packing.radius_mm=0.35".to_string(),
        "loading.max_cmod_mm=0.004".to_string(),
    ];
    let scene = Scene::parse(&example("dct_homogeneous.json"), &set).expect("scene");
    let SpecimenSpec::Dct(g) = &scene.specimen else {
        panic!("the example is a DC(T)")
    };
    let mm = |v: f64| 1e-3 * v;
    let disk = Disk {
        radius_m: mm(0.5 * g.diameter_mm),
        centre_x_m: mm(g.load_line_to_back_mm - 0.5 * g.diameter_mm),
        face_x_m: -mm(g.load_line_to_face_mm),
        notch_m: mm(g.notch_length_mm),
        hole_r_m: mm(0.5 * g.hole_diameter_mm),
        hole_y_m: mm(g.hole_offset_mm),
        thickness_m: mm(g.thickness_mm),
        youngs_pa: 1e9 * scene.material.youngs_modulus_gpa,
        poisson: scene.material.poisson_ratio,
    };
    let fe = dct_slope_n_per_m(&disk);
    let s = simulate(&scene, &mut |_| {}).expect("runs").summary;
    let [cmod_mm, force_n] = s.curve[1];
    let dem = force_n / (1e-3 * cmod_mm);
    let error = dem / fe - 1.0;
    println!(
        "DC(T): continuum slope {:.2} kN/mm, particles {:.2} kN/mm ({:+.2} %)",
        1e-6 * fe,
        1e-6 * dem,
        100.0 * error
    );
    assert!(error.abs() <= 0.05, "{:.2} %", 100.0 * error);
}
