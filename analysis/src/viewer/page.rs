//! The viewer page: one HTML file with its style, script and data inline, so that it opens from disk
//! with no network. The template is `page.html`, `page.css` and `page.js` beside this file; the data is
//! one JSON object in `<script id="data" type="application/json">` ([`PageData`], read by `page.js`).
//!
//! `page.js` also answers `view.html#selftest`: it steps the player with its own keyboard handler,
//! and writes what it drew (positions read back from the canvas transform, non-blank pixel counts,
//! JavaScript errors) as JSON into `<pre id="selftest">` (the browser test reads it with `--dump-dom`).

use serde::Serialize;

use super::{
    EpisodeEdit, HeadReadout, InterventionInfo, SeatInfo, Trajectory, VIEW_FEATURES, ViewReadout,
    ViewedEpisodes, final_landmark,
};
use crate::intervention_subspace::nearest_landmarks;
use crate::probes::Probes;
use mpe::{AGENT_SIZE, OCCUPIED_RADIUS};

const TEMPLATE: &str = include_str!("page.html");
const STYLE: &str = include_str!("page.css");
const SCRIPT: &str = include_str!("page.js");

/// The radius MPE draws a landmark with (its entity size; landmarks never collide).
const LANDMARK_SIZE: f64 = 0.05;

/// What the page says about where its data came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewMeta {
    /// The run directory or checkpoint as given.
    pub run: String,
    /// The checkpoint file's name.
    pub checkpoint: String,
    /// The run's training scheme (vanilla, shuffle, shared, ensemble).
    pub scheme: String,
    /// Training episodes of the checkpoint.
    pub trained_episodes: u64,
    /// Seed of the viewed episodes' resets.
    pub seed: u64,
    /// The `--partners` list, slot by slot.
    pub partners: String,
    /// Where the readout's training probes came from, e.g. "RUN/probes.npz" or "recorded now".
    pub readout_source: String,
    /// Episodes of the readout's training probe set.
    pub readout_episodes: usize,
    /// Seconds the readout fits took.
    pub readout_seconds: f64,
    /// `intentions` version that wrote the page.
    pub version: String,
}

/// The sizes the page draws with (world units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
struct Geometry {
    agent_size: f64,
    cover_radius: f64,
    landmark_size: f64,
    agents: usize,
    landmarks: usize,
    steps: usize,
}

/// A reader's `[j][t]` grid of some value, or null for a slot that is no reader.
type PerReader<T> = Vec<Option<Vec<Vec<T>>>>;

/// One play of an episode (the original, or its intervened copy) as the page reads it.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct PagePlay<'a> {
    positions: &'a [Vec<[f64; 2]>],
    covered: u32,
    collisions: f64,
    /// Per target: the one landmark it covers at the end, or null.
    final_landmark: Vec<Option<usize>>,
    /// Per agent: the landmark nearest to it at the end (the intervention's L).
    nearest: Vec<usize>,
    /// `probs[f][i][j][t]`: P over the landmarks, rounded to 4 decimals; null for a non-reader i and
    /// for a cell that was not fitted.
    probs: Vec<PerReader<Option<Vec<f64>>>>,
}

/// One episode as the page reads it: the original's fields, and with `--intervene` its intervened
/// copy and what the edit did.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct PageEpisode<'a> {
    landmarks: &'a [[f64; 2]],
    #[serde(flatten)]
    original: PagePlay<'a>,
    #[serde(skip_serializing_if = "Option::is_none")]
    intervened: Option<PagePlay<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    edit: Option<&'a EpisodeEdit>,
}

/// The page's data object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PageData<'a> {
    meta: &'a ViewMeta,
    geometry: Geometry,
    seats: &'a [SeatInfo],
    features: Vec<&'static str>,
    /// `accuracy[f][i][j][t]`: test accuracy; null for a non-reader i and where not fitted.
    accuracy: Vec<PerReader<Option<f64>>>,
    /// The edit of the intervened copies, or null without `--intervene`.
    intervention: Option<&'a InterventionInfo>,
    episodes: Vec<PageEpisode<'a>>,
}

/// The intention heads' panel: their predictions on each viewed set (the original episodes, then the
/// intervened copies) and their accuracy on the readout's training probes, `((i · n + j) · T + t)`.
#[derive(Debug, Clone, Copy)]
pub struct HeadPanel<'a> {
    /// One per viewed set, as the readouts.
    pub readouts: &'a [HeadReadout],
    /// [`HeadReadout::accuracy`] on the training probes.
    pub accuracy: &'a [f64],
}

/// The page's name of the heads' predictions in its feature list.
pub const HEAD_FEATURE: &str = "head";

/// `value(f, i, j, t)` for `features` features and every reader, `[j][t]` inside, null for the
/// non-readers.
fn per_reader<T>(
    readers: &[bool],
    steps: usize,
    features: usize,
    value: impl Fn(usize, usize, usize, usize) -> T,
) -> Vec<PerReader<T>> {
    let n = readers.len();
    (0..features)
        .map(|f| {
            (0..n)
                .map(|i| {
                    readers[i].then(|| {
                        (0..n)
                            .map(|j| (0..steps).map(|t| value(f, i, j, t)).collect())
                            .collect()
                    })
                })
                .collect()
        })
        .collect()
}

