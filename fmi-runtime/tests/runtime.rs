//! The runtime's behaviour on a toy model, through its safe API.

use fmi_runtime::model_description::DefaultExperiment;
use fmi_runtime::types::Status;
use fmi_runtime::{boolean, integer, real, Api, FmiError, FmuModel, Instance, Logger, MachineState, Variables};
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
enum ToyError {
    #[error("parameter `gain` = {0} must be >= 0")]
    Gain(f64),
    #[error("state `x` diverged to {0}")]
    Diverged(f64),
}

/// x' = gain * u, with a deliberate blow-up when |x| exceeds a limit.
#[derive(Clone, Serialize, Deserialize)]
struct Toy {
    gain: f64,
    u: f64,
    x: f64,
    mode: i32,
    enabled: bool,
    limit: f64,
}

impl FmuModel for Toy {
    type Error = ToyError;
    const MODEL_IDENTIFIER: &'static str = "Toy";
    const MODEL_NAME: &'static str = "Toy";
    const DESCRIPTION: &'static str = "integrator";
    const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
        start_time: 0.0,
        stop_time: 1.0,
        step_size: 0.1,
    };

    fn new() -> Self {
        Toy {
            gain: 1.0,
            u: 0.0,
            x: 0.0,
            mode: 1,
            enabled: true,
            limit: 100.0,
        }
    }

    fn variables(v: &mut Variables<Self>) {
        v.add(real("u", 1, |m: &Self| m.u).input(|m: &mut Self, x| m.u = x));
        v.add(real("x", 2, |m: &Self| m.x).output().unit("m"));
        v.add(
            real("gain", 3, |m: &Self| m.gain)
                .parameter(|m: &mut Self, x| m.gain = x)
                .unit("1/s"),
        );
        v.add(
            real("limit", 4, |m: &Self| m.limit)
                .tunable(|m: &mut Self, x| m.limit = x)
                .range(0.0, 1e6),
        );
        v.add(
            integer("mode", 5, |m: &Self| m.mode)
                .parameter(|m: &mut Self, x| m.mode = x)
                .range(0.0, 3.0),
        );
        v.add(boolean("enabled", 6, |m: &Self| m.enabled).parameter(|m: &mut Self, x| m.enabled = x));
    }

    fn exit_initialization(&mut self, _start_time: f64) -> Result<(), ToyError> {
        if self.gain < 0.0 {
            return Err(ToyError::Gain(self.gain));
        }
        Ok(())
    }

    fn do_step(&mut self, _time: f64, h: f64) -> Result<(), ToyError> {
        let x = self.x + self.gain * self.u * h;
        if x.abs() > self.limit {
            return Err(ToyError::Diverged(x));
        }
        self.x = x;
        Ok(())
    }
}

fn guid() -> String {
    Instance::<Toy>::expected_guid()
}

fn fresh() -> Instance<Toy> {
    Instance::<Toy>::new(Api::Fmi2, "toy instance", &guid(), None, Logger::detached("toy", false))
        .expect("GUID matches")
}

