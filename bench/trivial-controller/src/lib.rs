//! `TrivialController`: the benchmark baseline for `CfabcController`. It has the
//! controller's connected ports (the same names, value references and units) on the
//! same FMI runtime, but no control law: a step copies the measured deflections into
//! the actuator forces. Timing the same master loop over this pair and over the real
//! pair isolates what the control law costs from what the master and the C ABI cost.

use fmi_runtime::model_description::DefaultExperiment;
use fmi_runtime::{real, FmuModel, Variables};
use serde::{Deserialize, Serialize};
use std::convert::Infallible;

const STATIONS: usize = 4;

/// The body measurements in the real controller's order of value references (1..6).
const BODY: [(&str, &str); 6] = [
    ("body.z", "m"),
    ("body.vz", "m/s"),
    ("body.pitch", "rad"),
    ("body.pitchRate", "rad/s"),
    ("body.roll", "rad"),
    ("body.rollRate", "rad/s"),
];

/// The measurements read at the next step and the forces of the last one.
#[derive(Clone, Default, Serialize, Deserialize)]
pub struct TrivialController {
    body: [f64; BODY.len()],
    deflection: [f64; STATIONS],
    forces: [f64; STATIONS],
}

impl FmuModel for TrivialController {
    type Error = Infallible;

    const MODEL_IDENTIFIER: &'static str = "TrivialController";
    const MODEL_NAME: &'static str = "TrivialController";
    const DESCRIPTION: &'static str =
        "Benchmark baseline with the CfabcController connected ports and no control law (a step copies the inputs)";
    // The real controller's experiment, so a master runs both pairs on the same grid.
    const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
        start_time: 0.0,
        stop_time: 20.0,
        step_size: 1e-3,
    };

    fn new() -> Self {
        Self::default()
    }

    fn variables(v: &mut Variables<Self>) {
        for (k, (name, unit)) in BODY.iter().enumerate() {
            v.add(
                real(*name, 1 + k as u32, move |m: &Self| m.body[k])
                    .input(move |m: &mut Self, x| m.body[k] = x)
                    .unit(*unit)
                    .describe("Measurement (held, unused)"),
            );
        }
        for i in 0..STATIONS {
            v.add(
                real(
                    format!("suspension[{}].deflection", i + 1),
                    7 + i as u32,
                    move |m: &Self| m.deflection[i],
                )
                .input(move |m: &mut Self, x| m.deflection[i] = x)
                .unit("m")
                .describe("Measured deflection (copied into the force of the same station)"),
            );
        }
        for i in 0..STATIONS {
            v.add(
                real(format!("actuator[{}].force", i + 1), 101 + i as u32, move |m: &Self| {
                    m.forces[i]
                })
                .output()
                .unit("N")
                .describe("The measured deflection of the same station at the start of the last step"),
            );
        }
    }

    fn do_step(&mut self, _time: f64, _h: f64) -> Result<(), Infallible> {
        // A copy, so that values really travel round the loop (nothing is optimised
        // away) while the step itself costs next to nothing.
        self.forces = self.deflection;
        Ok(())
    }
}

fmi_runtime::export_fmi2!(TrivialController);

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_runtime::Table;

    #[test]
    fn table_is_consistent() {
        assert!(Table::<TrivialController>::new().check().is_empty());
    }

    #[test]
    fn a_step_copies_the_deflections() {
        let mut m = TrivialController::new();
        m.deflection = [1.0, 2.0, 3.0, 4.0];
        m.do_step(0.0, 1e-3).unwrap();
        assert_eq!(m.forces, [1.0, 2.0, 3.0, 4.0]);
    }
}
