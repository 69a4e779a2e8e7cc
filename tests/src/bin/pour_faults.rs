//! `pour-faults`: runs the fault suite (`tests::faults`) and prints its
//! table for BENCHMARKS.md, or one JSON object per case with `--json`.
//! `--only SUBSTRING` runs the cases whose name contains it.

use tests::faults;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .cloned();
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("pour-faults [--json] [--only SUBSTRING]: the fault suite, one pour per fault");
        return;
    }
    let mut results = Vec::new();
    let mut failed = false;
    for (k, case) in faults::cases().iter().enumerate() {
        if only
            .as_ref()
            .is_some_and(|o| !case.name.contains(o.as_str()))
        {
            continue;
        }
        let instance = format!("faults{}-{k}", std::process::id());
        eprintln!("pour-faults: {} ...", case.name);
        match faults::run(case, &instance) {
            Ok(r) => {
                if json {
                    println!(
                        "{}",
                        serde_json::json!({
                            "case": case.name,
                            "exit_code": r.exit_code,
                            "detection_ms": r.detection_ms,
                            "reported_after_ms": r.reported_after_ms,
                            "overpour_pct": r.overpour_pct,
                            "next_pour_done": r.next_pour_done,
                            "summary": r.summary,
                        })
                    );
                }
                results.push(r);
            }
            Err(e) => {
                eprintln!("pour-faults: {}: {e}", case.name);
                failed = true;
            }
        }
    }
    if !json {
        print!("{}", faults::markdown(&results));
    }
    if failed {
        std::process::exit(1);
    }
}
