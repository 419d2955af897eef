//! The variable schema a model is trained on: names, groups and units. Datasets and model files
//! carry it, and a model refuses to score data of another schema (checked by hash).

use serde::{Deserialize, Serialize};

/// The role of a variable in the DBN.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Group {
    /// Constant over a trajectory; a parent, never a child.
    Parameter,
    /// Set or estimated by software.
    Software,
    /// Measured, or computed directly from measurements.
    Hardware,
}

/// One variable.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct VariableSpec {
    /// Unique name.
    pub name: String,
    /// Group.
    pub group: Group,
    /// Unit.
    pub unit: String,
}

/// An ordered list of variables.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Schema {
    /// The variables, in state-vector order.
    pub variables: Vec<VariableSpec>,
}

impl Schema {
    /// A schema of these variables.
    pub fn new(variables: Vec<VariableSpec>) -> Self {
        Self { variables }
    }

    /// Number of variables.
    pub fn len(&self) -> usize {
        self.variables.len()
    }

    /// Whether it has no variables.
    pub fn is_empty(&self) -> bool {
        self.variables.is_empty()
    }

    /// A 64-bit FNV-1a hash of names, groups and units in order: equal schemas, equal hashes.
    pub fn hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |bytes: &[u8]| {
            for b in bytes {
                h ^= u64::from(*b);
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
            h ^= 0xff;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        };
        for v in &self.variables {
            eat(v.name.as_bytes());
            eat(&[v.group as u8]);
            eat(v.unit.as_bytes());
        }
        h
    }

    /// Indices of the variables of `group`.
    pub fn indices(&self, group: Group) -> Vec<usize> {
        (0..self.len())
            .filter(|&i| self.variables[i].group == group)
            .collect()
    }
}