fn initialized() -> Instance<Toy> {
    let mut i = fresh();
    i.setup_experiment(None, 0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i
}

fn x_of(i: &mut Instance<Toy>) -> f64 {
    let mut out = [0.0];
    i.get(&[2], &mut out).unwrap();
    out[0]
}

#[test]
fn wrong_guid_is_refused() {
    let r = Instance::<Toy>::new(
        Api::Fmi2,
        "t",
        "{00000000-0000-0000-0000-000000000000}",
        None,
        Logger::detached("t", true),
    );
    assert!(r.is_err());
}

#[test]
fn calls_out_of_sequence_are_refused_without_changing_state() {
    let mut i = fresh();
    assert!(matches!(i.do_step(0.0, 0.1), Err(FmiError::IllegalCall { .. })));
    assert!(matches!(
        i.exit_initialization_mode(),
        Err(FmiError::IllegalCall { .. })
    ));
    let mut out = [0.0];
    assert!(matches!(i.get(&[2], &mut out), Err(FmiError::IllegalCall { .. })));
    assert!(matches!(i.terminate(), Err(FmiError::IllegalCall { .. })));
    assert_eq!(i.state(), MachineState::Instantiated);
    i.enter_initialization_mode().unwrap();
    assert!(matches!(
        i.setup_experiment(None, 0.0, None),
        Err(FmiError::IllegalCall { .. })
    ));
    assert_eq!(i.state(), MachineState::InitializationMode);
}

#[test]
fn bad_values_are_refused_and_nothing_is_stored() {
    let mut i = fresh();
    i.enter_initialization_mode().unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert!(matches!(i.set(&[3, 1], &[2.0, bad]), Err(FmiError::NonFinite { .. })));
    }
    assert!(matches!(
        i.set(&[99], &[1.0]),
        Err(FmiError::UnknownValueReference { .. })
    ));
    assert!(
        matches!(i.set(&[2], &[1.0]), Err(FmiError::NotSettable { .. })),
        "an output"
    );
    assert!(matches!(i.set(&[5], &[4]), Err(FmiError::OutOfRange { .. })));
    assert!(matches!(i.set(&[3], &[1]), Err(FmiError::UnknownValueReference { .. })));
    let mut g = [0.0];
    i.get(&[3], &mut g).unwrap();
    assert_eq!(
        g[0], 1.0,
        "the valid first value of a refused call is not stored either"
    );
}

#[test]
fn fixed_parameters_are_refused_after_initialization_but_inputs_and_tunables_are_not() {
    let mut i = initialized();
    assert!(matches!(i.set(&[3], &[2.0]), Err(FmiError::NotSettable { .. })));
    assert!(matches!(i.set(&[6], &[false]), Err(FmiError::NotSettable { .. })));
    i.set(&[1, 4], &[1.0, 50.0]).unwrap();
    assert_eq!(i.state(), MachineState::StepComplete);
}

#[test]
fn a_bad_parameter_fails_initialization_and_can_be_corrected() {
    let mut i = fresh();
    i.enter_initialization_mode().unwrap();
    i.set(&[3], &[-1.0]).unwrap();
    let err = i.exit_initialization_mode().unwrap_err();
    assert!(err.to_string().contains("gain"), "{err}");
    assert_eq!(i.state(), MachineState::InitializationMode);
    i.set(&[3], &[2.0]).unwrap();
    i.exit_initialization_mode().unwrap();
    assert_eq!(i.state(), MachineState::StepComplete);
}

#[test]
fn step_sizes_and_communication_points_are_checked() {
    let mut i = initialized();
    for h in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(i.do_step(0.0, h), Err(FmiError::InvalidArgument { .. })),
            "h = {h}"
        );
    }
    assert!(matches!(i.do_step(0.5, 0.1), Err(FmiError::InvalidArgument { .. })));
    i.set(&[1], &[1.0]).unwrap();
    // A master that accumulates t + h with round-off is accepted.
    let mut t = 0.0;
    for _ in 0..10 {
        i.do_step(t, 0.1).unwrap();
        t += 0.1;
    }
    assert!((x_of(&mut i) - 1.0).abs() < 1e-12);
    assert_eq!(i.state(), MachineState::StepComplete);
}

#[test]
fn stop_time_is_enforced() {
    let mut i = fresh();
    i.setup_experiment(None, 0.0, Some(0.2)).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i.do_step(0.0, 0.2).unwrap();
    assert!(i.do_step(0.2, 0.1).is_err());
}

#[test]
fn a_failing_step_loses_nothing_and_reset_recovers() {
    let mut i = initialized();
    i.set(&[1], &[1.0]).unwrap();
    i.do_step(0.0, 0.5).unwrap();
    i.set(&[1], &[1e6]).unwrap();
    let err = i.do_step(0.5, 0.5).unwrap_err();
    assert!(err.to_string().contains("diverged"), "{err}");
    assert_eq!(i.state(), MachineState::Error);
    assert_eq!(
        x_of(&mut i),
        0.5,
        "the state before the failed step is kept and readable"
    );
    i.reset().unwrap();
    assert_eq!(i.state(), MachineState::Instantiated);
    i.enter_initialization_mode().unwrap();
    assert_eq!(x_of(&mut i), 0.0);
}

