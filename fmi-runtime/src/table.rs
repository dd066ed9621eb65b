//! The variable table: one entry per FMI variable, the single source of its name, value
//! reference, type, causality, variability, unit, range, start value (read from a freshly
//! constructed model) and dependencies. The XML, the GUID and the getters and setters all
//! come from it.

use crate::api::{Api, Call};
use crate::FmuModel;
use model_description::{Causality, DependencyKind, Initial, ScalarVariable, Variability, VariableType};

pub type Getter<M, T> = Box<dyn Fn(&M) -> T + Send + Sync>;
pub type Setter<M, T> = Box<dyn Fn(&mut M, T) + Send + Sync>;

pub enum Access<M> {
    Real {
        get: Getter<M, f64>,
        set: Option<Setter<M, f64>>,
    },
    Integer {
        get: Getter<M, i32>,
        set: Option<Setter<M, i32>>,
    },
    Boolean {
        get: Getter<M, bool>,
        set: Option<Setter<M, bool>>,
    },
}

impl<M> Access<M> {
    pub fn kind(&self) -> ValueKind {
        match self {
            Access::Real { .. } => ValueKind::Real,
            Access::Integer { .. } => ValueKind::Integer,
            Access::Boolean { .. } => ValueKind::Boolean,
        }
    }

    pub fn type_name(&self) -> &'static str {
        self.kind().name()
    }

    fn has_setter(&self) -> bool {
        match self {
            Access::Real { set, .. } => set.is_some(),
            Access::Integer { set, .. } => set.is_some(),
            Access::Boolean { set, .. } => set.is_some(),
        }
    }
}

/// One FMI variable, as the runtime stores it. Built with [`real`], [`integer`] or
/// [`boolean`] and added to a [`Variables`] list.
pub struct Variable<M> {
    pub name: String,
    pub value_reference: u32,
    pub description: String,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub unit: Option<&'static str>,
    pub display_unit: Option<&'static str>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub access: Access<M>,
    pub dependencies: Vec<String>,
    /// The kind of each of `dependencies`; empty: `dependent` for all.
    pub dependency_kinds: Vec<DependencyKind>,
    /// For a state derivative `der(x)`: the name of the continuous state `x`.
    pub derivative_of: Option<String>,
}

/// The value types a variable can have: how each is wrapped into an [`Access`], found in
/// one, and named in the FMI functions that read and write it.
pub trait ValueType: Copy + 'static {
    const DEFAULT_VARIABILITY: Variability;
    const KIND: ValueKind;
    const GET: Call;
    const SET: Call;
    fn access<M>(get: Getter<M, Self>, set: Option<Setter<M, Self>>) -> Access<M>;
    fn getter<M>(access: &Access<M>) -> Option<&Getter<M, Self>>;
    fn setter<M>(access: &Access<M>) -> Option<&Setter<M, Self>>;
    /// The value as a number for finiteness and range checks; `None` for Booleans.
    fn as_real(self) -> Option<f64>;
    /// The independent variable `time` as a value of this type: only a Real is one.
    fn from_time(_time: f64) -> Option<Self> {
        None
    }
}

impl ValueType for f64 {
    const DEFAULT_VARIABILITY: Variability = Variability::Continuous;
    const KIND: ValueKind = ValueKind::Real;
    const GET: Call = Call::GetReal;
    const SET: Call = Call::SetReal;
    fn access<M>(get: Getter<M, f64>, set: Option<Setter<M, f64>>) -> Access<M> {
        Access::Real { get, set }
    }
    fn getter<M>(access: &Access<M>) -> Option<&Getter<M, f64>> {
        match access {
            Access::Real { get, .. } => Some(get),
            _ => None,
        }
    }
    fn setter<M>(access: &Access<M>) -> Option<&Setter<M, f64>> {
        match access {
            Access::Real { set, .. } => set.as_ref(),
            _ => None,
        }
    }
    fn as_real(self) -> Option<f64> {
        Some(self)
    }
    fn from_time(time: f64) -> Option<Self> {
        Some(time)
    }
}

