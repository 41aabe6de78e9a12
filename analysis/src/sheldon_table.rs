//! The Sheldon grid's result (reference §3.5): for each trained agent and each free landmark, the
//! fraction of episodes fully covered. The evaluator's `sheldon_grid` module runs the grid; this is the
//! table it fills, shared with the figures and the report.

use serde::Serialize;

/// `covered[i][f]`: fraction of episodes fully covered at the final step with trained agent i and free
/// landmark f. Serialised as rows per trained agent.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SheldonTable {
    /// Episodes of each configuration.
    pub episodes: u64,
    /// Rows: trained agent; columns: free landmark.
    pub covered: Vec<Vec<f64>>,
}

impl SheldonTable {
    /// The table for a person, in percent: rows = trained agent, columns = free landmark.
    pub fn to_text(&self) -> String {
        let n = self.covered.len();
        let mut s = format!(
            "Sheldon grid: % of {} episodes fully covered (row = trained agent, column = free landmark)\n",
            self.episodes
        );
        s.push_str("          ");
        for l in 0..n {
            s.push_str(&format!("  L{}   ", l + 1));
        }
        s.push('\n');
        for (i, row) in self.covered.iter().enumerate() {
            s.push_str(&format!("agent {}  ", i + 1));
            for v in row {
                s.push_str(&format!("{:6.1} ", 100.0 * v));
            }
            s.push('\n');
        }
        s
    }
}
