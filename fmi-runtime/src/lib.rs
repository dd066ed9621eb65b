//! A generic FMI 2.0 Co-Simulation runtime.
//!
//! Three layers, each in its own room:
//! - [`abi`] and the [`export_fmi2!`] macro: the only `unsafe` code. It checks pointers,
//!   converts C arguments into slices and strings, catches panics and calls
//! - [`Instance`]: the safe runtime (state machine, logging, time, FMU state,
//!   serialization) which knows no physics and drives
//! - a model implementing [`FmuModel`], which knows no FMI beyond its variable table.

pub mod abi;
mod error;
mod instance;
mod logging;
#[cfg(feature = "readback")]
pub mod readback;
mod resource;
mod state;
mod table;
pub mod types;

pub use error::FmiError;
pub use instance::{Instance, MachineState};
pub use logging::{Category, Logger};
pub use model_description;
pub use resource::resource_path;
pub use state::{SavedState, STATE_FORMAT_VERSION, STATE_MAGIC};
pub use table::{boolean, integer, real, Access, Builder, Table, ValueKind, ValueType, Variable, Variables};

use model_description::{CoSimulationCapabilities, DefaultExperiment, ModelDescription};
use serde::{de::DeserializeOwned, Serialize};

/// A co-simulation model. The runtime owns one per instance; everything the master can
/// see goes through the variable table, everything that evolves goes through
/// [`FmuModel::exit_initialization`] and [`FmuModel::do_step`].
///
/// `Clone` copies the complete model for `fmi2GetFMUstate`; `Serialize` and
/// `Deserialize` define the payload of a serialized FMU state, so every field that
/// evolves (integrators, filters, random streams) must be part of them.
pub trait FmuModel: Clone + Serialize + DeserializeOwned + Send + 'static {
    type Error: std::error::Error + Send + Sync + 'static;

    const MODEL_IDENTIFIER: &'static str;
    const MODEL_NAME: &'static str;
    const DESCRIPTION: &'static str;
    const DEFAULT_EXPERIMENT: DefaultExperiment;
    /// HTML for `documentation/index.html`, above the generated variable table.
    const DOCUMENTATION: &'static str = "";
    /// Whether the outputs and calculated parameters depend on the parameters in
    /// Initialization Mode (declared in ModelStructure/InitialUnknowns). A model whose
    /// outputs are constants until the first step says false.
    const INITIAL_VALUES_DEPEND_ON_PARAMETERS: bool = true;

    /// The model with every variable at its start value.
    fn new() -> Self;

    /// Fills the variable table. Called once per instance.
    fn variables(variables: &mut Variables<Self>);

    /// Recomputes what depends on parameters (calculated parameters, the outputs at the
    /// start) after the master changed some: called on entering Initialization Mode and
    /// after every Set in it, so that a Get there sees the values set so far. On error
    /// (parameters that are not valid together yet) the model must be unchanged; the
    /// runtime logs a warning and ExitInitializationMode reports the error.
    fn refresh(&mut self, _start_time: f64) -> Result<(), Self::Error> {
        Ok(())
    }

    /// Validates parameters and computes the initial outputs. On error the model must be
    /// unchanged so that the master can correct a parameter and try again. Most models
    /// need nothing beyond [`FmuModel::refresh`], which is the default.
    fn exit_initialization(&mut self, start_time: f64) -> Result<(), Self::Error> {
        self.refresh(start_time)
    }

    /// Advances from `time` by exactly `h` (> 0) with the inputs held. On error the model
    /// must be unchanged (transactional), so that nothing is lost.
    fn do_step(&mut self, time: f64, h: f64) -> Result<(), Self::Error>;

    /// Called on a model decoded from a serialized FMU state before it is accepted: the
    /// bytes are well framed but may be corrupt, so check them and rebuild whatever is
    /// derived from parameters instead of trusting it. An error refuses the state.
    fn restored(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// The model description of `M`, built from its variable table and its start values.
pub fn describe<M: FmuModel>() -> ModelDescription {
    let defaults = M::new();
    let table = Table::<M>::new();
    ModelDescription {
        model_name: M::MODEL_NAME.to_string(),
        model_identifier: M::MODEL_IDENTIFIER.to_string(),
        description: M::DESCRIPTION.to_string(),
        author: "CFABC reference implementation contributors".to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        generation_tool: concat!("fmi-runtime ", env!("CARGO_PKG_VERSION")).to_string(),
        capabilities: CoSimulationCapabilities::default(),
        default_experiment: M::DEFAULT_EXPERIMENT,
        variables: {
            let mut variables: Vec<_> = table
                .variables
                .iter()
                .map(|v| v.to_scalar_variable(&defaults))
                .collect();
            if M::INITIAL_VALUES_DEPEND_ON_PARAMETERS {
                // Cautious: every exact parameter, since the model does not declare which.
                let parameters: Vec<String> = variables
                    .iter()
                    .filter(|v| {
                        v.causality == model_description::Causality::Parameter
                            && matches!(
                                model_description::effective_initial(v),
                                Some(model_description::Initial::Exact)
                            )
                    })
                    .map(|v| v.name.clone())
                    .collect();
                for v in &mut variables {
                    v.initial_dependencies.extend(parameters.iter().cloned());
                }
            }
            variables
        },
    }
}

/// Writes `modelDescription.xml` and `documentation/index.html` of `M` under `dir`, for
/// packaging. Each FMU crate calls this from a small binary so that the description comes
/// from the variable table itself, never from loading the built library.
pub fn write_description_files<M: FmuModel>(dir: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let md = describe::<M>();
    std::fs::create_dir_all(dir.join("documentation"))?;
    std::fs::write(dir.join("modelDescription.xml"), md.to_xml()?)?;
    std::fs::write(
        dir.join("documentation").join("index.html"),
        model_description::to_html(&md, M::DOCUMENTATION),
    )?;
    Ok(())
}

/// The body of each FMU crate's `describe` binary: `<binary> <output-dir>`.
pub fn describe_main<M: FmuModel>() -> std::process::ExitCode {
    let Some(dir) = std::env::args_os().nth(1) else {
        eprintln!("usage: {}-describe <output-dir>", M::MODEL_IDENTIFIER);
        return std::process::ExitCode::from(2);
    };
    match write_description_files::<M>(std::path::Path::new(&dir)) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}: cannot write the model description: {e}", M::MODEL_IDENTIFIER);
            std::process::ExitCode::FAILURE
        }
    }
}
