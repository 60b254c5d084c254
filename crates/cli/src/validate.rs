//! `fracfit validate`: the seed's Tables 1–5 side by side with ours.

use std::time::Instant;

use anyhow::Result;
use clap::Args;
use fracfit_specimen::validation::{
    AxialRow, CantileverRow, Table5Row, axial_rows, cantilever_rows, relative_error, table5_rows,
};
use serde::Serialize;

/// Options of `fracfit validate`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Print one JSON object `{ "axial": [...], "cantilever": [...], "table5": [...] }`
    /// instead of the tables.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Serialize)]
struct Report {
    axial: Vec<AxialRow>,
    cantilever: Vec<CantileverRow>,
    table5: Vec<Table5Row>,
    wall_s: f64,
}

/// Runs every validation scene and prints the report.
pub fn run(args: &ValidateArgs) -> Result<()> {
    let start = Instant::now();
    let (axial, cantilever, table5) = (axial_rows()?, cantilever_rows()?, table5_rows()?);
    let report = Report {
        axial,
        cantilever,
        table5,
        wall_s: start.elapsed().as_secs_f64(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_axial(&report.axial);
        print_cantilever(&report.cantilever);
        print_table5(&report.table5);
        println!("\nwall time: {:.2} s", report.wall_s);
    }
    Ok(())
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.prec$}"))
}

fn print_axial(rows: &[AxialRow]) {
    println!("Tables 1–2: uniform axial compression, plane strain (units; σy = 0.001)");
    println!(
        "{:<10} {:>5} {:>4} {:>6} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "arrange",
        "scale",
        "kn",
        "ks",
        "balls",
        "E_dem",
        "E_theory",
        "E_seed",
        "E_err%",
        "ν_dem",
        "ν_theory",
        "ν_seed",
        "|Δν|"
    );
    for r in rows {
        println!(
            "{:<10} {:>5} {:>4} {:>6} {:>6} {:>8.4} {:>8.4} {:>8} {:>8.3} {:>8.4} {:>8.4} {:>8} {:>8.4}",
            r.arrangement,
            r.scale,
            r.kn,
            r.ks,
            r.particles,
            r.e_dem,
            r.e_theory,
            opt(r.e_seed, 3),
            100.0 * relative_error(r.e_dem, r.e_theory),
            r.nu_dem,
            r.nu_theory,
            opt(r.nu_seed, 3),
            (r.nu_dem - r.nu_theory).abs()
        );
    }
}

fn print_cantilever(rows: &[CantileverRow]) {
    println!("\nTables 3–4: cantilever, plane stress (units; P = 1e-4, thickness 1)");
    println!(
        "{:<10} {:>3} {:>3} {:>5} {:>5} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10} {:>8}",
        "arrange",
        "ref",
        "kn",
        "ks",
        "balls",
        "W",
        "L",
        "δ_dem",
        "δ_slender",
        "δ_timosh",
        "δ_seed",
        "err_T%"
    );
    for r in rows {
        println!(
            "{:<10} {:>3} {:>3} {:>5} {:>5} {:>9.6} {:>9.6} {:>10.4e} {:>10.4e} {:>10.4e} {:>10} {:>8.2}",
            r.arrangement,
            r.refinement,
            r.kn,
            r.ks,
            r.particles,
            r.width,
            r.length,
            r.tip_displacement_dem,
            r.tip_displacement_slender,
            r.tip_displacement_timoshenko,
            r.seed_dem
                .map_or_else(|| "-".into(), |x| format!("{x:.4e}")),
            100.0 * relative_error(r.tip_displacement_dem, r.tip_displacement_timoshenko)
        );
    }
}

fn print_table5(rows: &[Table5Row]) {
    println!("\nTable 5: contact properties at R = 0.35 mm, t = 50 mm (stiffness in GN/m)");
    println!(
        "{:<4} {:<9} {:<6} {:>5} {:>7} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>7}",
        "case",
        "phase",
        "plane",
        "ν",
        "E_GPa",
        "Kn",
        "Kn_seed",
        "Ks",
        "Ks_seed",
        "S_N",
        "S_seed",
        "match"
    );
    for r in rows {
        println!(
            "{:<4} {:<9} {:<6} {:>5.2} {:>7.1} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>8.2} {:>8.2} {:>7}",
            r.case,
            r.phase,
            r.plane,
            r.poisson_ratio,
            r.youngs_modulus_gpa,
            r.kn_n_per_m / 1e9,
            r.seed_kn_n_per_m / 1e9,
            r.ks_n_per_m / 1e9,
            r.seed_ks_n_per_m / 1e9,
            r.bond_strength_n,
            r.seed_bond_strength_n,
            if r.matches_seed { "yes" } else { "NO" }
        );
    }
}
