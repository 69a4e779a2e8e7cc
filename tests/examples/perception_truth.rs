//! `cargo run --release -p tests --example perception_truth -- [--seeds A-B]
//! [--drinks a,b] [--containers a,b] [--cameras 1,2] [--failures DIR]
//! [--old-world] [--by-level]`:
//! perception against render truth, per drink x container x camera, on
//! perturbation seeds A-B (default 1000-1009: evaluation seeds, nothing was
//! tuned on them; tune on seeds below 1000). Prints BENCHMARKS.md's table:
//! liquid level |error| p50/p95/max, foam top p95/max and the empty
//! container's read p95/max, % of the container's height, against the
//! goals (1.0, 2.0 and 1.0 %), and every frame past a goal (saved as a PNG
//! in DIR when given). `--old-world`: the same seeds' camera poses, light
//! and noise, but the ideal lens and the nominal container (the world
//! before issue 8), for the figures beside. `--by-level`: then a second
//! table, the mean signed liquid error (read less truth) per level
//! rendered, with and without a head: perception's bias, not its spread. Cases run on every core but one's worth of threads
//! (`PERCEPTION_TRUTH_THREADS`, default 2).

use std::path::PathBuf;
use std::sync::Mutex;

use clap::Parser;
use tests::render_truth::{self, percentile, Case, CaseErrors, LevelRead};

/// Perception against render truth per drink x container x camera on
/// perturbation seeds (evaluation seeds 1000 and up by default; tune on
/// seeds below 1000). PERCEPTION_TRUTH_THREADS sets the threads (default 2).
#[derive(Parser)]
struct Args {
    /// Perturbation seeds: a range `A-B` or a list `A,B`.
    #[arg(long, default_value = "1000-1009")]
    seeds: String,
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "coke,sprite,mtn-dew,beer,water"
    )]
    drinks: Vec<String>,
    #[arg(long, value_delimiter = ',', default_value = "cup,measuring-cup,bowl")]
    containers: Vec<String>,
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    cameras: Vec<String>,
    /// Save every frame past a goal here, as a PNG.
    #[arg(long)]
    failures: Option<PathBuf>,
    /// The same seeds' poses, light and noise, but the ideal lens and the
    /// nominal container (the world before issue 8).
    #[arg(long)]
    old_world: bool,
    /// A second table: the mean signed liquid error per level rendered.
    #[arg(long)]
    by_level: bool,
}

fn seeds(text: &str) -> Result<Vec<u64>, String> {
    let parse = |s: &str| {
        s.trim()
            .parse::<u64>()
            .map_err(|e| format!("--seeds {text}: {e}"))
    };
    if let Some((a, b)) = text.split_once('-') {
        return Ok((parse(a)?..=parse(b)?).collect());
    }
    text.split(',').map(parse).collect()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

fn main() -> Result<(), String> {
    let args = Args::parse();
    let seeds = seeds(&args.seeds)?;
    let (drinks, containers, cameras) = (args.drinks, args.containers, args.cameras);
    let failures_dir = args.failures;
    let (old_world, by_level) = (args.old_world, args.by_level);
    let threads: usize = std::env::var("PERCEPTION_TRUTH_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2)
        .max(1);
    let mut cells = Vec::new();
    for container in &containers {
        for camera in &cameras {
            for drink in &drinks {
                cells.push((drink.clone(), container.clone(), camera.clone()));
            }
        }
    }
    let jobs: Vec<Case> = cells
        .iter()
        .flat_map(|(drink, container, camera)| {
            seeds.iter().map(move |&seed| Case {
                drink: drink.clone(),
                container: container.clone(),
                camera: camera.clone(),
                seed,
                old_world,
            })
        })
        .collect();
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<(Case, Result<CaseErrors, String>)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let job = {
                    let Ok(mut k) = next.lock() else { return };
                    let Some(job) = jobs.get(*k) else { return };
                    *k += 1;
                    job.clone()
                };
                let result = render_truth::run_case(&job, failures_dir.as_deref());
                if let Ok(mut r) = results.lock() {
                    r.push((job, result));
                }
            });
        }
    });
    let results = results.into_inner().map_err(|e| e.to_string())?;
    println!(
        "| container | camera | drink | seeds | frames | liquid p50 % | liquid p95 % | liquid max % | foam p95 % | foam max % | empty p95 % | empty max % | invalid | past a goal | bias without foam % | liquid p95 without foam % |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut all = CaseErrors::default();
    let mut by_level_rows = Vec::new();
    for (drink, container, camera) in &cells {
        let mut cell = CaseErrors::default();
        for (case, result) in &results {
            if (&case.drink, &case.container, &case.camera) != (drink, container, camera) {
                continue;
            }
            match result {
                Ok(e) => cell.absorb(e),
                Err(e) => return Err(format!("{case:?}: {e}")),
            }
        }
        print_row(
            [container.as_str(), camera.as_str(), drink.as_str()],
            seeds.len(),
            &cell,
        );
        by_level_rows.push(([container, camera, drink], cell.liquid_reads.clone()));
        all.absorb(&cell);
    }
    print_row(["all", "all", "all"], seeds.len(), &all);
    println!(
        "\ngoals: liquid p95 <= {:.1} %, foam top p95 <= {:.1} %, empty read <= {:.1} % of the height",
        render_truth::LIQUID_GOAL_PCT,
        render_truth::FOAM_GOAL_PCT,
        render_truth::EMPTY_GOAL_PCT
    );
    if by_level {
        print_by_level(&by_level_rows);
    }
    let mut failures = all.failures;
    failures.sort();
    for line in &failures {
        eprintln!("past a goal: {line}");
    }
    Ok(())
}

/// The mean signed liquid error per level rendered, with and without a
/// head, a line per drink x container x camera and level.
fn print_by_level(rows: &[([&String; 3], Vec<LevelRead>)]) {
    println!("\n| container | camera | drink | level % | mean read - truth % without foam | frames | mean read - truth % under a head | frames |");
    println!("|---|---|---|---|---|---|---|---|");
    for ([container, camera, drink], frames) in rows {
        let mut levels: Vec<f64> = frames.iter().map(|f| f.level_pct).collect();
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        for level in levels {
            let of = |foam: bool| -> Vec<f64> {
                frames
                    .iter()
                    .filter(|f| f.level_pct == level && f.under_head == foam)
                    .map(|f| f.error_pct)
                    .collect()
            };
            let cell = |v: &[f64]| {
                if v.is_empty() {
                    "- | 0".to_string()
                } else {
                    format!("{:+.2} | {}", mean(v), v.len())
                }
            };
            println!(
                "| {container} | {camera} | {drink} | {level:.0} | {} | {} |",
                cell(&of(false)),
                cell(&of(true))
            );
        }
    }
}

/// One line of the table: the row's labels, then its figures.
fn print_row(labels: [&str; 3], seeds: usize, e: &CaseErrors) {
    let liquid = e.liquid_pct();
    println!(
        "| {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} | {:+.2} | {:.2} |",
        labels[0],
        labels[1],
        labels[2],
        seeds,
        liquid.len() + e.invalid,
        percentile(&liquid, 0.5),
        percentile(&liquid, 0.95),
        percentile(&liquid, 1.0),
        percentile(&e.foam_pct, 0.95),
        percentile(&e.foam_pct, 1.0),
        percentile(&e.empty_pct, 0.95),
        percentile(&e.empty_pct, 1.0),
        e.invalid,
        e.failures.len(),
        mean(&e.liquid_bias_pct()),
        percentile(&e.clear_liquid_pct(), 0.95)
    );
}
