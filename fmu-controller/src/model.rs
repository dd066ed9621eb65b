//! The variable table of `CfabcController` and the glue between the runtime and the
//! controller; neither control laws nor FMI rules live here. Compiled by the library and
//! by build.rs.

use cfabc_control::{
    ChannelGains, ChannelOutputs, ControlError, Controller, ControllerParams, Measurements, Mode, ReferenceMode,
    CHANNEL_NAMES,
};
use fmi_runtime::model_description::{DefaultExperiment, Terminal};
use fmi_runtime::{boolean, integer, real, FmuModel, Variables};
use serde::{Deserialize, Serialize};

/// The FMU's model object: the parameters the master sets, the running controller and
/// the measurements it reads at the next communication point.
#[derive(Clone, Serialize, Deserialize)]
pub struct ControllerFmu {
    params: ControllerParams,
    controller: Controller,
    measurements: Measurements,
}

impl ControllerFmu {
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }
}

const STATION_NAMES: [&str; 4] = ["front right", "front left", "rear right", "rear left"];
const CHANNEL_UNITS: [(&str, &str, &str, &str); 3] = [
    ("N", "m", "m/s", "m/s2"),
    ("N.m", "rad", "rad/s", "rad/s2"),
    ("N.m", "rad", "rad/s", "rad/s2"),
];

/// Unit and meaning of each gain, in the order of [`ChannelGains::FIELD_NAMES`].
fn gain_unit_and_meaning(channel: usize, field: &str) -> (Option<&'static str>, &'static str) {
    let (force, position, velocity, _) = CHANNEL_UNITS[channel];
    match field {
        "k1" => (Some("1/s"), "CFABC position-error gain k1 of the virtual control (19)"),
        "k2" => (None, "CFABC finite-time gain k2 on sig(e_c) in (19)"),
        "kb1" => (Some("1/s"), "CFABC velocity-error gain kb1 of the control law (20)"),
        "kb2" => (None, "CFABC finite-time gain kb2 on sig(s) in (20)"),
        "a1" => (
            Some("1/s"),
            "Anti-windup auxiliary system rate a1 (17); the proof needs a1 > 0.5",
        ),
        "a2" => (
            Some("1/s"),
            "Anti-windup auxiliary system rate a2 (17); the proof needs a2 > 1",
        ),
        "wn" => (Some("rad/s"), "Command filter natural frequency wn (18)"),
        "zeta" => (None, "Command filter damping ratio (18)"),
        "zw" => (None, "Composite learning rate zw of the RBF weights (22)"),
        "xi" => (None, "Weight of the prediction error in the learning law (22)"),
        "gamma" => (None, "Leakage gamma of the learning law (22)"),
        "chi" => (None, "Finite-time leakage chi of the learning law (22)"),
        "psi1" => (Some("1/s"), "State predictor gain psi1 (21)"),
        "psi2" => (None, "State predictor finite-time gain psi2 (21)"),
        "cbcK1" => (Some("1/s"), "CBC baseline position-error gain k1"),
        "cbcKb1" => (Some("1/s"), "CBC baseline velocity-error gain kb1"),
        "uMax" => (Some(force), "Saturation limit of the generalized command U (16)"),
        "rbfScaleX" => (
            Some(position),
            "RBF input scale of the position: X = [x/scaleX, v/scaleV]",
        ),
        "rbfScaleV" => (Some(velocity), "RBF input scale of the velocity"),
        _ => (None, "gain"),
    }
}

fn gain_field<'a>(g: &'a mut ChannelGains, field: &str) -> Option<&'a mut f64> {
    Some(match field {
        "k1" => &mut g.k1,
        "k2" => &mut g.k2,
        "kb1" => &mut g.kb1,
        "kb2" => &mut g.kb2,
        "a1" => &mut g.a1,
        "a2" => &mut g.a2,
        "wn" => &mut g.wn,
        "zeta" => &mut g.zeta,
        "zw" => &mut g.zw,
        "xi" => &mut g.xi,
        "gamma" => &mut g.gamma,
        "chi" => &mut g.chi,
        "psi1" => &mut g.psi1,
        "psi2" => &mut g.psi2,
        "cbcK1" => &mut g.cbc_k1,
        "cbcKb1" => &mut g.cbc_kb1,
        "uMax" => &mut g.u_max,
        "rbfScaleX" => &mut g.rbf_scale_x,
        "rbfScaleV" => &mut g.rbf_scale_v,
        _ => return None,
    })
}

