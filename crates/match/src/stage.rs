//! The methods a pipeline chains (`--method zoomout,dnd`).

use std::fmt;

use serde::Serialize;

use crate::error::{MatchError, Result};

/// One method of a chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum Stage {
    /// ZoomOut (Melzi et al. 2019) with the published recovery, k0 → k.
    ZoomOut,
    /// DND (thesis ch. 2): denoise the current pointwise map into a precise map, or deblur the
    /// given functional map when there is no pointwise map yet.
    Dnd,
    /// ICP of Ovsjanikov et al. 2012 (vertex recovery, Procrustes) at the current size.
    Icp,
    /// RHM (thesis ch. 3): reversible harmonic maps, joint in both directions.
    Rhm,
    /// Elastic correspondence (thesis ch. 4), joint in both directions, from the current map
    /// and the reverse map of a joint stage before it (else the nearest-neighbour inverse).
    Elastic,
}

/// Names accepted by [`Stage::parse_chain`].
pub const KNOWN: &str = "zoomout, dnd, icp, rhm, elastic";

impl Stage {
    /// Name in chains and reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::ZoomOut => "zoomout",
            Stage::Dnd => "dnd",
            Stage::Icp => "icp",
            Stage::Rhm => "rhm",
            Stage::Elastic => "elastic",
        }
    }

    /// Parses one name (case-insensitive).
    ///
    /// # Errors
    /// `UnknownMethod` naming it and the known ones.
    pub fn parse(name: &str) -> Result<Self> {
        match name.trim().to_ascii_lowercase().as_str() {
            "zoomout" => Ok(Stage::ZoomOut),
            "dnd" => Ok(Stage::Dnd),
            "icp" => Ok(Stage::Icp),
            "rhm" => Ok(Stage::Rhm),
            "elastic" => Ok(Stage::Elastic),
            _ => Err(MatchError::UnknownMethod {
                name: name.trim().to_string(),
                known: KNOWN,
            }),
        }
    }

    /// Parses a comma-separated chain such as `zoomout,dnd`.
    ///
    /// # Errors
    /// `UnknownMethod`, or `InvalidChain` for an empty chain.
    pub fn parse_chain(chain: &str) -> Result<Vec<Self>> {
        let stages: Vec<Stage> = chain
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(Stage::parse)
            .collect::<Result<_>>()?;
        if stages.is_empty() {
            return Err(MatchError::InvalidChain {
                chain: chain.to_string(),
                reason: "no method given",
            });
        }
        Ok(stages)
    }

    /// True for the stages that run both directions at once (`rhm`, `elastic`).
    pub fn is_joint(self) -> bool {
        matches!(self, Stage::Rhm | Stage::Elastic)
    }

    /// The chain as text (`zoomout,dnd`).
    pub fn chain_name(stages: &[Stage]) -> String {
        stages
            .iter()
            .map(|s| s.name())
            .collect::<Vec<_>>()
            .join(",")
    }
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chains_parse_and_bad_names_are_named() {
        assert_eq!(
            Stage::parse_chain("zoomout, DND").unwrap(),
            vec![Stage::ZoomOut, Stage::Dnd]
        );
        let e = Stage::parse_chain("zoomout,rhn").unwrap_err().to_string();
        assert!(e.contains("\"rhn\"") && e.contains("zoomout"), "{e}");
        assert!(Stage::parse_chain(" , ").is_err());
        assert_eq!(
            Stage::chain_name(&[Stage::ZoomOut, Stage::Icp]),
            "zoomout,icp"
        );
    }
}
