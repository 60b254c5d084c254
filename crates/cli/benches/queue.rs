//! The job queue's throughput across processes: one API process (`serve --workers 0`) and
//! 1, 2 and 3 worker processes (`worker --workers 1`) on one store, SQLite file and
//! PostgreSQL (a throwaway cluster), all real processes on local ports. 20 clients submit
//! short simulations (some tens of ms each); the figure is jobs finished per minute, with
//! the ratio to one worker process in the same run, and `GET /healthz`'s p50 and p99
//! latency on the API process while every worker is busy.
//!
//! `cargo bench -p fracfit-cli --bench queue` (`-- --jobs N` to change the 240 jobs per run).

#[path = "../tests/support/procs.rs"]
mod procs;

use std::time::{Duration, Instant};

use fracfit_store::{DatabaseUrl, JobState, Store};

/// A fresh store's URL on `backend`.
fn fresh(backend: &str, run: usize) -> String {
    match backend {
        "postgres" => fracfit_pgtest::database(),
        _ => {
            let dir =
                std::env::temp_dir().join(format!("fracfit-queue-bench-{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("temp dir");
            format!("sqlite://{}", dir.join(format!("run{run}.db")).display())
        }
    }
}

struct Figures {
    wall_s: f64,
    healthz_ms: Vec<f64>,
}

/// One run: `workers` worker processes, `jobs` jobs from 20 clients.
fn run(url: &str, workers: usize, jobs: usize, tag: &str) -> Figures {
    let token = procs::token(url);
    let api = procs::api(url, &format!("{tag}-api"));
    let _workers: Vec<procs::Proc> = (0..workers)
        .map(|k| procs::worker(url, &format!("{tag}-w{k}"), 1, 30.0))
        .collect();
    let rt = procs::runtime();
    let parsed: DatabaseUrl = url.parse().expect("url");
    let store = rt.block_on(Store::connect(&parsed)).expect("store");
    let start = Instant::now();
    let clients: Vec<_> = (0..20)
        .map(|c| {
            let (token, port) = (token.clone(), api.port);
            std::thread::spawn(move || {
                for k in (c..jobs).step_by(20) {
                    let key = format!("{c}-{k}");
                    procs::submit_anywhere(&[port], 0, &token, &key, k);
                }
            })
        })
        .collect();
    // Health while the workers are busy.
    let mut healthz_ms = Vec::new();
    for _ in 0..200 {
        let t = Instant::now();
        let (status, _) = procs::get(api.port, "/healthz").expect("healthz");
        assert_eq!(status, 200);
        healthz_ms.push(t.elapsed().as_secs_f64() * 1e3);
        std::thread::sleep(Duration::from_millis(5));
    }
    for c in clients {
        c.join().expect("client");
    }
    loop {
        let counts = rt.block_on(store.counts()).expect("counts");
        let ended: i64 = counts
            .iter()
            .filter(|(s, _)| s.is_terminal())
            .map(|c| c.1)
            .sum();
        let failed = counts
            .iter()
            .find(|(s, _)| *s == JobState::Failed)
            .map_or(0, |c| c.1);
        assert_eq!(failed, 0, "{counts:?}");
        if ended as usize == jobs {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(900), "{counts:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
    healthz_ms.sort_by(f64::total_cmp);
    Figures {
        wall_s: start.elapsed().as_secs_f64(),
        healthz_ms,
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[k]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let jobs = args
        .iter()
        .position(|a| a == "--jobs")
        .and_then(|k| args.get(k + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(240);
    println!(
        "{jobs} short simulations per run; 20 clients; 1 API process; worker processes of 1 thread"
    );
    println!(
        "{:<9} {:>7} {:>8} {:>9} {:>8} {:>12} {:>12}",
        "backend", "workers", "wall s", "jobs/min", "ratio", "healthz p50", "healthz p99"
    );
    let mut run_no = 0;
    for backend in ["sqlite", "postgres"] {
        let mut base = None;
        for workers in 1..=3 {
            run_no += 1;
            let url = fresh(backend, run_no);
            let f = run(&url, workers, jobs, &format!("{backend}{workers}"));
            let per_min = jobs as f64 / f.wall_s * 60.0;
            let ratio = per_min / *base.get_or_insert(per_min);
            println!(
                "{backend:<9} {workers:>7} {:>8.2} {per_min:>9.0} {ratio:>8.2} {:>9.2} ms {:>9.2} ms",
                f.wall_s,
                percentile(&f.healthz_ms, 0.5),
                percentile(&f.healthz_ms, 0.99)
            );
        }
    }
}