type ChannelRead = fn(&ChannelOutputs) -> f64;
type MeasurementField = fn(&mut Measurements) -> &mut f64;

/// The FMI 3.0 terminal names, the same in the plant.
pub const MEASUREMENT_TERMINAL: &str = "measurements";
pub const ACTUATOR_TERMINAL: &str = "actuatorForces";

/// The measured body motion: name, value reference, unit, display unit, meaning and field.
/// The variable table and the measurement terminal both read this list.
fn body_measurements() -> [Row<MeasurementField>; 6] {
    [
        (
            "body.z",
            1,
            "m",
            Some("mm"),
            "Measured body heave from the nominal static equilibrium, up positive",
            |m| &mut m.z,
        ),
        ("body.vz", 2, "m/s", None, "Measured body heave velocity", |m| &mut m.vz),
        (
            "body.pitch",
            3,
            "rad",
            Some("deg"),
            "Measured body pitch, positive lowers the front",
            |m| &mut m.pitch,
        ),
        (
            "body.pitchRate",
            4,
            "rad/s",
            Some("deg/s"),
            "Measured body pitch rate",
            |m| &mut m.pitch_rate,
        ),
        (
            "body.roll",
            5,
            "rad",
            Some("deg"),
            "Measured body roll, positive raises the left side",
            |m| &mut m.roll,
        ),
        (
            "body.rollRate",
            6,
            "rad/s",
            Some("deg/s"),
            "Measured body roll rate",
            |m| &mut m.roll_rate,
        ),
    ]
}

fn deflection_name(station: usize) -> String {
    format!("suspension[{}].deflection", station + 1)
}

fn actuator_force_name(station: usize) -> String {
    format!("actuator[{}].force", station + 1)
}

/// A row of a table of similar variables: name, value reference, unit, display unit,
/// meaning and accessor.
type Row<A> = (&'static str, u32, &'static str, Option<&'static str>, &'static str, A);

impl FmuModel for ControllerFmu {
    type Error = ControlError;

