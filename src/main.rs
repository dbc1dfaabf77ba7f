//! The `kle3` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use kle3::demo::{self, DemoSettings};

/// `println!` that ends the program quietly when stdout is closed (`kle3 list | head`): every
/// output file is written before anything is printed, so nothing is lost. Any other write
/// error (`kle3 schema > file` on a full disk) is an error, exit code 1: it used to be ignored,
/// leaving a truncated file and exit code 0.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let mut stdout = std::io::stdout();
        let written = writeln!(stdout, $($t)*).and_then(|()| stdout.flush());
        if let Err(e) = written {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
            eprintln!("error: cannot write the standard output: {e}");
            std::process::exit(1);
        }
    }};
}

/// The most cycles `kle3 bench` times in one run (its per-cycle records stay in memory; at
/// ≈ 50 µs a cycle, 10⁷ take about 8 minutes).
const MAX_BENCH_CYCLES: usize = 10_000_000;

/// A count option's parser: an integer from 1 to `max`, refused by clap with the option's name
/// and the range otherwise (`--cycles 0`, `--trials 0` used to become 1 silently).
fn count(max: usize) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..=max as u64)
}

/// kle3: safe active data acquisition for robots (KL-ergodic exploration from equilibrium).
#[derive(Parser, Debug)]
#[command(name = "kle3", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Balance the nonlinear cart double pendulum with LQR from a perturbed start (500 Hz, RK4)
    /// and write its trajectory.
    Demo {
        /// Simulated duration \[s\].
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
        duration: f64,
        /// Initial angle of link 1 from upright \[rad\].
        #[arg(long, default_value_t = 0.15, allow_negative_numbers = true)]
        theta1: f64,
        /// Initial angle of link 2 from upright \[rad\].
        #[arg(long, default_value_t = -0.1, allow_negative_numbers = true)]
        theta2: f64,
        /// LQR weight on the cart position (the paper's 0 has no stabilising solution).
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        q_cart: f64,
        /// Output folder (trajectory.csv goes there).
        #[arg(long, default_value = "runs/demo")]
        out: PathBuf,
    },
    /// KL-E3 on a planar point robot held at the origin by LQR, covering a two-bump target,
    /// against LQR alone: trajectories (CSV) and a summary (JSON).
    Explore {
        /// Control cycles (0.02 s each), 1 to 10 000 000.
        #[arg(long, default_value_t = 2000, value_parser = count(kle3::explore_demo::MAX_STEPS))]
        steps: usize,
        /// Output folder.
        #[arg(long, default_value = "runs/explore")]
        out: PathBuf,
    },
    /// Run an experiment file: KL-E3 and its baselines on the same seeds; writes config.toml,
    /// trajectory.csv, baseline_<label>.csv, dataset.csv, summary.json and SVG plots.
    Run {
        /// The experiment (TOML).
        config: PathBuf,
        /// Output folder (default runs/<name>-<time>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Trials (overrides [run] trials), at least 1.
        #[arg(long, value_parser = count(usize::MAX))]
        trials: Option<usize>,
        /// Seed of trial 0 (overrides [run] seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Set a value as if written in the file: `--set model.file=other.json`,
        /// `--set explore.kl_weight=50` (TOML values; paths relative to the file). Repeatable.
        #[arg(long = "set", value_name = "SECTION.FIELD=VALUE")]
        set: Vec<String>,
    },
    /// Train a linear policy by augmented random search (ARS V2-t) from a training file
    /// (`[world]`, `[reward]`, `[train]`); writes policy.json (for `[policy] type =
    /// "ars_linear"`), dataset.csv (for `[model] type = "least_squares"`), training.csv/.svg,
    /// evaluation.csv and summary.json.
    Train {
        /// The training file (TOML).
        config: PathBuf,
        /// Output folder (default runs/<name>-<time>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Set a value as if written in the file (as `kle3 run --set`):
        /// `--set train.iterations=5`. Repeatable.
        #[arg(long = "set", value_name = "SECTION.FIELD=VALUE")]
        set: Vec<String>,
    },
    /// One column of several runs' trajectories, mean ± std over each series' runs: writes
    /// OUT.svg and OUT.json (the final value's mean, std and every run's) and prints them.
    Compare {
        /// Output path without extension.
        out: PathBuf,
        /// The column (e.g. `rootx`, `min_delta`).
        #[arg(long)]
        column: String,
        /// Subtract each run's first value (an integrated velocity from a position).
        #[arg(long)]
        relative: bool,
        /// Log-scale y axis.
        #[arg(long)]
        log: bool,
        /// The figure's title.
        #[arg(long, default_value = "")]
        title: String,
        /// A series `LABEL=DIR:FILE` (DIR/trial_*/FILE, or DIR/FILE without trial folders);
        /// give one per series.
        #[arg(long = "series", required = true)]
        series: Vec<String>,
    },
    /// Print a JSON Schema of the experiment file (for TOML editors: taplo / Even Better TOML
    /// complete and check fields as you type), generated from the structs the parser reads.
    Schema,
    /// Build everything an experiment file describes, run nothing.
    Validate {
        /// The experiment (TOML).
        config: PathBuf,
        /// Set a value as if written in the file (as `kle3 run --set`). Repeatable.
        #[arg(long = "set", value_name = "SECTION.FIELD=VALUE")]
        set: Vec<String>,
    },
    /// Every type of every role, with its parameters (built-in, and from the plugins given).
    List {
        /// Plugin libraries (names or paths) whose types to list too.
        #[arg(long = "plugin")]
        plugins: Vec<String>,
    },
    /// Time the control cycle an experiment file describes: median and p90 in µs.
    Bench {
        /// The experiment (TOML).
        config: PathBuf,
        /// Planning cycles to time, 1 to 10 000 000.
        #[arg(long, default_value_t = 2000, value_parser = count(MAX_BENCH_CYCLES))]
        cycles: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Write the first timed cycle's data and results (linear-model experiments) as JSON
        /// to this file, for `tools/bench/cycle_peers.py`.
        #[arg(long)]
        export: Option<PathBuf>,
        /// Write every timed cycle (wall time, each stage, the line search's counts) as one CSV
        /// row to this file, in the order the cycles ran.
        #[arg(long, value_name = "FILE.csv")]
        trace: Option<PathBuf>,
        /// Set a value as if written in the file (as `kle3 run --set`). Repeatable.
        #[arg(long = "set", value_name = "SECTION.FIELD=VALUE")]
        set: Vec<String>,
        /// Time the experiment (A) against the same with these values too (B), in alternating
        /// blocks of cycles in one process, and print both and the ratios B/A. Repeatable.
        #[arg(long = "against", value_name = "SECTION.FIELD=VALUE")]
        against: Vec<String>,
        /// Cycles per block with --against, at least 1.
        #[arg(long, default_value_t = 50, value_parser = count(usize::MAX))]
        block: usize,
    },
    /// Show a URDF robot's tree, masses, limits and actuation, and its mass matrix, bias forces,
    /// ABA accelerations and Jacobians at a state (zeros by default).
    Inspect {
        /// The URDF file.
        urdf: PathBuf,
        /// Robot config (TOML: actuators, armature, stiffness, damping).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Joint positions, comma-separated, one per joint in tree order.
        #[arg(long, allow_hyphen_values = true)]
        q: Option<String>,
        /// Joint velocities.
        #[arg(long, allow_hyphen_values = true)]
        v: Option<String>,
        /// Joint torques/forces for ABA.
        #[arg(long, allow_hyphen_values = true)]
        tau: Option<String>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

/// Prints a command's text (stdout) or its error (stderr) and gives the exit code.
fn finish(result: Result<String, String>) -> ExitCode {
    match result {
        Ok(text) => {
            out!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            config,
            out,
            trials,
            seed,
            set,
        } => {
            let result = kle3::experiment::Experiment::load_with(&config, &set).map_err(|e| e.to_string()).and_then(|exp| {
                // The output folder exists and is writable before anything is simulated.
                let out = match out {
                    Some(o) => kle3::experiment::outputs::reserve_out(&o, false),
                    None => kle3::experiment::outputs::reserve_out(&exp.default_out(), true),
                }
                .map_err(|e| e.to_string())?;
                // Ctrl-C stops the trials at the next step; what ran is written as usual.
                let _ = ctrlc::set_handler(|| kle3::experiment::INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed));
                let n = trials.unwrap_or(exp.run.trials);
                let bar = indicatif::ProgressBar::new((exp.runs_per_trial() * n * exp.steps()) as u64);
                bar.set_style(
                    indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} steps ({eta} left)").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                let report = exp.run_with(trials, seed, &|| bar.inc(1)).map_err(|e| e.to_string())?;
                bar.finish_and_clear();
                let stale = exp.write_outputs(&report, &out).map_err(|e| e.to_string())?;
                for w in report.warnings() {
                    eprintln!("warning: {w}");
                }
                if let Some(note) = kle3::experiment::outputs::stale_note(&out, &stale) {
                    eprintln!("note: {note}");
                }
                Ok(format!(
                    "{}: {} trial(s) in {:.2} s wall (means over trials; effort = mean |u|)\n{}  written: {} (summary.json has every number)",
                    config.display(),
                    report.trials.len(),
                    report.wall_seconds,
                    report.table(),
                    out.display()
                ))
            });
            finish(result)
        }
        Command::Bench {
            config,
            cycles,
            json,
            export,
            trace,
            set,
            against,
            block,
        } if !against.is_empty() => {
            if export.is_some() || trace.is_some() {
                let flag = if export.is_some() {
                    "--export"
                } else {
                    "--trace"
                };
                return finish(Err(format!(
                    "{flag} times one experiment: it cannot be combined with --against"
                )));
            }
            let both: Vec<String> = set.iter().chain(&against).cloned().collect();
            let load = |set: &[String]| {
                kle3::experiment::Experiment::load_with(&config, set).map_err(|e| e.to_string())
            };
            let name = config.display().to_string();
            finish(load(&set).and_then(|a| {
                // A loaded: an error in B's values is one of --against's.
                let b = load(&both).map_err(|m| {
                    against.iter().fold(m, |m, v| {
                        m.replace(&format!("--set {v}:"), &format!("--against {v}:"))
                    })
                })?;
                let c = a
                    .bench_against(&b, cycles, block)
                    .map_err(|e| e.to_string())?;
                Ok(if json {
                    c.json(&name, &against).to_string()
                } else {
                    c.table(&name, &against)
                })
            }))
        }
        Command::Bench {
            config,
            cycles,
            json,
            export,
            trace,
            set,
            ..
        } => {
            let name = config.display().to_string();
            finish(
                kle3::experiment::Experiment::load_with(&config, &set)
                    .map_err(|e| e.to_string())
                    .and_then(|exp| exp.bench_cycles(cycles).map_err(|e| e.to_string()))
                    .and_then(|t| {
                        if let Some(path) = &export {
                            t.linear_cycle
                                .clone()
                                .and_then(|v| {
                                    kle3::experiment::outputs::write_atomic(
                                        path,
                                        v.to_string().as_bytes(),
                                    )
                                })
                                .map_err(|e| format!("--export: {e}"))?;
                        }
                        if let Some(path) = &trace {
                            kle3::experiment::outputs::write_atomic(path, t.trace_csv().as_bytes())
                                .map_err(|e| format!("--trace: {e}"))?;
                        }
                        Ok(if json {
                            t.json(&name).to_string()
                        } else {
                            format!("{}\n{}", t.line(&name), t.stage_table())
                        })
                    }),
            )
        }
        Command::Train { config, out, set } => {
            let result = kle3::experiment::train::TrainJob::load_with(&config, &set).map_err(|e| e.to_string()).and_then(|job| {
                let out = match out {
                    Some(o) => kle3::experiment::outputs::reserve_out(&o, false),
                    None => kle3::experiment::outputs::reserve_out(&job.default_out(), true),
                }
                .map_err(|e| e.to_string())?;
                let _ = ctrlc::set_handler(|| kle3::experiment::INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed));
                let bar = indicatif::ProgressBar::new(job.settings.iterations as u64);
                bar.set_style(
                    indicatif::ProgressStyle::with_template("{bar:40} iteration {pos}/{len} ({eta} left) {msg}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                let report = job.run(&mut |it| {
                    bar.set_message(format!("reward {:.3}", it.eval_reward));
                    bar.inc(1);
                    !kle3::experiment::INTERRUPT.load(std::sync::atomic::Ordering::Relaxed)
                })?;
                bar.finish_and_clear();
                let s = job.write(&report, &out)?;
                Ok(format!(
                    "{}: {} ARS iterations in {:.2} s wall; reward of the policy {:.4} → {:.4} (survived {} of {} steps); {} data rows\n  written: {}",
                    config.display(),
                    s["iterations"],
                    report.wall_seconds,
                    s["first_eval_reward"].as_f64().unwrap_or(f64::NAN),
                    s["final_eval_reward"].as_f64().unwrap_or(f64::NAN),
                    s["final_eval_steps"],
                    s["episode_steps"],
                    s["dataset_rows"],
                    out.display()
                ))
            });
            finish(result)
        }
        Command::Schema => {
            let schema = kle3::experiment::schema::experiment_schema();
            out!(
                "{}",
                serde_json::to_string_pretty(&schema).unwrap_or_default()
            );
            ExitCode::SUCCESS
        }
        Command::Compare {
            out,
            column,
            relative,
            log,
            title,
            series,
        } => {
            let r = series
                .iter()
                .map(|s| kle3::experiment::compare::Series::parse(s))
                .collect::<Result<Vec<_>, _>>()
                .and_then(|ss| {
                    kle3::experiment::compare::compare(&out, &title, &column, relative, log, &ss)
                });
            match r {
                Ok(v) => {
                    let mut text = format!(
                        "{}{column}{} at the end (mean ± std over runs)",
                        if title.is_empty() {
                            String::new()
                        } else {
                            format!("{title}: ")
                        },
                        if relative { " − its start" } else { "" }
                    );
                    if let Some(m) = v["series"].as_object() {
                        // In the order the series were given, not the object's sorted keys.
                        let order = v["order"].as_array().into_iter().flatten();
                        let labels = order.filter_map(|l| l.as_str());
                        for (label, s) in labels.filter_map(|l| m.get(l).map(|s| (l, s))) {
                            let rows: Vec<u64> = s["rows_per_run"]
                                .as_array()
                                .map(|a| a.iter().filter_map(|r| r.as_u64()).collect())
                                .unwrap_or_default();
                            let (fewest, most) = (
                                rows.iter().min().copied().unwrap_or(0),
                                rows.iter().max().copied().unwrap_or(0),
                            );
                            let shorter = match fewest == most {
                                true => String::new(),
                                false => format!(
                                    "; runs of {fewest}–{most} rows, compared over the first {fewest}"
                                ),
                            };
                            text.push_str(&format!(
                                "\n  {label:<28} {:>10.4} ± {:<8.4} at t = {} ({} run(s); any run at any time {:.4} … {:.4}{shorter})",
                                s["final_mean"].as_f64().unwrap_or(f64::NAN),
                                s["final_std"].as_f64().unwrap_or(f64::NAN),
                                s["t_final"].as_f64().unwrap_or(f64::NAN),
                                s["runs"],
                                s["min"].as_f64().unwrap_or(f64::NAN),
                                s["max"].as_f64().unwrap_or(f64::NAN)
                            ));
                        }
                    }
                    out!(
                        "{text}\n  written: {}.svg, {}.json",
                        out.display(),
                        out.display()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Validate { config, set } => {
            match kle3::experiment::Experiment::load_with(&config, &set) {
                Ok(exp) => {
                    let rho = match exp.closed_loop_radius {
                        (r, true) => format!("diverges; spectral radius at x(0) {r:.6}"),
                        (r, false) if r.is_nan() => {
                            "spectral radius not known: its eigenvalues did not converge".into()
                        }
                        (r, false) => format!("spectral radius {r:.6}"),
                    };
                    out!(
                        "{}: valid (the policy's sampled closed loop on the world at dt = {} s, 5 s after x(0): {rho})",
                        config.display(),
                        exp.explore.dt
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::List { plugins } => {
            use kle3::experiment as x;
            let mut loaded: Vec<kle3::kle3_core::plugin::LoadedPlugin> = Vec::new();
            for spec in &plugins {
                let Some(path) = x::find_plugin(spec, std::path::Path::new(".")) else {
                    eprintln!("error: plugin `{spec}` not found (a path, or a library name beside the kle3 executable or in KLE3_PLUGIN_PATH)");
                    return ExitCode::FAILURE;
                };
                match x::load_plugin(&path, &loaded) {
                    Ok(p) => loaded.push(p),
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::FAILURE;
                    }
                }
            }
            out!("{}", x::registry::list_text(&loaded).trim_end_matches('\n'));
            ExitCode::SUCCESS
        }
        Command::Explore { steps, out } => finish(kle3::explore_demo::compare(steps, &out)),
        Command::Inspect {
            urdf,
            config,
            q,
            v,
            tau,
            json,
        } => finish(kle3::inspect::inspect(
            &urdf,
            config.as_deref(),
            q.as_deref(),
            v.as_deref(),
            tau.as_deref(),
            json,
        )),
        Command::Demo {
            duration,
            theta1,
            theta2,
            q_cart,
            out,
        } => {
            let settings = DemoSettings {
                duration,
                initial_angles: [theta1, theta2],
                q_cart,
                ..DemoSettings::default()
            };
            let csv = out.join("trajectory.csv");
            match demo::run(&settings, Some(&csv)) {
                Ok(r) => {
                    match r.balanced() {
                        true => out!(
                            "cart double pendulum balanced by LQR (500 Hz, RK4, {duration} s)"
                        ),
                        false if r.v_end < r.v_start => out!(
                            "cart double pendulum under LQR (500 Hz, RK4, {duration} s): not balanced yet — |theta1| + |theta2| = {:.3} rad at the end (balanced: < {} rad), V falling; a longer --duration",
                            r.final_angle,
                            kle3::demo::DemoReport::BALANCED_RAD
                        ),
                        false => out!(
                            "cart double pendulum under LQR (500 Hz, RK4, {duration} s): NOT balanced — |theta1| + |theta2| = {:.3} rad at the end and V rose; the start is outside what the linear design holds",
                            r.final_angle,
                        ),
                    }
                    out!(
                        "  closed-loop spectral abscissa   {:+.3} 1/s",
                        r.closed_loop_abscissa
                    );
                    out!("  largest |theta|                 {:.4} rad", r.max_angle);
                    out!(
                        "  |theta1| + |theta2| at the end  {:.2e} rad",
                        r.final_angle
                    );
                    out!(
                        "  V start -> end                  {:.4e} -> {:.4e}",
                        r.v_start,
                        r.v_end
                    );
                    out!("  largest |force|                 {:.2} N", r.max_force);
                    out!(
                        "  {} steps in {:.1} ms wall ({:.0}x real time)",
                        r.steps,
                        r.wall_seconds * 1e3,
                        duration / r.wall_seconds.max(1e-12)
                    );
                    out!("  trajectory: {}", csv.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}
