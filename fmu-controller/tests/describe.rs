//! The `describe` binary that packaging calls (FMI 2.0 by default, FMI 3.0 with
//! `--fmi 3`) and the tokens build.rs compiled in.

use std::path::Path;

const BINARY: &str = env!("CARGO_BIN_EXE_CfabcController-describe");

#[test]
fn writes_fmi2_by_default_and_fmi3_on_request() {
    let problems =
        fmi_runtime::conformance::describe_binary_problems::<fmu_controller::ControllerFmu>(Path::new(BINARY));
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn bad_arguments_print_one_usage_line_and_exit_2() {
    let problems =
        fmi_runtime::conformance::describe_argument_problems::<fmu_controller::ControllerFmu>(Path::new(BINARY));
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn build_time_tokens_are_those_of_the_written_descriptions() {
    let problems = fmi_runtime::conformance::build_token_problems::<fmu_controller::ControllerFmu>(
        fmu_controller::tokens::GUID,
        fmu_controller::tokens::INSTANTIATION_TOKEN,
    );
    assert!(problems.is_empty(), "{problems:#?}");
}
