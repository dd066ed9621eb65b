//! `cosim-run bench`: figures for `docs/performance.md`, printed, not asserted.
//!
//! Every figure is the best and the median of several samples, each on a fresh
//! instance, so instantiation is never timed and a noisy neighbour on a shared
//! machine shows as a gap between best and median rather than as a wrong number.

use std::io::Write;
use std::time::Instant;

use crate::cli::BenchArgs;
use crate::error::{Error, Result};
use crate::fmu::{Fmu, Port};
use crate::sim::{self, Coupled, Plan, RunConfig, ROLES};

/// Coupled steps run before the inputs are captured for the single-FMU figures:
/// long enough for the controller's forces and the plant's motion to be non-trivial.
const WARM_UP_STEPS: u64 = 500;

#[derive(Clone, Copy, Debug)]
pub struct Figure {
    pub best: f64,
    pub median: f64,
}

fn figure(mut samples: Vec<f64>) -> Figure {
    samples.sort_by(f64::total_cmp);
    let n = samples.len();
    let median = if n % 2 == 1 {
        samples[n / 2]
    } else {
        0.5 * (samples[n / 2 - 1] + samples[n / 2])
    };
    Figure {
        best: samples[0],
        median,
    }
}

/// ns per DoStep (fmi2DoStep or fmi3DoStep) of FMU `side` alone, its inputs held at `held`.
fn single(fmu: &Fmu, side: usize, held: &Port, steps: u64, h: f64) -> Result<f64> {
    let mut s = fmu.instantiate(ROLES[side], false)?;
    s.setup_experiment(0.0, Some(steps as f64 * h))?;
    s.enter_initialization_mode()?;
    s.exit_initialization_mode()?;
    s.set(held, 0.0)?;
    let start = Instant::now();
    for n in 0..steps {
        s.do_step(n as f64 * h, h)?;
    }
    let ns = start.elapsed().as_secs_f64() * 1e9 / steps as f64;
    s.terminate()?;
    Ok(ns)
}

/// ns per coupled step: gets, sets and DoSteps of both FMUs, nothing recorded.
fn coupled(fmus: [&Fmu; 2], plan: &Plan) -> Result<f64> {
    let mut c = Coupled::start(fmus, plan, false)?;
    let start = Instant::now();
    for n in 0..plan.steps {
        c.step(n)?;
    }
    let ns = start.elapsed().as_secs_f64() * 1e9 / plan.steps as f64;
    c.terminate()?;
    Ok(ns)
}

fn io(e: std::io::Error) -> Error {
    Error::Write {
        path: "stdout".into(),
        source: e,
    }
}

pub fn run(args: &BenchArgs, out: &mut impl Write) -> Result<()> {
    let fmus = [Fmu::load(&args.fmus[0])?, Fmu::load(&args.fmus[1])?];
    let pair = [&fmus[0], &fmus[1]];
    let h = args.step;
    sim::step_count(args.steps as f64 * h, h)?;
    let bench_cfg = RunConfig {
        stop_time: Some(args.steps as f64 * h),
        step: Some(h),
        outputs: Some(Vec::new()),
        no_metrics: true,
        ..RunConfig::default()
    };
    let plan = Plan::new(pair, &bench_cfg)?;

    // Realistic held inputs: what each FMU received after a short coupled run.
    let warm_up = WARM_UP_STEPS.min(args.steps);
    let mut c = Coupled::start(pair, &plan, false)?;
    for n in 0..warm_up {
        c.step(n)?;
    }
    let held = [c.inputs(0).clone(), c.inputs(1).clone()];
    drop(c);

    let w = |out: &mut dyn Write, text: String| writeln!(out, "{text}").map_err(io);
    w(out, "cosim-run bench".into())?;
    for (side, f) in pair.iter().enumerate() {
        w(
            out,
            format!("  {:<11}{} ({})", ROLES[side], f.model_identifier(), f.path().display()),
        )?;
    }
    w(
        out,
        format!(
            "  {} steps of {} s per sample, best / median of {} samples; {} connections; \
             single-FMU inputs held at the coupled values of t = {} s",
            args.steps,
            h,
            args.repeat,
            plan.connections.len(),
            warm_up as f64 * h
        ),
    )?;
    out.flush().map_err(io)?;

    let repeat = args.repeat.max(1) as usize;
    for side in 0..2 {
        let samples = (0..repeat)
            .map(|_| single(pair[side], side, &held[side], args.steps, h))
            .collect::<Result<_>>()?;
        let f = figure(samples);
        let call = match pair[side].fmi_version() {
            crate::fmu::FmiVersion::Fmi2 => "fmi2DoStep",
            crate::fmu::FmiVersion::Fmi3 => "fmi3DoStep",
        };
        let what = format!("{call}, {} alone", ROLES[side]);
        w(
            out,
            format!("  {what:<44}{:>10.1} ns/step   (median {:.1})", f.best, f.median),
        )?;
    }
    let samples = (0..repeat).map(|_| coupled(pair, &plan)).collect::<Result<_>>()?;
    let f = figure(samples);
    w(
        out,
        format!(
            "  {:<44}{:>10.1} ns/step   (median {:.1})",
            "coupled step (2 get, 2 set, 2 DoStep)", f.best, f.median
        ),
    )?;
    out.flush().map_err(io)?;

    // The paper run as the command line does it: FMUs' default parameters (the
    // paper scenario), every output recorded, metrics computed; no file written.
    let paper = RunConfig {
        stop_time: Some(args.stop_time),
        step: Some(h),
        ..RunConfig::default()
    };
    let mut sim_s = Vec::new();
    let mut total_s = Vec::new();
    let mut recorded = 0;
    for _ in 0..repeat {
        let start = Instant::now();
        let loaded = [Fmu::load(&args.fmus[0])?, Fmu::load(&args.fmus[1])?];
        let result = sim::run([&loaded[0], &loaded[1]], &paper)?;
        drop(loaded);
        total_s.push(start.elapsed().as_secs_f64());
        sim_s.push(result.sim_seconds);
        recorded = result.columns.len();
    }
    let (s, t) = (figure(sim_s), figure(total_s));
    w(
        out,
        format!(
            "  {} s coupled run through the native runner ({recorded} variables recorded per step):",
            args.stop_time
        ),
    )?;
    w(
        out,
        format!(
            "    {:<42}{:>10.4} s wall = {:>6.0}x real time   (median {:.4} s = {:.0}x)",
            "simulation (instantiate .. terminate)",
            s.best,
            args.stop_time / s.best,
            s.median,
            args.stop_time / s.median
        ),
    )?;
    w(
        out,
        format!(
            "    {:<42}{:>10.4} s wall = {:>6.0}x real time   (median {:.4} s = {:.0}x)",
            "end to end (unzip, load, run, metrics)",
            t.best,
            args.stop_time / t.best,
            t.median,
            args.stop_time / t.median
        ),
    )?;
    out.flush().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_and_median() {
        let f = figure(vec![3.0, 1.0, 2.0]);
        assert_eq!((f.best, f.median), (1.0, 2.0));
        let f = figure(vec![4.0, 1.0, 2.0, 3.0]);
        assert_eq!((f.best, f.median), (1.0, 2.5));
    }
}
