//! `cosim-run`: see `cosim-run --help`.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::process::ExitCode;

use cosim_runner::cli::{self, Command, RunArgs, Sink};
use cosim_runner::{bench, logcap, output, Error, Fmu, Result};

fn write_to(sink: &Sink, what: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> Result<()> {
    match sink {
        Sink::Stdout => {
            let stdout = io::stdout();
            let mut lock = stdout.lock();
            what(&mut lock).map_err(|source| Error::Write {
                path: "stdout".into(),
                source,
            })
        }
        Sink::File(path) => {
            let file = File::create(path).map_err(|source| Error::Write {
                path: path.clone(),
                source,
            })?;
            let mut w = BufWriter::new(file);
            what(&mut w).and_then(|()| w.flush()).map_err(|source| Error::Write {
                path: path.clone(),
                source,
            })
        }
    }
}

fn run(args: &RunArgs) -> Result<()> {
    let fmus = [
        Fmu::load_with(&args.fmus[0], &args.limits)?,
        Fmu::load_with(&args.fmus[1], &args.limits)?,
    ];
    let plan = cosim_runner::sim::Plan::new([&fmus[0], &fmus[1]], &args.config)?;
    if args.verbose {
        eprintln!("cosim-run: {} connections:", plan.connections.len());
        for c in &plan.connections {
            eprintln!("  {c}");
        }
        eprintln!(
            "cosim-run: {} s in {} steps of {} s",
            plan.stop_time, plan.steps, plan.step
        );
    }
    let result = cosim_runner::sim::run_plan([&fmus[0], &fmus[1]], &plan, args.config.logging_on)?;
    if let Some(sink) = &args.csv {
        write_to(sink, |w| output::write_csv(&result, &mut { w }))?;
    }
    let paths = [args.fmus[0].to_string_lossy(), args.fmus[1].to_string_lossy()];
    if let Some(sink) = &args.json {
        let doc = output::metrics_json(&result, [&paths[0], &paths[1]]);
        write_to(sink, |w| w.write_all(doc.as_bytes()))?;
    }
    // The summary goes to stdout unless stdout carries a data file.
    let stdout_taken = args.csv == Some(Sink::Stdout) || args.json == Some(Sink::Stdout);
    let text = output::summary(&result);
    if stdout_taken {
        eprint!("{text}");
    } else {
        print!("{text}");
    }
    Ok(())
}

fn main() -> ExitCode {
    let command = match cli::parse(std::env::args_os().skip(1)) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("cosim-run: error: {}", e.one_line());
            return ExitCode::from(2);
        }
    };
    let outcome = match command {
        Command::Help => {
            println!("{}", cli::USAGE);
            Ok(())
        }
        Command::Version => {
            println!("cosim-run {}", env!("CARGO_PKG_VERSION"));
            Ok(())
        }
        Command::Run(args) => {
            logcap::install(args.verbose);
            run(&args)
        }
        Command::Bench(args) => {
            logcap::install(args.verbose);
            bench::run(&args, &mut io::stdout())
        }
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("cosim-run: error: {}", e.one_line());
            ExitCode::FAILURE
        }
    }
}
