//! What a search decided or ran into, kept for the run's record.

use super::AdaptiveSearch;
use serde::Serialize;

/// Something the search decided or ran into, for the run's record.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct SearchNote {
    pub beta_target_deg: f64,
    /// Specimens of this target measured or failed before the note.
    pub specimens: u32,
    pub message: String,
}

impl AdaptiveSearch {
    /// What the search decided or ran into, in order.
    pub fn notes(&self) -> &[SearchNote] {
        &self.notes
    }

    pub(super) fn note(&mut self, message: String) {
        self.notes.push(SearchNote {
            beta_target_deg: self.target_deg(),
            specimens: self.obs.len() as u32,
            message,
        });
    }
}