fn round4(p: f64) -> f64 {
    (p * 1e4).round() / 1e4
}

impl<'a> PagePlay<'a> {
    fn new(
        tr: &'a Trajectory,
        features: &Probes,
        e: usize,
        readers: &[bool],
        (readout, head): (&ViewReadout, Option<&HeadReadout>),
    ) -> Self {
        let dims = features.dims;
        let count = VIEW_FEATURES.len() + usize::from(head.is_some());
        let last = tr.positions.last().expect("at least the reset state");
        PagePlay {
            positions: &tr.positions,
            covered: tr.covered,
            collisions: tr.collisions,
            final_landmark: (0..dims.agents)
                .map(|j| final_landmark(features, e, j))
                .collect(),
            nearest: nearest_landmarks(last, &tr.landmarks),
            probs: per_reader(readers, dims.steps, count, |f, i, j, t| {
                let p = match head {
                    Some(head) if f == VIEW_FEATURES.len() => head.probabilities(e, i, j, t),
                    _ => readout.probabilities(e, f, i, j, t),
                };
                (!p[0].is_nan()).then(|| p.iter().map(|&p| round4(p)).collect())
            }),
        }
    }
}

impl<'a> PageData<'a> {
    /// The page's data from the run's description, the viewed episodes and the readout on them:
    /// `readouts[0]` on the original episodes and, with an intervention, `readouts[1]` on its copies;
    /// the intention heads' panel, as one more feature, when the run has heads.
    pub fn new(
        meta: &'a ViewMeta,
        viewed: &'a ViewedEpisodes,
        readouts: &[ViewReadout],
        heads: Option<HeadPanel<'_>>,
    ) -> Self {
        let dims = viewed.features.dims;
        let (n, steps, m) = (dims.agents, dims.steps, dims.landmarks);
        let readers: Vec<bool> = viewed.seats.iter().map(|s| s.reader).collect();
        let readout = &readouts[0];
        let count = VIEW_FEATURES.len() + usize::from(heads.is_some());
        let accuracy = per_reader(&readers, steps, count, |f, i, j, t| {
            let a = match heads {
                Some(h) if f == VIEW_FEATURES.len() => h.accuracy[(i * n + j) * steps + t],
                _ => readout.test_accuracy(f, i, j, t),
            };
            Some(a).filter(|a| !a.is_nan())
        });
        let head_of = |set: usize| heads.map(|h| &h.readouts[set]);
        let intervened = viewed.intervened.as_ref().map(|iv| {
            let r = readouts
                .get(1)
                .expect("a readout of the intervened episodes");
            (iv, r)
        });
        let episodes = viewed
            .trajectories
            .iter()
            .enumerate()
            .map(|(e, tr)| PageEpisode {
                landmarks: &tr.landmarks,
                original: PagePlay::new(tr, &viewed.features, e, &readers, (readout, head_of(0))),
                intervened: intervened.map(|(iv, r)| {
                    let set = &iv.features;
                    PagePlay::new(&iv.trajectories[e], set, e, &readers, (r, head_of(1)))
                }),
                edit: intervened.map(|(iv, _)| &iv.edits[e]),
            })
            .collect();
        Self {
            meta,
            geometry: Geometry {
                agent_size: AGENT_SIZE,
                cover_radius: OCCUPIED_RADIUS,
                landmark_size: LANDMARK_SIZE,
                agents: n,
                landmarks: m,
                steps,
            },
            seats: &viewed.seats,
            features: VIEW_FEATURES
                .iter()
                .map(|f| f.name())
                .chain(heads.map(|_| HEAD_FEATURE))
                .collect(),
            accuracy,
            intervention: viewed.intervened.as_ref().map(|iv| &iv.info),
            episodes,
        }
    }
}

/// The whole page. `<` inside the JSON becomes `\u003c`, so no string in it can end the script element.
pub fn render(data: &PageData<'_>) -> String {
    let json = serde_json::to_string(data)
        .expect("page data always serialises")
        .replace('<', "\\u003c");
    let mut page = String::with_capacity(TEMPLATE.len() + STYLE.len() + SCRIPT.len() + json.len());
    let (head, rest) = TEMPLATE
        .split_once("/*@STYLE@*/")
        .expect("the template has a style slot");
    let (middle, rest) = rest
        .split_once("@DATA@")
        .expect("the template has a data slot");
    let (before_script, tail) = rest
        .split_once("/*@SCRIPT@*/")
        .expect("the template has a script slot");
    page.push_str(head);
    page.push_str(STYLE);
    page.push_str(middle);
    page.push_str(&json);
    page.push_str(before_script);
    page.push_str(SCRIPT);
    page.push_str(tail);
    page
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_has_each_slot_once_and_the_script_no_closing_tag() {
        for slot in ["/*@STYLE@*/", "@DATA@", "/*@SCRIPT@*/"] {
            assert_eq!(TEMPLATE.matches(slot).count(), 1, "{slot}");
        }
        assert!(!SCRIPT.contains("</script"), "the script would end early");
        assert!(!STYLE.contains("</style"));
        for url in ["http://", "https://", "src=\"//"] {
            assert!(
                !TEMPLATE.contains(url) && !SCRIPT.contains(url) && !STYLE.contains(url),
                "the page loads nothing from the network ({url})"
            );
        }
    }
}
