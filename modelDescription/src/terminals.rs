//! FMI 3.0 terminals: named groups of variables that an importer connects as one, here
//! the measurement bus and the actuator forces between plant and controller.

use crate::{Causality, DescriptionError, ModelDescription};
use std::collections::HashSet;

/// How an importer matches the members of two connected terminals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MatchingRule {
    /// Members are matched by `memberName`, and both terminals have the same members.
    Plug,
    /// Members are matched by `memberName`; either side may lack some.
    Bus,
    /// Members are matched by their order.
    Sequence,
}

impl MatchingRule {
    pub fn as_str(self) -> &'static str {
        match self {
            MatchingRule::Plug => "plug",
            MatchingRule::Bus => "bus",
            MatchingRule::Sequence => "sequence",
        }
    }
}

/// A `TerminalMemberVariable`. Every member of this project is a causal signal
/// (`variableKind="signal"`): no physical flows cross its FMU boundaries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TerminalMember {
    pub variable_name: String,
    pub member_name: String,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Terminal {
    pub name: String,
    pub matching_rule: MatchingRule,
    pub description: String,
    pub members: Vec<TerminalMember>,
}

impl Terminal {
    /// A plug terminal whose member names are the variable names: the interface names
    /// are the same on both sides of a connection, so equal member names pair an output
    /// with the input of the same name.
    pub fn plug<S: Into<String>>(
        name: impl Into<String>,
        description: impl Into<String>,
        variable_names: impl IntoIterator<Item = S>,
    ) -> Self {
        Terminal {
            name: name.into(),
            matching_rule: MatchingRule::Plug,
            description: description.into(),
            members: variable_names
                .into_iter()
                .map(|n| {
                    let variable_name: String = n.into();
                    TerminalMember {
                        member_name: variable_name.clone(),
                        variable_name,
                    }
                })
                .collect(),
        }
    }
}

/// Terminal names unique and non-empty, each terminal with members, member names unique
/// within a terminal (plug and bus match by them), and every member an input or output
/// of `md`: a signal that crosses the FMU boundary, which a parameter or local does not.
pub(crate) fn check(md: &ModelDescription) -> Result<(), DescriptionError> {
    let mut names = HashSet::new();
    for t in &md.terminals {
        let bad = |reason: String| DescriptionError::InvalidTerminal {
            terminal: t.name.clone(),
            reason,
        };
        if t.name.trim().is_empty() {
            return Err(bad("empty name".to_string()));
        }
        if !names.insert(t.name.as_str()) {
            return Err(bad("name used twice".to_string()));
        }
        if t.members.is_empty() {
            return Err(bad("no members".to_string()));
        }
        let mut member_names = HashSet::new();
        for m in &t.members {
            if m.member_name.trim().is_empty() {
                return Err(bad(format!("member `{}` has an empty member name", m.variable_name)));
            }
            if t.matching_rule != MatchingRule::Sequence && !member_names.insert(m.member_name.as_str()) {
                return Err(bad(format!("member name `{}` used twice", m.member_name)));
            }
            let Some(v) = md.variable(&m.variable_name) else {
                return Err(bad(format!("member `{}` is not a variable", m.variable_name)));
            };
            if !matches!(v.causality, Causality::Input | Causality::Output) {
                return Err(bad(format!(
                    "member `{}` is a {}, not an input or output signal",
                    m.variable_name,
                    v.causality.as_str()
                )));
            }
        }
    }
    Ok(())
}