    const MODEL_IDENTIFIER: &'static str = "CfabcController";
    const MODEL_NAME: &'static str = "CfabcController";
    const DESCRIPTION: &'static str = "Command-filtered finite-time adaptive backstepping (CFABC) with a composite-learning RBF network for a heavy-vehicle active suspension, with conventional backstepping, passive and LESO-compensated modes";
    const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
        start_time: 0.0,
        stop_time: 20.0,
        step_size: 1e-3,
    };
    const DOCUMENTATION: &'static str = include_str!("documentation.html");
    // The forces and every other output are zero until the first step.
    const INITIAL_VALUES_DEPEND_ON_PARAMETERS: bool = false;

    fn new() -> Self {
        let params = ControllerParams::default();
        // The defaults are the constants of parameters.md and are validated by this crate's
        // tests; no master input reaches this line.
        let controller = Controller::new(params.clone()).expect("the default controller parameters are valid");
        ControllerFmu {
            params,
            controller,
            measurements: Measurements::default(),
        }
    }

    fn variables(v: &mut Variables<Self>) {
        for (name, vr, unit, display, meaning, field) in body_measurements() {
            v.add(
                real(name, vr, move |m: &Self| *field(&mut m.measurements.clone()))
                    .input(move |m: &mut Self, x| *field(&mut m.measurements) = x)
                    .unit(unit)
                    .display_unit(display)
                    .describe(meaning),
            );
        }
        for (i, station) in STATION_NAMES.iter().enumerate() {
            v.add(
                real(deflection_name(i), 7 + i as u32, move |m: &Self| {
                    m.measurements.deflection[i]
                })
                .input(move |m: &mut Self, x| m.measurements.deflection[i] = x)
                .unit("m")
                .display_unit("mm")
                .describe(format!(
                    "Measured suspension deflection (extension positive), {} station; used by the terrain reference",
                    station
                )),
            );
        }
        let reference_names = [
            ["reference.z", "reference.vz", "reference.az"],
            ["reference.pitch", "reference.pitchRate", "reference.pitchAcc"],
            ["reference.roll", "reference.rollRate", "reference.rollAcc"],
        ];
        for (c, names) in reference_names.iter().enumerate() {
            let (_, position, velocity, acceleration) = CHANNEL_UNITS[c];
            for (k, name) in names.iter().enumerate() {
                let unit = [position, velocity, acceleration][k];
                let what = ["target", "target rate", "target acceleration"][k];
                v.add(
                    real(*name, 11 + 3 * c as u32 + k as u32, move |m: &Self| {
                        m.measurements.reference[c][k]
                    })
                    .input(move |m: &mut Self, x| m.measurements.reference[c][k] = x)
                    .unit(unit)
                    .describe(format!(
                        "External {} {what} (used when reference.mode = 2)",
                        CHANNEL_NAMES[c]
                    )),
                );
            }
        }

        for (i, station) in STATION_NAMES.iter().enumerate() {
            v.add(
                real(actuator_force_name(i), 101 + i as u32, move |m: &Self| m.controller.outputs().force[i])
                    .output()
                    .unit("N")
                    .display_unit("kN")
                    .describe(format!("Actuator force command, {} station (after the rating clip); positive pushes the body up and the wheel down", station)),
            );
            v.add(
                real(
                    format!("actuator[{}].forceDemand", i + 1),
                    111 + i as u32,
                    move |m: &Self| m.controller.outputs().force_unclipped[i],
                )
                .output()
                .unit("N")
                .display_unit("kN")
                .describe(format!("Actuator force before the rating clip, {} station", station)),
            );
            v.add(
                // Booleans and Integers have numbers no Real uses: value references are
                // unique across all types, as FMI 3.0 demands (121.. beside 101.. and 111..).
                boolean(
                    format!("actuator[{}].saturated", i + 1),
                    121 + i as u32,
                    move |m: &Self| m.controller.outputs().actuator_saturated[i],
                )
                .output()
                .describe(format!("True while the rating clip limits the {} actuator", station)),
            );
        }
        for (c, channel) in CHANNEL_NAMES.iter().enumerate() {
            let (force, position, velocity, acceleration) = CHANNEL_UNITS[c];
            let base = 200 + 20 * c as u32;
            let reals: [(&str, u32, &'static str, &str, ChannelRead); 9] = [
                ("u", 0, force, "Unsaturated generalized command U", |o| o.u),
                (
                    "uSat",
                    1,
                    force,
                    "Saturated generalized command U_sat (what is allocated to the actuators)",
                    |o| o.u_sat,
                ),
                (
                    "network",
                    2,
                    acceleration,
                    "RBF network estimate W.H of the lumped disturbance",
                    |o| o.network,
                ),
                (
                    "leso",
                    3,
                    acceleration,
                    "LESO estimate z3 of the lumped disturbance",
                    |o| o.leso,
                ),
                ("weightNorm", 4, "", "Euclidean norm of the RBF weights", |o| {
                    o.weight_norm
                }),
                ("reference", 5, position, "Reference x_d", |o| o.reference),
                ("referenceRate", 6, velocity, "Reference rate x_d'", |o| {
                    o.reference_rate
                }),
                ("e", 7, position, "Position error e of the active law", |o| o.e),
                ("s", 8, velocity, "Velocity error s of the active law", |o| o.s),
            ];
            for (suffix, offset, unit, meaning, read) in reals {
                v.add(
                    real(format!("{channel}.{suffix}"), base + offset, move |m: &Self| {
                        read(&m.controller.outputs().channels[c])
                    })
                    .output()
                    // "" marks the dimensionless weight norm.
                    .unit((!unit.is_empty()).then_some(unit))
                    .describe(format!("{meaning}, {channel} channel")),
                );
            }
            v.add(
                // After the channel's nine Reals.
                boolean(format!("{channel}.saturated"), base + 9, move |m: &Self| {
                    m.controller.outputs().channels[c].saturated
                })
                .output()
                .describe(format!(
                    "True while U of the {channel} channel is at its saturation limit"
                )),
            );
        }

        v.add(
            integer("mode", 1090, |m: &Self| m.params.mode as i32)
                .parameter(|m: &mut Self, x| {
                    if let Ok(mode) = Mode::try_from(x) {
                        m.params.mode = mode;
                    }
                })
                .range(0.0, 3.0)
                .describe("Control law: 0 passive (zero force), 1 CBC (conventional backstepping), 2 CFABC, 3 CFABC with the LESO estimate in place of the network"),
        );
        v.add(
            integer("reference.mode", 1004, |m: &Self| m.params.reference_mode as i32)
                .parameter(|m: &mut Self, x| {
                    if let Ok(mode) = ReferenceMode::try_from(x) {
                        m.params.reference_mode = mode;
                    }
                })
                .range(0.0, 2.0)
                .describe("Reference: 0 zero (hold the body level), 1 terrain-following (0.3 Hz low-pass of the wheel plane), 2 external inputs reference.*"),
        );
        v.add(
            real("reference.cutoff", 1003, |m: &Self| m.params.reference_cutoff)
                .parameter(|m: &mut Self, x| m.params.reference_cutoff = x)
                .unit("Hz")
                .describe("Cut-off of the critically damped second-order terrain reference filter"),
        );
        v.add(
            boolean("cancelNominal", 1091, |m: &Self| m.params.cancel_nominal)
                .parameter(|m: &mut Self, x| m.params.cancel_nominal = x)
                .describe("If true, the control law cancels the nominal linear dynamics f_q; if false (as printed in the paper) the network learns them too"),
        );
        v.add(
            real("nominal.mass", 1000, |m: &Self| m.params.nominal.mass)
                .parameter(|m: &mut Self, x| m.params.nominal.mass = x)
                .unit("kg")
                .display_unit("t")
                .describe("Nominal sprung mass the controller assumes (it never sees the overload)"),
        );
        v.add(
            real("nominal.Iy", 1001, |m: &Self| m.params.nominal.iy)
                .parameter(|m: &mut Self, x| m.params.nominal.iy = x)
                .unit("kg.m2")
                .describe("Nominal pitch inertia"),
        );
        v.add(
            real("nominal.Ix", 1002, |m: &Self| m.params.nominal.ix)
                .parameter(|m: &mut Self, x| m.params.nominal.ix = x)
                .unit("kg.m2")
                .describe("Nominal roll inertia"),
        );
        type StationField = fn(&mut cfabc_control::NominalModel) -> &mut [f64; 4];
        let stations: [(&str, u32, &'static str, &str, StationField); 4] = [
            (
                "lx",
                1010,
                "m",
                "Signed x coordinate of the actuator from the CG (front positive)",
                |n| &mut n.lx,
            ),
            (
                "ly",
                1020,
                "m",
                "Signed y coordinate of the actuator from the CG (left positive)",
                |n| &mut n.ly,
            ),
            ("ka", 1030, "N/m", "Nominal suspension stiffness", |n| &mut n.ka),
            ("ca", 1040, "N.s/m", "Nominal suspension damping", |n| &mut n.ca),
        ];
        for (field, base, unit, meaning, access) in stations {
            for (i, station) in STATION_NAMES.iter().enumerate() {
                v.add(
                    real(
                        format!("nominal.{field}[{}]", i + 1),
                        base + 1 + i as u32,
                        move |m: &Self| access(&mut m.params.nominal.clone())[i],
                    )
                    .parameter(move |m: &mut Self, x| access(&mut m.params.nominal)[i] = x)
                    .unit(unit)
                    .describe(format!("{meaning}, {} station", station)),
                );
            }
        }
        for (c, channel) in CHANNEL_NAMES.iter().enumerate() {
            for (k, field) in ChannelGains::FIELD_NAMES.iter().enumerate() {
                let (unit, meaning) = gain_unit_and_meaning(c, field);
                let field: &'static str = field;
                let b = real(
                    format!("{channel}.{field}"),
                    2000 + 100 * c as u32 + k as u32,
                    move |m: &Self| m.params.channels[c].values()[k],
                )
                .parameter(move |m: &mut Self, x| {
                    if let Some(slot) = gain_field(&mut m.params.channels[c], field) {
                        *slot = x;
                    }
                })
                .unit(unit)
                .describe(format!("{meaning}, {channel} channel"));
                v.add(b);
            }
        }
        v.add(
            integer("rbf.nodesPerAxis", 1052, |m: &Self| m.params.rbf.nodes_per_axis as i32)
                .parameter(|m: &mut Self, x| m.params.rbf.nodes_per_axis = x.max(0) as u32)
                .range(1.0, 64.0)
                .describe("RBF nodes per input axis (the network has this squared per channel), centres evenly in [-rbf.span, rbf.span]"),
        );
        v.add(
            real("rbf.span", 1050, |m: &Self| m.params.rbf.span)
                .parameter(|m: &mut Self, x| m.params.rbf.span = x)
                .describe("Half-width of the grid of RBF centres in normalised inputs"),
        );
        v.add(
            real("rbf.width", 1051, |m: &Self| m.params.rbf.width)
                .parameter(|m: &mut Self, x| m.params.rbf.width = x)
                .describe("Width b of the Gaussian basis exp(-|X - c|^2 / b^2)"),
        );
        v.add(
            real("leso.bandwidth", 1060, |m: &Self| m.params.leso_bandwidth)
                .parameter(|m: &mut Self, x| m.params.leso_bandwidth = x)
                .unit("rad/s")
                .describe("Bandwidth w_o of the third-order linear extended state observer (runs in every mode)"),
        );
        v.add(
            real("actuator.rating", 1070, |m: &Self| m.params.actuator_rating)
                .parameter(|m: &mut Self, x| m.params.actuator_rating = x)
                .unit("N")
                .display_unit("kN")
                .describe(
                    "Per-actuator force rating; each force is clipped to it after allocation (<= 0 disables the clip)",
                ),
        );
        v.add(
            real("controller.step", 1080, |m: &Self| m.params.step)
                .parameter(|m: &mut Self, x| m.params.step = x)
                .unit("s")
                .describe("Internal integration step of the controller states (a shorter last substep ends each communication step exactly)"),
        );
    }

    /// The measurement bus (plant outputs this controller reads) and the actuator forces
    /// (its outputs), as FMI 3.0 plug terminals whose member names are the variable
    /// names, so that an importer can connect plant and controller by terminal as well as
    /// by equal names.
    fn terminals() -> Vec<Terminal> {
        let body = body_measurements().into_iter().map(|(name, ..)| name.to_string());
        vec![
            Terminal::plug(
                MEASUREMENT_TERMINAL,
                "Measurement bus: body heave, pitch and roll with their rates, and each suspension deflection",
                body.chain((0..STATION_NAMES.len()).map(deflection_name)),
            ),
            Terminal::plug(
                ACTUATOR_TERMINAL,
                "Actuator force at each station",
                (0..STATION_NAMES.len()).map(actuator_force_name),
            ),
        ]
    }

    fn refresh(&mut self, _start_time: f64) -> Result<(), ControlError> {
        self.controller = Controller::new(self.params.clone())?;
        Ok(())
    }

    fn restored(&mut self) -> Result<(), ControlError> {
        self.params.validate()?;
        let m = &self.measurements;
        let held = [m.z, m.vz, m.pitch, m.pitch_rate, m.roll, m.roll_rate];
        let all = held.iter().chain(&m.deflection).chain(m.reference.iter().flatten());
        if all.into_iter().any(|x| !x.is_finite()) {
            return Err(ControlError::CorruptState {
                reason: "a held measurement is not finite",
            });
        }
        Ok(())
    }

    fn do_step(&mut self, time: f64, h: f64) -> Result<(), ControlError> {
        self.controller.step(time, h, &self.measurements)
    }
}