impl ValueType for i32 {
    const DEFAULT_VARIABILITY: Variability = Variability::Discrete;
    const KIND: ValueKind = ValueKind::Integer;
    const GET: Call = Call::GetInteger;
    const SET: Call = Call::SetInteger;
    fn access<M>(get: Getter<M, i32>, set: Option<Setter<M, i32>>) -> Access<M> {
        Access::Integer { get, set }
    }
    fn getter<M>(access: &Access<M>) -> Option<&Getter<M, i32>> {
        match access {
            Access::Integer { get, .. } => Some(get),
            _ => None,
        }
    }
    fn setter<M>(access: &Access<M>) -> Option<&Setter<M, i32>> {
        match access {
            Access::Integer { set, .. } => set.as_ref(),
            _ => None,
        }
    }
    fn as_real(self) -> Option<f64> {
        Some(f64::from(self))
    }
}

impl ValueType for bool {
    const DEFAULT_VARIABILITY: Variability = Variability::Discrete;
    const KIND: ValueKind = ValueKind::Boolean;
    const GET: Call = Call::GetBoolean;
    const SET: Call = Call::SetBoolean;
    fn access<M>(get: Getter<M, bool>, set: Option<Setter<M, bool>>) -> Access<M> {
        Access::Boolean { get, set }
    }
    fn getter<M>(access: &Access<M>) -> Option<&Getter<M, bool>> {
        match access {
            Access::Boolean { get, .. } => Some(get),
            _ => None,
        }
    }
    fn setter<M>(access: &Access<M>) -> Option<&Setter<M, bool>> {
        match access {
            Access::Boolean { set, .. } => set.as_ref(),
            _ => None,
        }
    }
    fn as_real(self) -> Option<f64> {
        None
    }
}

/// A variable being described; its value type fixes the setter's signature.
pub struct Builder<M, T: ValueType> {
    variable: Variable<M>,
    get: Getter<M, T>,
    set: Option<Setter<M, T>>,
}

fn builder<M: 'static, T: ValueType>(
    name: impl Into<String>,
    value_reference: u32,
    get: Getter<M, T>,
) -> Builder<M, T> {
    Builder {
        variable: Variable {
            name: name.into(),
            value_reference,
            description: String::new(),
            causality: Causality::Local,
            variability: T::DEFAULT_VARIABILITY,
            initial: None,
            unit: None,
            display_unit: None,
            min: None,
            max: None,
            // Replaced by the real accessor in `build`.
            access: Access::Boolean {
                get: Box::new(|_| false),
                set: None,
            },
            dependencies: Vec::new(),
            dependency_kinds: Vec::new(),
            derivative_of: None,
        },
        get,
        set: None,
    }
}

pub fn real<M: 'static>(
    name: impl Into<String>,
    value_reference: u32,
    get: impl Fn(&M) -> f64 + Send + Sync + 'static,
) -> Builder<M, f64> {
    builder(name, value_reference, Box::new(get))
}

pub fn integer<M: 'static>(
    name: impl Into<String>,
    value_reference: u32,
    get: impl Fn(&M) -> i32 + Send + Sync + 'static,
) -> Builder<M, i32> {
    builder(name, value_reference, Box::new(get))
}

pub fn boolean<M: 'static>(
    name: impl Into<String>,
    value_reference: u32,
    get: impl Fn(&M) -> bool + Send + Sync + 'static,
) -> Builder<M, bool> {
    builder(name, value_reference, Box::new(get))
}

impl<M, T: ValueType> Builder<M, T> {
    /// A fixed parameter, set before initialization ends.
    pub fn parameter(mut self, set: impl Fn(&mut M, T) + Send + Sync + 'static) -> Self {
        self.variable.causality = Causality::Parameter;
        self.variable.variability = Variability::Fixed;
        self.set = Some(Box::new(set));
        self
    }

    /// A tunable parameter: may also be changed between steps.
    pub fn tunable(mut self, set: impl Fn(&mut M, T) + Send + Sync + 'static) -> Self {
        self.variable.causality = Causality::Parameter;
        self.variable.variability = Variability::Tunable;
        self.set = Some(Box::new(set));
        self
    }

    pub fn input(mut self, set: impl Fn(&mut M, T) + Send + Sync + 'static) -> Self {
        self.variable.causality = Causality::Input;
        self.set = Some(Box::new(set));
        self
    }

    /// An output that depends on no input at the same instant (`dependencies=""`)
    /// unless [`Builder::depends_on`] says otherwise.
    pub fn output(mut self) -> Self {
        self.variable.causality = Causality::Output;
        self
    }

