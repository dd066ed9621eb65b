//! `HeavyVehicle7Dof`: the 7-DOF nonlinear heavy-vehicle plant of `vehicle-model` as an
//! FMI 2.0 Co-Simulation FMU. This file is the variable table and the glue between the
//! runtime and the model; neither physics nor FMI rules live here.

use fmi_runtime::model_description::DefaultExperiment;
use fmi_runtime::{integer, real, FmuModel, Variables};
use serde::{Deserialize, Serialize};
use vehicle_model::{names, Plant, PlantError, PlantOutputs, PlantParams, RoadPoint, RoadSource, StationParams};

/// The FMU's model object: the parameters the master sets, the running plant, the
/// inputs held over the next step and the outputs of the last one.
#[derive(Clone, Serialize, Deserialize)]
pub struct PlantFmu {
    params: PlantParams,
    plant: Plant,
    forces: [f64; 4],
    road_input: [RoadPoint; 4],
    outputs: PlantOutputs,
}

const STATIONS: usize = 4;

/// A row of a table of similar variables: name, value reference, unit, display unit,
/// meaning and accessor.
type Row<A> = (&'static str, u32, &'static str, Option<&'static str>, &'static str, A);
type BodyOutput = fn(&PlantOutputs) -> f64;
type RoadField = fn(&mut PlantParams) -> &mut f64;
type OptionalUnitRow<A> = (
    &'static str,
    u32,
    Option<&'static str>,
    Option<&'static str>,
    &'static str,
    A,
);
const STATION_NAMES: [&str; STATIONS] = ["front right", "front left", "rear right", "rear left"];

impl PlantFmu {
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }
}

fn station_field(
    variables: &mut Variables<PlantFmu>,
    i: usize,
    vr: u32,
    field: &'static str,
    unit: &'static str,
    meaning: &str,
    access: fn(&mut StationParams) -> &mut f64,
) {
    let read = access;
    variables.add(
        real(names::station(i, field), vr, move |m: &PlantFmu| {
            let mut s = m.params.vehicle.stations[i].clone();
            *read(&mut s)
        })
        .parameter(move |m: &mut PlantFmu, v| *access(&mut m.params.vehicle.stations[i]) = v)
        .unit(unit)
        .describe(format!("{meaning}, {} station", STATION_NAMES[i])),
    );
}

impl FmuModel for PlantFmu {
    type Error = PlantError;