#[test]
fn fmu_states_restore_exactly_and_foreign_ones_are_refused() {
    let mut i = initialized();
    i.set(&[1], &[0.3]).unwrap();
    i.do_step(0.0, 0.1).unwrap();
    let saved = i.get_fmu_state(0).unwrap();
    i.do_step(0.1, 0.1).unwrap();
    let after_one = x_of(&mut i);
    i.set_fmu_state(saved).unwrap();
    assert_eq!(i.time(), 0.1);
    i.do_step(0.1, 0.1).unwrap();
    assert_eq!(x_of(&mut i).to_bits(), after_one.to_bits());

    // Overwriting in place keeps the handle.
    assert_eq!(i.get_fmu_state(saved).unwrap(), saved);
    assert!(i.set_fmu_state(saved + 8).is_err());
    assert!(i.get_fmu_state(12345).is_err());

    let bytes = i.serialize_fmu_state("fmi2SerializeFMUstate", saved).unwrap();
    i.free_fmu_state(saved).unwrap();
    assert!(i.set_fmu_state(saved).is_err(), "freed");
    let mut other = fresh();
    let restored = other.deserialize_fmu_state(&bytes, 0).unwrap();
    other.set_fmu_state(restored).unwrap();
    assert_eq!(other.state(), MachineState::StepComplete);
    assert_eq!(x_of(&mut other).to_bits(), after_one.to_bits());

    let mut corrupt = bytes.clone();
    corrupt[0] ^= 0xff;
    assert!(other.deserialize_fmu_state(&corrupt, 0).is_err());
    assert!(other.deserialize_fmu_state(&bytes[..bytes.len() - 1], 0).is_err());
    let mut wrong_version = bytes.clone();
    wrong_version[8] = 99;
    assert!(other
        .deserialize_fmu_state(&wrong_version, 0)
        .unwrap_err()
        .to_string()
        .contains("version"));
}

#[test]
fn status_queries_answer() {
    let mut i = initialized();
    i.do_step(0.0, 0.25).unwrap();
    assert_eq!(
        i.get_real_status(fmi_runtime::types::fmi2LastSuccessfulTime).unwrap(),
        (Status::Ok, 0.25)
    );
    assert_eq!(
        i.get_boolean_status(fmi_runtime::types::fmi2Terminated).unwrap(),
        (Status::Ok, false)
    );
    assert_eq!(i.get_integer_status(0).unwrap(), Status::Discard);
}