    /// A parameter the model computes from other parameters.
    pub fn calculated_parameter(mut self) -> Self {
        self.variable.causality = Causality::CalculatedParameter;
        self.variable.variability = Variability::Fixed;
        self.variable.initial = Some(Initial::Calculated);
        self
    }

    pub fn depends_on(mut self, inputs: &[&str]) -> Self {
        self.variable.dependencies = inputs.iter().map(|s| s.to_string()).collect();
        self.variable.dependency_kinds.clear();
        self
    }

    /// The knowns (inputs, and with Model Exchange continuous states) this output or state
    /// derivative depends on at the same instant, each with its kind.
    pub fn depends_with(mut self, knowns: impl IntoIterator<Item = (String, DependencyKind)>) -> Self {
        let (names, kinds) = knowns.into_iter().unzip();
        self.variable.dependencies = names;
        self.variable.dependency_kinds = kinds;
        self
    }

    /// The derivative `der(state)` of a continuous state (Model Exchange): a local
    /// continuous Real whose getter reads the derivative the model last computed. The
    /// order of these variables in the table is the order of the state vector.
    pub fn derivative_of(mut self, state: impl Into<String>) -> Self {
        self.variable.derivative_of = Some(state.into());
        self
    }

    pub fn describe(mut self, description: impl Into<String>) -> Self {
        self.variable.description = description.into();
        self
    }

    /// The unit: a name, or `None` for a dimensionless variable (so that tables of
    /// similar variables can pass either).
    pub fn unit(mut self, unit: impl Into<Option<&'static str>>) -> Self {
        self.variable.unit = unit.into();
        self
    }

    pub fn display_unit(mut self, unit: impl Into<Option<&'static str>>) -> Self {
        self.variable.display_unit = unit.into();
        self
    }

    pub fn min(mut self, min: f64) -> Self {
        self.variable.min = Some(min);
        self
    }

    pub fn max(mut self, max: f64) -> Self {
        self.variable.max = Some(max);
        self
    }

    pub fn range(self, min: f64, max: f64) -> Self {
        self.min(min).max(max)
    }

    pub fn build(self) -> Variable<M> {
        let mut variable = self.variable;
        variable.access = T::access(self.get, self.set);
        variable
    }
}

/// The list an FMU's `variables` function fills.
pub struct Variables<M> {
    list: Vec<Variable<M>>,
}

impl<M> Default for Variables<M> {
    fn default() -> Self {
        Variables { list: Vec::new() }
    }
}

impl<M> Variables<M> {
    pub fn add<T: ValueType>(&mut self, variable: Builder<M, T>) {
        self.list.push(variable.build());
    }

    pub fn into_vec(self) -> Vec<Variable<M>> {
        self.list
    }
}

impl<M> Variable<M> {
    /// Whether the master may set this variable in the given phase.
    pub fn is_settable(&self, before_initialization_end: bool) -> bool {
        self.access.has_setter()
            && match self.causality {
                Causality::Input => true,
                Causality::Parameter => before_initialization_end || self.variability == Variability::Tunable,
                _ => false,
            }
    }

    /// Whether the XML carries a start value for this variable.
    fn carries_start(&self) -> bool {
        matches!(self.causality, Causality::Input | Causality::Parameter)
            || matches!(self.initial, Some(Initial::Exact | Initial::Approx))
            || self.variability == Variability::Constant
    }

    pub fn to_scalar_variable(&self, defaults: &M) -> ScalarVariable {
        let with_start = self.carries_start();
        let value_type = match &self.access {
            Access::Real { get, .. } => VariableType::Real {
                unit: self.unit,
                display_unit: self.display_unit,
                min: self.min,
                max: self.max,
                start: with_start.then(|| get(defaults)),
            },
            Access::Integer { get, .. } => VariableType::Integer {
                min: self.min.map(|x| x as i32),
                max: self.max.map(|x| x as i32),
                start: with_start.then(|| get(defaults)),
            },
            Access::Boolean { get, .. } => VariableType::Boolean {
                start: with_start.then(|| get(defaults)),
            },
        };
        ScalarVariable {
            name: self.name.clone(),
            value_reference: self.value_reference,
            description: self.description.clone(),
            causality: self.causality,
            variability: self.variability,
            initial: self.initial,
            value_type,
            dependencies: self.dependencies.clone(),
            dependency_kinds: self.dependency_kinds.clone(),
            derivative: self.derivative_of.clone(),
            // Restricted to the knowns of Initialization Mode by `describe`.
            initial_dependencies: self.dependencies.clone(),
        }
    }
}