    const MODEL_IDENTIFIER: &'static str = "HeavyVehicle7Dof";
    const MODEL_NAME: &'static str = "HeavyVehicle7Dof";
    const DESCRIPTION: &'static str = "7-DOF nonlinear heavy-vehicle model (heave, pitch, roll, four wheels) with an ISO 8608 random road and a load mismatch, after Composite Learning Finite-Time Control for Nonlinear Suspensions of Heavy-Duty Vehicles Under Varying Loads";
    const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
        start_time: 0.0,
        stop_time: 20.0,
        step_size: 1e-3,
    };
    const DOCUMENTATION: &'static str = include_str!("documentation.html");

    fn new() -> Self {
        let params = PlantParams::default();
        // The defaults are the constants of parameters.md and are validated by this crate's
        // tests; no master input reaches this line.
        let plant = Plant::new(params.clone()).expect("the default plant parameters are valid");
        let outputs = plant.outputs();
        PlantFmu {
            params,
            plant,
            forces: [0.0; 4],
            road_input: [RoadPoint::default(); 4],
            outputs,
        }
    }

    fn variables(v: &mut Variables<Self>) {
        for (i, station) in STATION_NAMES.iter().enumerate() {
            let n = i + 1;
            let vr = n as u32;
            v.add(
                real(names::actuator_force(i), vr, move |m: &Self| m.forces[i])
                    .input(move |m: &mut Self, x| m.forces[i] = x)
                    .unit("N")
                    .display_unit("kN")
                    .describe(format!(
                        "Actuator force, {} station; positive pushes the body up and the wheel down",
                        station
                    )),
            );
        }
        for (i, station) in STATION_NAMES.iter().enumerate() {
            let n = i + 1;
            v.add(
                real(names::road_input_z(i), 4 + n as u32, move |m: &Self| m.road_input[i].z)
                    .input(move |m: &mut Self, x| m.road_input[i].z = x)
                    .unit("m")
                    .display_unit("mm")
                    .describe(format!(
                        "External road height under the {} wheel (used when road.source = 1)",
                        station
                    )),
            );
            v.add(
                real(names::road_input_vz(i), 8 + n as u32, move |m: &Self| {
                    m.road_input[i].vz
                })
                .input(move |m: &mut Self, x| m.road_input[i].vz = x)
                .unit("m/s")
                .describe(format!(
                    "External road height rate under the {} wheel (used when road.source = 1)",
                    station
                )),
            );
        }

        let body: [Row<BodyOutput>; 9] = [
            (
                "body.z",
                100,
                "m",
                Some("mm"),
                "Body heave from the nominal static equilibrium, up positive",
                |o| o.body_z,
            ),
            ("body.vz", 101, "m/s", None, "Body heave velocity", |o| o.body_vz),
            ("body.az", 102, "m/s2", None, "Body vertical acceleration", |o| {
                o.body_az
            }),
            (
                "body.pitch",
                103,
                "rad",
                Some("deg"),
                "Body pitch, positive lowers the front",
                |o| o.pitch,
            ),
            ("body.pitchRate", 104, "rad/s", Some("deg/s"), "Body pitch rate", |o| {
                o.pitch_rate
            }),
            ("body.pitchAcc", 105, "rad/s2", None, "Body pitch acceleration", |o| {
                o.pitch_acc
            }),
            (
                "body.roll",
                106,
                "rad",
                Some("deg"),
                "Body roll, positive raises the left side",
                |o| o.roll,
            ),
            ("body.rollRate", 107, "rad/s", Some("deg/s"), "Body roll rate", |o| {
                o.roll_rate
            }),
            ("body.rollAcc", 108, "rad/s2", None, "Body roll acceleration", |o| {
                o.roll_acc
            }),
        ];
        for (name, vr, unit, display, meaning, read) in body {
            let mut b = real(name, vr, move |m: &Self| read(&m.outputs))
                .output()
                .unit(unit)
                .describe(meaning);
            if let Some(d) = display {
                b = b.display_unit(d);
            }
            v.add(b);
        }

        type StationOutput = fn(&PlantOutputs, usize) -> f64;
        let per_station: [Row<StationOutput>; 8] = [
            (
                "suspension[{}].deflection",
                110,
                "m",
                Some("mm"),
                "Suspension deflection dy = z_b - z_u, extension positive (what a height sensor measures)",
                |o, i| o.deflection[i],
            ),
            (
                "suspension[{}].velocity",
                120,
                "m/s",
                None,
                "Suspension deflection rate",
                |o, i| o.deflection_rate[i],
            ),
            (
                "suspension[{}].force",
                130,
                "N",
                Some("kN"),
                "Passive suspension force (spring, cubic spring, dampers), acting downward on the body in extension",
                |o, i| o.suspension_force[i],
            ),
            (
                "wheel[{}].z",
                140,
                "m",
                Some("mm"),
                "Wheel (unsprung mass) displacement from the nominal static equilibrium",
                |o, i| o.wheel_z[i],
            ),
            ("wheel[{}].vz", 150, "m/s", None, "Wheel velocity", |o, i| o.wheel_vz[i]),
            (
                "tire[{}].force",
                160,
                "N",
                Some("kN"),
                "Dynamic tyre force (deviation from the nominal static load), compression positive",
                |o, i| o.tire_force[i],
            ),
            (
                "road[{}].z",
                170,
                "m",
                Some("mm"),
                "Road height actually applied under the wheel",
                |o, i| o.road[i].z,
            ),
            (
                "road[{}].vz",
                180,
                "m/s",
                None,
                "Road height rate actually applied under the wheel",
                |o, i| o.road[i].vz,
            ),
        ];
        for (pattern, base, unit, display, meaning, read) in per_station {
            for (i, station) in STATION_NAMES.iter().enumerate() {
                let name = pattern.replace("{}", &(i + 1).to_string());
                let mut b = real(name, base + 1 + i as u32, move |m: &Self| read(&m.outputs, i))
                    .output()
                    .unit(unit)
                    .describe(format!("{meaning}, {} station", station));
                if let Some(d) = display {
                    b = b.display_unit(d);
                }
                v.add(b);
            }
        }
        for (i, station) in STATION_NAMES.iter().enumerate() {
            v.add(
                real(
                    format!("tire[{}].staticLoad", i + 1),
                    191 + i as u32,
                    move |m: &Self| m.plant.static_load_per_station()[i],
                )
                .calculated_parameter()
                .unit("N")
                .display_unit("kN")
                .describe(format!(
                    "Nominal static tyre load, {} station (for dynamic tyre-load ratios)",
                    station
                )),
            );
        }

        v.add(
            real(names::BODY_MASS, 1000, |m: &Self| m.params.vehicle.mass)
                .parameter(|m: &mut Self, x| m.params.vehicle.mass = x)
                .unit("kg")
                .display_unit("t")
                .describe("Nominal sprung mass (the true mass is (1 + load.ratio) times this from load.time on)"),
        );
        v.add(
            real(names::BODY_IY, 1001, |m: &Self| m.params.vehicle.iy)
                .parameter(|m: &mut Self, x| m.params.vehicle.iy = x)
                .unit("kg.m2")
                .describe("Nominal pitch inertia about the CG"),
        );
        v.add(
            real(names::BODY_IX, 1002, |m: &Self| m.params.vehicle.ix)
                .parameter(|m: &mut Self, x| m.params.vehicle.ix = x)
                .unit("kg.m2")
                .describe("Nominal roll inertia about the CG"),
        );
        v.add(
            real(names::GRAVITY, 1003, |m: &Self| m.params.vehicle.g)
                .parameter(|m: &mut Self, x| m.params.vehicle.g = x)
                .unit("m/s2")
                .describe("Gravitational acceleration (acts through the extra load only: states are deviations from the nominal equilibrium)"),
        );
        v.add(
            real(names::TRAVEL_LIMIT, 1004, |m: &Self| m.params.vehicle.travel_limit)
                .parameter(|m: &mut Self, x| m.params.vehicle.travel_limit = x)
                .unit("m")
                .display_unit("mm")
                .describe("Suspension travel limit, for reporting working-space usage"),
        );
        for i in 0..STATIONS {
            let base = 1100 + 20 * i as u32;
            station_field(
                v,
                i,
                base,
                "lx",
                "m",
                "Signed x coordinate from the CG (front positive)",
                |s| &mut s.lx,
            );
            station_field(
                v,
                i,
                base + 1,
                "ly",
                "m",
                "Signed y coordinate from the CG (left positive)",
                |s| &mut s.ly,
            );
            station_field(v, i, base + 2, "ka", "N/m", "Linear suspension stiffness", |s| {
                &mut s.ka
            });
            station_field(v, i, base + 3, "ca", "N.s/m", "Linear suspension damping", |s| {
                &mut s.ca
            });
            station_field(
                v,
                i,
                base + 4,
                "eps",
                "1/m2",
                "Cubic stiffness coefficient (force eps*ka*dy^3)",
                |s| &mut s.eps,
            );
            station_field(
                v,
                i,
                base + 5,
                "cb",
                "N.s/m",
                "Asymmetric damping coefficient of |dy'| (keep below ca)",
                |s| &mut s.cb,
            );
            station_field(
                v,
                i,
                base + 6,
                "cc",
                "N.(s/m)0.5",
                "Square-root damping coefficient of sqrt(|dy'|)*sgn(dy')",
                |s| &mut s.cc,
            );
            station_field(v, i, base + 7, "mu", "kg", "Unsprung (wheel and axle) mass", |s| {
                &mut s.mu
            });
            station_field(v, i, base + 8, "kw", "N/m", "Tyre radial stiffness", |s| &mut s.kw);
            station_field(v, i, base + 9, "cw", "N.s/m", "Tyre damping", |s| &mut s.cw);
        }

        v.add(
            real(names::LOAD_RATIO, 1200, |m: &Self| m.params.load.ratio)
                .parameter(|m: &mut Self, x| m.params.load.ratio = x)
                .describe("Load mismatch r: true sprung mass and inertias are (1 + r) times nominal from load.time on"),
        );
        v.add(
            real(names::LOAD_TIME, 1201, |m: &Self| m.params.load.time)
                .parameter(|m: &mut Self, x| m.params.load.time = x)
                .unit("s")
                .describe("Time at which the extra load acts (a step)"),
        );
        v.add(
            real(names::LOAD_X, 1202, |m: &Self| m.params.load.x)
                .parameter(|m: &mut Self, x| m.params.load.x = x)
                .unit("m")
                .describe("x position of the extra load in the body frame (front positive)"),
        );
        v.add(
            real(names::LOAD_Y, 1203, |m: &Self| m.params.load.y)
                .parameter(|m: &mut Self, x| m.params.load.y = x)
                .unit("m")
                .describe("y position of the extra load in the body frame (left positive)"),
        );

        v.add(
            integer(names::ROAD_SOURCE, 1, |m: &Self| m.params.road.source.to_fmi())
                .parameter(|m: &mut Self, x| {
                    m.params.road.source = if x == 1 { RoadSource::External } else { RoadSource::Generator }
                })
                .range(0.0, 1.0)
                .describe("Road source: 0 = built-in ISO 8608 generator, 1 = external inputs roadInput[i].z and roadInput[i].vz"),
        );
        v.add(
            integer(names::ROAD_SEED, 2, |m: &Self| m.params.road.seed as i32)
                .parameter(|m: &mut Self, x| m.params.road.seed = x as u32 as u64)
                .describe("Seed of the road generator: the same seed gives the same road bit for bit"),
        );
        let road: [OptionalUnitRow<RoadField>; 7] = [
            (
                names::ROAD_SPEED,
                1300,
                Some("m/s"),
                Some("km/h"),
                "Vehicle speed",
                |p| &mut p.road.speed,
            ),
            (
                names::ROAD_GQ,
                1301,
                Some("m3"),
                None,
                "Road roughness Gq(n0) (ISO 8608 class E: 2048e-6 to 8192e-6)",
                |p| &mut p.road.gq,
            ),
            (
                names::ROAD_N0,
                1302,
                Some("1/m"),
                None,
                "Reference spatial frequency n0",
                |p| &mut p.road.n0,
            ),
            (
                names::ROAD_NC,
                1303,
                Some("1/m"),
                None,
                "Lower cut-off spatial frequency nc of the filtered white noise",
                |p| &mut p.road.nc,
            ),
            (
                names::ROAD_CORRELATION,
                1304,
                None,
                None,
                "Correlation rho of the left and right white noises",
                |p| &mut p.road.correlation,
            ),
            (
                names::ROAD_NOISE_INTENSITY,
                1305,
                None,
                None,
                "Two-sided intensity S_w of the white noise (0.5 reproduces the ISO 8608 PSD)",
                |p| &mut p.road.noise_intensity,
            ),
            (
                names::ROAD_SAMPLE_STEP,
                1306,
                Some("s"),
                None,
                "Fixed sampling grid of the road generator (independent of the communication step)",
                |p| &mut p.road.sample_step,
            ),
        ];
        for (name, vr, unit, display, meaning, access) in road {
            let mut b = real(name, vr, move |m: &Self| {
                let mut p = m.params.clone();
                *access(&mut p)
            })
            .parameter(move |m: &mut Self, x| *access(&mut m.params) = x)
            .describe(meaning);
            if let Some(u) = unit {
                b = b.unit(u);
            }
            if let Some(d) = display {
                b = b.display_unit(d);
            }
            v.add(b);
        }
        v.add(
            real(names::SOLVER_STEP, 1400, |m: &Self| m.params.solver.step)
                .parameter(|m: &mut Self, x| m.params.solver.step = x)
                .unit("s")
                .describe("Fixed RK4 step; each communication step ends with a shorter substep if needed, so it ends exactly at t + h"),
        );
    }

    fn exit_initialization(&mut self, start_time: f64) -> Result<(), PlantError> {
        let mut plant = Plant::new(self.params.clone())?;
        plant.set_start_time(start_time);
        self.outputs = plant.outputs();
        self.plant = plant;
        Ok(())
    }

    fn restored(&mut self) -> Result<(), PlantError> {
        let plant = self.plant.restored()?;
        self.params.validate()?;
        for (i, force) in self.forces.iter().enumerate() {
            if !force.is_finite() {
                return Err(PlantError::CorruptState {
                    field: names::actuator_force(i),
                    value: *force,
                    reason: "is not finite",
                });
            }
        }
        for (i, road) in self.road_input.iter().enumerate() {
            if !(road.z.is_finite() && road.vz.is_finite()) {
                return Err(PlantError::CorruptState {
                    field: names::road_input_z(i),
                    value: road.z,
                    reason: "is not finite",
                });
            }
        }
        self.outputs = plant.outputs();
        self.plant = plant;
        Ok(())
    }

    fn do_step(&mut self, _time: f64, h: f64) -> Result<(), PlantError> {
        self.plant.step(h, &self.forces, &self.road_input)?;
        self.outputs = self.plant.outputs();
        Ok(())
    }
}

fmi_runtime::export_fmi2!(PlantFmu);
