//! The workload of `tests/valgrind.sh`: `cycles` instantiate / initialize / step / free
//! cycles of each packaged FMU through its C ABI, with the FMU-state functions, a
//! refused call (whose error message is allocated and logged) and Terminate in each.
//!
//! `cargo run --release -p abi-conformance --example fmu_cycles -- [cycles] [steps]`
//! (defaults 1000 and 10).

use abi_conformance::{both, AnyFmu, AnyInstance, Kind, State, Status, STEP};
use std::process::ExitCode;

fn cycle(fmu: &'static abi_conformance::Fmu, steps: usize) -> Result<(), String> {
    let mut inst = fmu.instantiate("valgrind cycle");
    inst.drive_to(State::InitializationMode);
    let check = |s: Status, what: &str| {
        if s == Status::OK {
            Ok(())
        } else {
            Err(format!("{}: {what} returned {s:?}", fmu.model_identifier))
        }
    };
    check(inst.exit_initialization_mode(), "fmi2ExitInitializationMode")?;
    for _ in 0..steps {
        check(inst.do_step(STEP), "fmi2DoStep")?;
    }
    let (s, state) = inst.get_fmu_state();
    check(s, "fmi2GetFMUstate")?;
    let (s, bytes) = inst.serialize_fmu_state(state);
    check(s, "fmi2SerializeFMUstate")?;
    let (s, mut copy) = inst.deserialize_fmu_state(&bytes);
    check(s, "fmi2DeSerializeFMUstate")?;
    check(inst.set_fmu_state(copy), "fmi2SetFMUstate")?;
    check(inst.free_fmu_state(&mut copy), "fmi2FreeFMUstate")?;
    // A refused call: its message is formatted, logged and freed.
    let unknown = inst.md().unknown_value_reference(Kind::Real);
    if inst.set_real(&[unknown], &[1.0]) != Status::ERROR {
        return Err("an unknown value reference was accepted".into());
    }
    check(inst.do_step(STEP), "fmi2DoStep after SetFMUstate")?;
    inst.check_getters_finite()?;
    check(inst.terminate(), "fmi2Terminate")?;
    // `state` is left for fmi2FreeInstance to free, as a master that forgets it would.
    drop(inst); // fmi2FreeInstance
    Ok(())
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let cycles: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let steps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(10);
    for fmu in both() {
        for i in 0..cycles {
            if let Err(e) = cycle(fmu, steps) {
                eprintln!("cycle {i}: {e}");
                return ExitCode::FAILURE;
            }
        }
        println!("{}: {cycles} cycles of {steps} steps done", fmu.model_identifier);
    }
    ExitCode::SUCCESS
}