/// Value reference -> position in the table, for one value type. Every get and set goes
/// through it, so references up to a few times the table size are indexed directly and
/// only sparse ones are searched.
struct ReferenceIndex {
    dense: Vec<u32>,
    sparse: Vec<(u32, u32)>,
}

impl ReferenceIndex {
    const ABSENT: u32 = u32::MAX;

    fn new(mut pairs: Vec<(u32, u32)>) -> Self {
        // Duplicates are refused by `Table::check` before any lookup matters.
        pairs.sort_unstable();
        pairs.dedup_by_key(|p| p.0);
        let max = pairs.last().map_or(0, |p| p.0 as usize);
        if max < 16 * pairs.len() + 4096 {
            let mut dense = vec![Self::ABSENT; max + 1];
            for (vr, i) in &pairs {
                dense[*vr as usize] = *i;
            }
            ReferenceIndex {
                dense,
                sparse: Vec::new(),
            }
        } else {
            ReferenceIndex {
                dense: Vec::new(),
                sparse: pairs,
            }
        }
    }

    fn get(&self, vr: u32) -> Option<usize> {
        if !self.dense.is_empty() {
            return self
                .dense
                .get(vr as usize)
                .filter(|&&i| i != Self::ABSENT)
                .map(|&i| i as usize);
        }
        self.sparse
            .binary_search_by_key(&vr, |p| p.0)
            .ok()
            .map(|k| self.sparse[k].1 as usize)
    }
}

/// The variable table of one FMU with lookups by value reference per type.
pub struct Table<M> {
    pub variables: Vec<Variable<M>>,
    real: ReferenceIndex,
    integer: ReferenceIndex,
    boolean: ReferenceIndex,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueKind {
    Real,
    Integer,
    Boolean,
}

impl ValueKind {
    /// The FMI 2.0 type name.
    pub fn name(self) -> &'static str {
        self.name_in(Api::Fmi2)
    }

    pub fn name_in(self, api: Api) -> &'static str {
        match (self, api) {
            (ValueKind::Real, Api::Fmi2) => "Real",
            (ValueKind::Real, Api::Fmi3) => "Float64",
            (ValueKind::Integer, Api::Fmi2) => "Integer",
            (ValueKind::Integer, Api::Fmi3) => "Int32",
            (ValueKind::Boolean, _) => "Boolean",
        }
    }
}

impl<M: FmuModel> Table<M> {
    pub fn new() -> Self {
        let mut list = Variables::default();
        M::variables(&mut list);
        let variables = list.into_vec();
        let of_kind = |kind: ValueKind| {
            let pairs = variables
                .iter()
                .enumerate()
                .filter(|(_, v)| v.access.kind() == kind)
                .map(|(i, v)| (v.value_reference, i as u32))
                .collect();
            ReferenceIndex::new(pairs)
        };
        Table {
            real: of_kind(ValueKind::Real),
            integer: of_kind(ValueKind::Integer),
            boolean: of_kind(ValueKind::Boolean),
            variables,
        }
    }

    /// The continuous states as (state, derivative) positions in the table, in the order
    /// of the state vector (that of the derivatives). Empty without Model Exchange.
    pub fn states(&self) -> Vec<(usize, usize)> {
        self.variables
            .iter()
            .enumerate()
            .filter_map(|(d, v)| {
                let state = v.derivative_of.as_deref()?;
                self.variables.iter().position(|x| x.name == state).map(|x| (x, d))
            })
            .collect()
    }

    /// The position in the table of the variable of `kind` with reference `vr`.
    pub fn index_of(&self, kind: ValueKind, vr: u32) -> Option<usize> {
        match kind {
            ValueKind::Real => &self.real,
            ValueKind::Integer => &self.integer,
            ValueKind::Boolean => &self.boolean,
        }
        .get(vr)
    }

    pub fn lookup(&self, kind: ValueKind, vr: u32) -> Option<&Variable<M>> {
        let index = match kind {
            ValueKind::Real => &self.real,
            ValueKind::Integer => &self.integer,
            ValueKind::Boolean => &self.boolean,
        };
        index.get(vr).map(|i| &self.variables[i])
    }

