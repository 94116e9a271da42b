//! Run tiers: how much of a case runs.

use serde::{Deserialize, Serialize};

/// How much of a case runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tier {
    /// Seconds per case; runs in `cargo test`.
    Smoke,
    /// The default of `cargo xtask validate`: the whole suite well under an hour on two
    /// cores.
    Standard,
    /// The paper's resolutions and durations; hours.
    Paper,
}

impl Tier {
    /// The tier's name as written on the command line and in metrics.
    pub fn name(self) -> &'static str {
        match self {
            Tier::Smoke => "smoke",
            Tier::Standard => "standard",
            Tier::Paper => "paper",
        }
    }

    /// Parses a tier name.
    pub fn parse(s: &str) -> Option<Tier> {
        match s {
            "smoke" => Some(Tier::Smoke),
            "standard" => Some(Tier::Standard),
            "paper" => Some(Tier::Paper),
            _ => None,
        }
    }
}

impl std::fmt::Display for Tier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
