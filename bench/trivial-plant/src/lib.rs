//! `TrivialPlant`: the benchmark baseline for `HeavyVehicle7Dof`. It has the plant's
//! connected ports (the same names, value references and units) on the same FMI
//! runtime, but no physics: a step copies the actuator forces into the deflection
//! outputs and holds everything else. Timing the same master loop over this pair and
//! over the real pair isolates what the physics costs from what the master and the
//! C ABI cost.

use fmi_runtime::model_description::DefaultExperiment;
use fmi_runtime::{real, FmuModel, Variables};
use serde::{Deserialize, Serialize};
use std::convert::Infallible;

const STATIONS: usize = 4;

/// The body outputs in the real plant's order of value references (100..108).
const BODY: [(&str, &str); 9] = [
    ("body.z", "m"),
    ("body.vz", "m/s"),
    ("body.az", "m/s2"),
    ("body.pitch", "rad"),
    ("body.pitchRate", "rad/s"),
    ("body.pitchAcc", "rad/s2"),
    ("body.roll", "rad"),
    ("body.rollRate", "rad/s"),
    ("body.rollAcc", "rad/s2"),
];

/// The inputs held over a step and the outputs of the last step.
#[derive(Clone, Default, Serialize, Deserialize)]
pub struct TrivialPlant {
    forces: [f64; STATIONS],
    body: [f64; BODY.len()],
    deflection: [f64; STATIONS],
}

impl FmuModel for TrivialPlant {
    type Error = Infallible;

    const MODEL_IDENTIFIER: &'static str = "TrivialPlant";
    const MODEL_NAME: &'static str = "TrivialPlant";
    const DESCRIPTION: &'static str =
        "Benchmark baseline with the HeavyVehicle7Dof connected ports and no physics (a step copies the inputs)";
    // The real plant's experiment, so a master runs both pairs on the same grid.
    const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
        start_time: 0.0,
        stop_time: 20.0,
        step_size: 1e-3,
    };

    fn new() -> Self {
        Self::default()
    }

    fn variables(v: &mut Variables<Self>) {
        for i in 0..STATIONS {
            v.add(
                real(format!("actuator[{}].force", i + 1), 1 + i as u32, move |m: &Self| {
                    m.forces[i]
                })
                .input(move |m: &mut Self, x| m.forces[i] = x)
                .unit("N")
                .describe("Actuator force (held over the step)"),
            );
        }
        for (k, (name, unit)) in BODY.iter().enumerate() {
            v.add(
                real(*name, 100 + k as u32, move |m: &Self| m.body[k])
                    .output()
                    .unit(*unit)
                    .describe("Held at its start value"),
            );
        }
        for i in 0..STATIONS {
            v.add(
                real(
                    format!("suspension[{}].deflection", i + 1),
                    111 + i as u32,
                    move |m: &Self| m.deflection[i],
                )
                .output()
                .unit("m")
                .describe("The actuator force of the same station at the start of the last step"),
            );
        }
    }

    fn do_step(&mut self, _time: f64, _h: f64) -> Result<(), Infallible> {
        // A copy, so that values really travel round the loop (nothing is optimised
        // away) while the step itself costs next to nothing.
        self.deflection = self.forces;
        Ok(())
    }
}

fmi_runtime::export_fmi2!(TrivialPlant);

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_runtime::Table;

    #[test]
    fn table_is_consistent() {
        assert!(Table::<TrivialPlant>::new().check().is_empty());
    }

    #[test]
    fn a_step_copies_the_forces() {
        let mut m = TrivialPlant::new();
        m.forces = [1.0, 2.0, 3.0, 4.0];
        m.do_step(0.0, 1e-3).unwrap();
        assert_eq!(m.deflection, [1.0, 2.0, 3.0, 4.0]);
    }
}