#[test]
fn model_description_is_consistent() {
    let md = fmi_runtime::describe::<Toy>();
    let xml = md.to_xml().unwrap();
    assert!(xml.contains(r#"name="gain""#));
    assert!(xml.contains(&guid()));
    assert!(!xml.contains("NaN"));
}

fn fresh_fmi3() -> Instance<Toy> {
    let token = Instance::<Toy>::expected_token(Api::Fmi3).expect("the toy's token");
    Instance::<Toy>::new(Api::Fmi3, "toy 3", &token, None, Logger::detached("toy 3", false)).expect("token matches")
}

#[test]
fn each_version_answers_to_its_own_token_only() {
    let token = Instance::<Toy>::expected_token(Api::Fmi3).unwrap();
    assert_ne!(token, guid(), "the FMI 3.0 token is derived from the FMI 3.0 document");
    let logger = || Logger::detached("t", false);
    let refused = Instance::<Toy>::new(Api::Fmi3, "t", &guid(), None, logger());
    let message = refused.err().expect("the FMI 2.0 GUID is not an FMI 3.0 token");
    assert!(
        message.starts_with("fmi3InstantiateCoSimulation: instantiationToken"),
        "{message}"
    );
    assert!(Instance::<Toy>::new(Api::Fmi3, "t", &token, None, logger()).is_ok());
}

#[test]
fn fmi3_time_is_value_reference_zero_and_cannot_be_set() {
    let mut i = fresh_fmi3();
    i.enter_initialization_mode_with(None, 2.5, Some(10.0)).unwrap();
    let mut t = [f64::NAN];
    i.get(&[0], &mut t).unwrap();
    assert_eq!(t[0], 2.5);
    i.exit_initialization_mode().unwrap();
    i.do_step(2.5, 0.25).unwrap();
    i.get(&[0], &mut t).unwrap();
    assert_eq!(t[0], 2.75);
    let refused = i.set(&[0], &[1.0]).unwrap_err().to_string();
    assert!(
        refused.contains("fmi3SetFloat64") && refused.contains("`time`"),
        "{refused}"
    );
    // FMI 2.0 has no such variable: vr 0 is simply unknown there.
    let mut fmi2 = initialized();
    let unknown = fmi2.get(&[0], &mut t).unwrap_err().to_string();
    assert!(unknown.contains("unknown Real value reference 0"), "{unknown}");
    assert!(fmi2.set(&[0], &[1.0]).is_err());
}

#[test]
fn fmi3_enter_initialization_refuses_a_bad_experiment_as_a_whole() {
    let mut i = fresh_fmi3();
    let e = i
        .enter_initialization_mode_with(None, 1.0, Some(0.5))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("fmi3EnterInitializationMode: stopTime = 0.5 is before startTime = 1"),
        "{e}"
    );
    assert_eq!(i.state(), MachineState::Instantiated);
    i.enter_initialization_mode_with(Some(1e-6), 1.0, None).unwrap();
    assert_eq!(i.state(), MachineState::InitializationMode);
    assert!(
        i.enter_initialization_mode_with(None, 0.0, None).is_err(),
        "only from Instantiated"
    );
}

#[test]
fn messages_name_the_calls_types_and_states_of_the_instance_version() {
    let mut i = fresh_fmi3();
    let e = i.do_step(0.0, 0.1).unwrap_err().to_string();
    assert_eq!(
        e,
        "fmi3DoStep: illegal call sequence, not allowed in state Instantiated"
    );
    i.enter_initialization_mode_with(None, 0.0, None).unwrap();
    i.exit_initialization_mode().unwrap();
    let e = i
        .enter_initialization_mode_with(None, 0.0, None)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "fmi3EnterInitializationMode: illegal call sequence, not allowed in state Step Mode"
    );
    let mut n = [0];
    let e = i.get(&[99], &mut n).unwrap_err().to_string();
    assert_eq!(e, "fmi3GetInt32: unknown Int32 value reference 99");
    i.do_step(0.0, 1.0).unwrap();
    let e = i.do_step(1.0, 1e-300).unwrap_err().to_string();
    assert!(e.contains("h = 1e-300"), "{e}");
    assert!(e.len() < 200, "times print compactly: {e}");

    let mut i = initialized();
    let e = i.do_step(0.0, -1.0).unwrap_err().to_string();
    assert_eq!(
        e,
        "fmi2DoStep: communicationStepSize = -1 at t = 0; it must be a positive finite number"
    );
    let e = i.set(&[1], &[f64::NAN]).unwrap_err().to_string();
    assert_eq!(e, "fmi2SetReal: `u` = NaN is not a finite number");
}

#[test]
fn fmu_states_do_not_cross_versions() {
    let mut two = initialized();
    let saved = two.get_fmu_state(0).unwrap();
    let bytes = two.serialize_fmu_state("fmi2SerializeFMUstate", saved).unwrap();
    let mut three = fresh_fmi3();
    let e = three.deserialize_fmu_state(&bytes, 0).unwrap_err().to_string();
    assert!(e.starts_with("fmi3DeserializeFMUState: state of GUID"), "{e}");
}
