//! The paper's own numbers (reference §4.2 and §4.3), as the report sets ours beside them.

use common::config::Scheme;

/// The paper's numbers (reference §4.3): trained all-covered mean ± population std over its 5 runs, with two
/// Sheldons mean ± population std over its 45 rows (9 configurations × 5 runs), collisions per
/// episode, mean min distance (means only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperBars {
    /// The scheme (one of the paper's four).
    pub scheme: Scheme,
    /// Fraction of episodes fully covered by the trained agents: (mean, population std) over 5 runs.
    pub trained: (f64, f64),
    /// Fraction fully covered with two Sheldons: (mean, population std) over 45 rows.
    pub sheldon: (f64, f64),
    /// Collisions per episode, mean over the runs.
    pub collisions: f64,
    /// Mean distance from a landmark to its closest agent, mean over the runs (world units).
    pub min_dist: f64,
}

/// The paper's numbers of the four schemes (reference §4.3).
pub const PAPER_BARS: [PaperBars; 4] = [
    PaperBars {
        scheme: Scheme::Vanilla,
        trained: (0.552, 0.098),
        sheldon: (0.310, 0.299),
        collisions: 0.50,
        min_dist: 0.221,
    },
    PaperBars {
        scheme: Scheme::Shuffle,
        trained: (0.430, 0.076),
        sheldon: (0.404, 0.055),
        collisions: 0.49,
        min_dist: 0.215,
    },
    PaperBars {
        scheme: Scheme::Shared,
        trained: (0.328, 0.077),
        sheldon: (0.380, 0.053),
        collisions: 0.30,
        min_dist: 0.220,
    },
    PaperBars {
        scheme: Scheme::Ensemble,
        trained: (0.608, 0.048),
        sheldon: (0.295, 0.324),
        collisions: 0.53,
        min_dist: 0.212,
    },
];

/// The paper's Sheldon tables (reference §4.2), per scheme, runs 1..5, as "row · row · row" in %.
pub const PAPER_SHELDON: [(Scheme, [&str; 5]); 4] = [
    (
        Scheme::Vanilla,
        [
            "65/42/3 · 28/75/2 · 5/2/78",
            "2/8/54 · 2/54/7 · 81/1/3",
            "4/6/76 · 71/2/16 · 2/77/5",
            "73/8/26 · 20/30/54 · 2/59/40",
            "86/1/1 · 2/64/49 · 1/50/58",
        ],
    ),
    (
        Scheme::Shuffle,
        [
            "40/40/44 · 37/45/42 · 27/40/42",
            "31/44/23 · 34/39/39 · 33/42/36",
            "45/47/40 · 42/38/40 · 45/43/45",
            "43/46/41 · 44/42/47 · 43/41/27",
            "37/40/44 · 43/42/49 · 38/42/45",
        ],
    ),
    (
        Scheme::Shared,
        [
            "42/41/44 · 42/41/44 · 42/41/42",
            "42/39/31 · 43/37/30 · 43/37/30",
            "46/33/34 · 47/35/35 · 46/33/36",
            "40/36/43 · 40/37/42 · 40/36/42",
            "25/35/39 · 26/35/37 · 26/36/39",
        ],
    ),
    (
        Scheme::Ensemble,
        [
            "24/1/76 · 57/2/27 · 2/88/1",
            "2/71/14 · 19/13/38 · 80/1/6",
            "43/40/2 · 6/2/83 · 31/73/3",
            "7/77/5 · 84/10/2 · 1/2/83",
            "2/83/2 · 6/3/68 · 80/2/4",
        ],
    ),
];

/// The paper's runs per scheme: the n of its trained bars.
pub const PAPER_RUNS: usize = 5;
/// Sheldon rows per scheme in the paper: 9 configurations × [`PAPER_RUNS`].
pub const PAPER_SHELDON_ROWS: usize = 45;

/// The paper's coverage numbers of `scheme`.
pub fn paper_bars(scheme: Scheme) -> Option<&'static PaperBars> {
    PAPER_BARS.iter().find(|p| p.scheme == scheme)
}