    /// Problems that would make the table inconsistent: duplicate names, a value
    /// reference used twice (across all types: FMI 3.0 demands it, and one numbering
    /// serves both versions), value reference 0 (FMI 3.0's `time`), parameters and inputs
    /// without a setter.
    pub fn check(&self) -> Vec<String> {
        let mut problems = Vec::new();
        let mut names = std::collections::HashSet::new();
        let mut references: std::collections::HashMap<u32, &str> = std::collections::HashMap::new();
        for v in &self.variables {
            if !names.insert(v.name.as_str()) {
                problems.push(format!("{}: name used twice", v.name));
            }
            if v.value_reference == model_description::TIME_VALUE_REFERENCE {
                problems.push(format!(
                    "{}: value reference {} is reserved for the FMI 3.0 independent variable `time`",
                    v.name, v.value_reference
                ));
            } else if let Some(first) = references.insert(v.value_reference, v.name.as_str()) {
                problems.push(format!(
                    "{}: value reference {} is also used by `{first}`",
                    v.name, v.value_reference
                ));
            }
            if matches!(v.causality, Causality::Parameter | Causality::Input) && !v.access.has_setter() {
                problems.push(format!(
                    "{}: {} without a setter of its type",
                    v.name,
                    v.causality.as_str()
                ));
            }
        }
        problems
    }
}

impl<M: FmuModel> Default for Table<M> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::ReferenceIndex;
    use crate::{boolean, integer, real, FmuModel, Table, Variables};
    use model_description::DefaultExperiment;
    use serde::{Deserialize, Serialize};

    /// A table that breaks the value-reference rules twice.
    #[derive(Clone, Serialize, Deserialize)]
    struct Clashing {
        x: f64,
        n: i32,
        b: bool,
    }

    impl FmuModel for Clashing {
        type Error = std::convert::Infallible;
        const MODEL_IDENTIFIER: &'static str = "Clashing";
        const MODEL_NAME: &'static str = "Clashing";
        const DESCRIPTION: &'static str = "value references used twice";
        const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            step_size: 0.1,
        };
        fn new() -> Self {
            Clashing { x: 0.0, n: 0, b: false }
        }
        fn variables(v: &mut Variables<Self>) {
            v.add(real("x", 1, |m: &Self| m.x).output());
            // Another type, the same number: FMI 2.0 would allow it, FMI 3.0 does not.
            v.add(integer("n", 1, |m: &Self| m.n).output());
            // FMI 3.0's `time`.
            v.add(boolean("b", 0, |m: &Self| m.b).output());
            v.add(real("y", 2, |m: &Self| m.x).output());
        }
        fn do_step(&mut self, _time: f64, _h: f64) -> Result<(), Self::Error> {
            Ok(())
        }
    }

    #[test]
    fn check_refuses_a_value_reference_shared_across_types_and_zero() {
        let problems = Table::<Clashing>::new().check();
        assert_eq!(problems.len(), 2, "{problems:?}");
        assert!(
            problems[0].starts_with("n: value reference 1 is also used by `x`"),
            "{problems:?}"
        );
        assert!(
            problems[1].starts_with("b: value reference 0 is reserved"),
            "{problems:?}"
        );
    }

    #[test]
    fn dense_and_sparse_indices_agree() {
        let pairs = vec![(5, 0), (1, 1), (4000, 2), (7, 3)];
        let dense = ReferenceIndex::new(pairs.clone());
        assert!(!dense.dense.is_empty());
        let sparse = ReferenceIndex::new(vec![(5, 0), (1, 1), (4_000_000_000, 2), (7, 3)]);
        assert!(sparse.dense.is_empty());
        for (vr, i) in [(5, 0), (1, 1), (7, 3)] {
            assert_eq!(dense.get(vr), Some(i));
            assert_eq!(sparse.get(vr), Some(i));
        }
        assert_eq!(dense.get(4000), Some(2));
        assert_eq!(sparse.get(4_000_000_000), Some(2));
        for missing in [0, 2, 6, 3999, 4001, u32::MAX] {
            assert_eq!(dense.get(missing), None);
            assert_eq!(sparse.get(missing), None);
        }
    }
}
