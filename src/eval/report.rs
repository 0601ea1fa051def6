//! The report of a run, from the episode files alone (`OUT/episodes/*.json`), so a finished or
//! merged run can be re-reported without re-running: `report.md` in the paper's table shapes,
//! `episodes.csv` (one row per episode) and `summary.png` (score per arm per kind).
//!
//! Deterministic: the same episodes, in any order, give byte-identical files. Everything is sorted
//! (questions by id, arms in [`ARM_NAMES`] order then by name, repeats), floats are printed with a
//! fixed number of decimals, and nothing depends on the clock or on where the run was (wall time
//! goes to `timing.json`, beside the report).
//!
//! Statistics: each arm is compared with `full` on the same question and repeat (the same seed):
//! the mean paired difference, the paired t statistic and its two-sided 5% critical value.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;

use crate::eval::arms::{ARM_NAMES, BASELINE_ARM};
use crate::eval::corpus::QuestionKind;
use crate::eval::episode::{Ending, Episode, MatcherRecord};
use crate::eval::score::Score;

use crate::eval::stats;

use stats::{paired_t, resolvable_difference, sample_sd, sign_counts, t_critical};

/// The two-sided level of every test and critical value in the report.
pub const ALPHA: f64 = 0.05;

/// Linear interpolation between order statistics (`q` in 0..1); `None` when empty.
fn quantile(v: &[f64], q: f64) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (s.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    let next = s.get(i + 1).copied().unwrap_or(s[i]);
    Some(s[i] + (next - s[i]) * f)
}

/// Where an arm sorts: the known arms in [`ARM_NAMES`] order, then others by name.
fn arm_rank(name: &str) -> (usize, String) {
    let i = ARM_NAMES
        .iter()
        .position(|a| *a == name)
        .unwrap_or(ARM_NAMES.len());
    (i, name.to_string())
}

/// Sort episodes by question, arm, repeat.
pub fn sort_episodes(e: &mut [Episode]) {
    e.sort_by(|a, b| {
        (&a.question, arm_rank(&a.arm), a.repeat).cmp(&(&b.question, arm_rank(&b.arm), b.repeat))
    });
}

/// Every `OUT/episodes/*.json`, sorted.
pub fn load_episodes(out: &Path) -> anyhow::Result<Vec<Episode>> {
    let dir = out.join("episodes");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension().is_some_and(|x| x == "json")
                && !p
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        })
        .collect();
    files.sort();
    let mut out = Vec::with_capacity(files.len());
    for f in files {
        let text =
            std::fs::read_to_string(&f).with_context(|| format!("reading {}", f.display()))?;
        let e: Episode =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", f.display()))?;
        out.push(e);
    }
    sort_episodes(&mut out);
    Ok(out)
}

/// Fixed decimals, never `-0.00`.
fn f(v: f64, decimals: usize) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        return s[1..].to_string();
    }
    s
}

fn fo(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "n/a".into(), |v| f(v, decimals))
}

/// Signed, fixed decimals (`+1.50`, `-0.25`, `0.00`).
fn signed(v: f64, decimals: usize) -> String {
    let s = f(v, decimals);
    if s.starts_with('-') || s.chars().all(|c| c == '0' || c == '.') {
        s
    } else {
        format!("+{s}")
    }
}

pub fn kind_of(s: &Score) -> QuestionKind {
    match s {
        Score::InstructionFollowing(_) => QuestionKind::InstructionFollowing,
        Score::ObjectReference(_) => QuestionKind::ObjectReference,
        Score::Numerical(_) => QuestionKind::Numerical,
    }
}

fn ending_name(e: &Ending) -> &'static str {
    match e {
        Ending::Agent => "agent",
        Ending::Budget => "budget",
        Ending::Unparsed { .. } => "unparsed",
        Ending::GaveUp { reason } if reason.starts_with("runner:") => "runner_failure",
        Ending::GaveUp { .. } => "gave_up",
    }
}

/// `question, repeat` -> episode: how arms are paired.
type Pairs<'a> = BTreeMap<(&'a str, u32), &'a Episode>;

/// The episodes, grouped by arm (sorted) and kind.
struct Grouped<'a> {
    arms: Vec<String>,
    by: BTreeMap<(String, QuestionKind), Pairs<'a>>,
}

impl<'a> Grouped<'a> {
    fn new(eps: &'a [Episode]) -> Self {
        let mut arms: Vec<String> = eps
            .iter()
            .map(|e| e.arm.clone())
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        arms.sort_by_key(|a| arm_rank(a));
        let mut by: BTreeMap<(String, QuestionKind), Pairs<'a>> = BTreeMap::new();
        for e in eps {
            by.entry((e.arm.clone(), kind_of(&e.score)))
                .or_default()
                .insert((e.question.as_str(), e.repeat), e);
        }
        Grouped { arms, by }
    }

    fn get(&self, arm: &str, kind: QuestionKind) -> Option<&Pairs<'a>> {
        self.by
            .get(&(arm.to_string(), kind))
            .filter(|p| !p.is_empty())
    }

    fn kinds(&self) -> Vec<QuestionKind> {
        QuestionKind::ALL
            .into_iter()
            .filter(|k| self.arms.iter().any(|a| self.get(a, *k).is_some()))
            .collect()
    }
}

/// The headline per-episode figure, in percent of the question's worth.
fn pct(e: &Episode) -> f64 {
    100.0 * e.score.fraction()
}

/// Against `full` over the pairs both have, by `value`: the mean paired difference and, with two
/// pairs or more, the paired t test.
struct Versus {
    mean_diff: f64,
    test: Option<stats::PairedT>,
}

fn versus_full(
    g: &Grouped,
    arm: &str,
    kind: QuestionKind,
    value: fn(&Episode) -> f64,
) -> Option<Versus> {
    if arm == BASELINE_ARM {
        return None;
    }
    let (a, b) = (g.get(arm, kind)?, g.get(BASELINE_ARM, kind)?);
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for (k, e) in a {
        if let Some(base) = b.get(k) {
            xs.push(value(e));
            ys.push(value(base));
        }
    }
    let d: Vec<f64> = xs.iter().zip(&ys).map(|(x, y)| x - y).collect();
    Some(Versus {
        mean_diff: stats::mean(&d)?,
        test: paired_t(&xs, &ys),
    })
}

/// Δ, t and t crit cells: `–` for the baseline, `n/a` where a test cannot be made, `no spread`
/// when every pair moved by the same amount.
fn t_cells(v: Option<Versus>) -> (String, String, String) {
    match v {
        None => ("–".into(), "–".into(), "–".into()),
        Some(v) => {
            let (t, tc) = match v.test {
                None => ("n/a".into(), "n/a".into()),
                Some(p) => (
                    if p.degenerate {
                        "no spread".into()
                    } else {
                        f(p.t, 2)
                    },
                    fo(t_critical(p.df, ALPHA), 2),
                ),
            };
            (signed(v.mean_diff, 1), t, tc)
        }
    }
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = v.collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn calls_per_question(p: &Pairs) -> String {
    fo(mean(p.values().map(|e| e.calls.len() as f64)), 1)
}

const DESTINATIONS: [&str; 3] = ["go_to", "go_near", "stop_at"];

/// Which label matcher the episodes ran: one line, loud when they differ (two matchers are two
/// instruments: an arm compared across them measures the matchers too).
fn matcher_line(eps: &[Episode]) -> String {
    let mut by: BTreeMap<Option<&MatcherRecord>, usize> = BTreeMap::new();
    for e in eps {
        *by.entry(e.matcher.as_ref()).or_default() += 1;
    }
    let name = |m: Option<&MatcherRecord>| match m {
        Some(m) => format!("`{m}`"),
        None => "not recorded".to_string(),
    };
    match by.len() {
        0 => "Label matcher: no episodes.".to_string(),
        1 => format!(
            "Label matcher: {}.",
            name(by.keys().next().copied().flatten())
        ),
        _ => format!(
            "**The episodes ran with different label matchers** ({}): an arm compared across them measures the matchers too.",
            by.iter()
                .map(|(m, n)| format!("{n} with {}", name(*m)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The report as Markdown.
pub fn render_markdown(episodes: &[Episode]) -> String {
    let mut eps = episodes.to_vec();
    sort_episodes(&mut eps);
    let g = Grouped::new(&eps);
    let mut md = String::new();
    let questions: BTreeMap<&str, QuestionKind> = eps
        .iter()
        .map(|e| (e.question.as_str(), kind_of(&e.score)))
        .collect();
    let count = |k: QuestionKind| questions.values().filter(|v| **v == k).count();
    let repeats = eps.iter().map(|e| e.repeat + 1).max().unwrap_or(0);
    let _ = writeln!(md, "# Evaluation report\n");
    let _ = writeln!(
        md,
        "{} episodes of {} questions ({} instruction following, {} object reference, {} numerical); arms: {}; repeats: {}.\n",
        eps.len(),
        questions.len(),
        count(QuestionKind::InstructionFollowing),
        count(QuestionKind::ObjectReference),
        count(QuestionKind::Numerical),
        g.arms.join(", "),
        repeats
    );
    let _ = writeln!(md, "{}\n", matcher_line(&eps));
    let _ = writeln!(
        md,
        "Each arm is compared with `{BASELINE_ARM}` on the same question and repeat (the same seed): Δ is the mean paired difference in percentage points of the question's worth, t the paired t statistic, t crit its two-sided 5% critical value (df = pairs - 1); |t| > t crit is a difference this run resolves.\n"
    );

    // Endings.
    let _ = writeln!(md, "## How episodes ended\n");
    let _ = writeln!(
        md,
        "| arm | episodes | agent | budget | unparsed | gave up | runner failure |\n|---|---:|---:|---:|---:|---:|---:|"
    );
    for arm in &g.arms {
        let mine: Vec<&Episode> = eps.iter().filter(|e| &e.arm == arm).collect();
        let n = |name: &str| {
            mine.iter()
                .filter(|e| ending_name(&e.ending) == name)
                .count()
        };
        let _ = writeln!(
            md,
            "| {arm} | {} | {} | {} | {} | {} | {} |",
            mine.len(),
            n("agent"),
            n("budget"),
            n("unparsed"),
            n("gave_up"),
            n("runner_failure")
        );
    }
    md.push('\n');

    // Instruction following.
    let kif = QuestionKind::InstructionFollowing;
    if g.arms.iter().any(|a| g.get(a, kif).is_some()) {
        let _ = writeln!(md, "## Instruction following\n");
        let _ = writeln!(
            md,
            "| arm | n | mean score | % of points | Δ vs {BASELINE_ARM} (pp) | t | t crit | nDTW | length ratio | closest approach (m) | calls per question |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for arm in &g.arms {
            let Some(p) = g.get(arm, kif) else { continue };
            let ins: Vec<_> = p
                .values()
                .filter_map(|e| match &e.score {
                    Score::InstructionFollowing(s) => Some(s),
                    _ => None,
                })
                .collect();
            let max = mean(ins.iter().map(|s| s.max_points)).unwrap_or(0.0);
            let closest = mean(
                ins.iter()
                    .flat_map(|s| &s.constraints)
                    .filter(|c| DESTINATIONS.contains(&c.constraint.as_str()))
                    .filter_map(|c| c.closest_m),
            );
            let (d, t, tc) = t_cells(versus_full(&g, arm, kif, pct));
            let _ = writeln!(
                md,
                "| {arm} | {} | {} of {} | {} | {d} | {t} | {tc} | {} | {} | {} | {} |",
                p.len(),
                fo(mean(ins.iter().map(|s| s.points)), 2),
                f(max, 0),
                fo(mean(p.values().map(|e| pct(e))), 1),
                fo(mean(ins.iter().map(|s| s.ndtw)), 3),
                fo(mean(ins.iter().map(|s| s.length_ratio)), 2),
                fo(closest, 2),
                calls_per_question(p)
            );
        }
        md.push('\n');
        // Closest approach per destination: question, constraint index, arm -> values.
        let mut rows: BTreeMap<(String, usize, String), BTreeMap<usize, Vec<f64>>> =
            BTreeMap::new();
        for (ai, arm) in g.arms.iter().enumerate() {
            let Some(p) = g.get(arm, kif) else { continue };
            for e in p.values() {
                if let Score::InstructionFollowing(s) = &e.score {
                    for (ci, c) in s.constraints.iter().enumerate() {
                        if let (true, Some(m)) =
                            (DESTINATIONS.contains(&c.constraint.as_str()), c.closest_m)
                        {
                            rows.entry((e.question.clone(), ci, c.constraint.clone()))
                                .or_default()
                                .entry(ai)
                                .or_default()
                                .push(m);
                        }
                    }
                }
            }
        }
        if !rows.is_empty() {
            let _ = writeln!(
                md,
                "### Closest approach per destination (m, mean over repeats)\n"
            );
            let _ = writeln!(
                md,
                "| question | constraint | {} |\n|---|---|{}",
                g.arms.join(" | "),
                "---:|".repeat(g.arms.len())
            );
            for ((q, ci, c), per_arm) in &rows {
                let cells: Vec<String> = (0..g.arms.len())
                    .map(|ai| fo(per_arm.get(&ai).and_then(|v| mean(v.iter().copied())), 2))
                    .collect();
                let _ = writeln!(md, "| {q} | {} {c} | {} |", ci + 1, cells.join(" | "));
            }
            md.push('\n');
        }
    }

    // Object reference.
    let kor = QuestionKind::ObjectReference;
    if g.arms.iter().any(|a| g.get(a, kor).is_some()) {
        let _ = writeln!(md, "## Object reference\n");
        let _ = writeln!(
            md,
            "| arm | n | hits | hit rate | mean IoU | centre distance (m) | Δ vs {BASELINE_ARM} (pp) | t | t crit | calls per question |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for arm in &g.arms {
            let Some(p) = g.get(arm, kor) else { continue };
            let rs: Vec<_> = p
                .values()
                .filter_map(|e| match &e.score {
                    Score::ObjectReference(s) => Some(s),
                    _ => None,
                })
                .collect();
            let hits = rs.iter().filter(|s| s.hit).count();
            let (d, t, tc) = t_cells(versus_full(&g, arm, kor, pct));
            let _ = writeln!(
                md,
                "| {arm} | {} | {hits} | {}% | {} | {} | {d} | {t} | {tc} | {} |",
                p.len(),
                f(100.0 * hits as f64 / p.len() as f64, 1),
                fo(mean(rs.iter().map(|s| s.iou)), 3),
                fo(mean(rs.iter().filter_map(|s| s.centre_distance_m)), 2),
                calls_per_question(p)
            );
        }
        md.push('\n');
    }

    // Numerical.
    let knu = QuestionKind::Numerical;
    if g.arms.iter().any(|a| g.get(a, knu).is_some()) {
        let _ = writeln!(md, "## Numerical\n");
        let _ = writeln!(
            md,
            "| arm | n | exact | exact rate | Δ vs {BASELINE_ARM} (pp) | t | t crit | calls per question |\n|---|---:|---:|---:|---:|---:|---:|---:|"
        );
        for arm in &g.arms {
            let Some(p) = g.get(arm, knu) else { continue };
            let exact = p.values().filter(|e| e.score.fraction() >= 1.0).count();
            let (d, t, tc) = t_cells(versus_full(&g, arm, knu, pct));
            let _ = writeln!(
                md,
                "| {arm} | {} | {exact} | {}% | {d} | {t} | {tc} | {} |",
                p.len(),
                f(100.0 * exact as f64 / p.len() as f64, 1),
                calls_per_question(p)
            );
        }
        md.push('\n');
    }

    // Which questions differ from full.
    let others: Vec<&String> = g.arms.iter().filter(|a| *a != BASELINE_ARM).collect();
    if !others.is_empty() && g.arms.iter().any(|a| a == BASELINE_ARM) {
        let _ = writeln!(md, "## Questions that differ from {BASELINE_ARM}\n");
        let _ = writeln!(
            md,
            "Per question and repeat, the arm's score against `{BASELINE_ARM}`'s on the same seed.\n"
        );
        let _ = writeln!(
            md,
            "| arm | kind | pairs | better | worse | same |\n|---|---|---:|---:|---:|---:|"
        );
        for arm in &others {
            for kind in g.kinds() {
                let (Some(a), Some(b)) = (g.get(arm, kind), g.get(BASELINE_ARM, kind)) else {
                    continue;
                };
                let (xs, ys): (Vec<f64>, Vec<f64>) = a
                    .iter()
                    .filter_map(|(k, e)| b.get(k).map(|base| (pct(e), pct(base))))
                    .unzip();
                let (up, down, same) = sign_counts(&xs, &ys);
                let _ = writeln!(
                    md,
                    "| {arm} | {} | {} | {up} | {down} | {same} |",
                    kind.name(),
                    xs.len()
                );
            }
        }
        md.push('\n');
    }

    // Spread across repeats.
    if repeats > 1 {
        let _ = writeln!(md, "## Spread across repeats\n");
        let _ = writeln!(
            md,
            "Mean score of each repeat (%), their standard deviation across repeats, and the smallest difference between two arms' means the corpus resolves against this repeat-to-repeat noise: t crit(n - 1) · s · sqrt(2 / repeats) / sqrt(n), with s the within-question standard deviation across repeats pooled over the n questions.\n"
        );
        let _ = writeln!(
            md,
            "| arm | kind | questions | mean per repeat (%) | sd across repeats (pp) | smallest resolvable difference (pp) |\n|---|---|---:|---|---:|---:|"
        );
        for arm in &g.arms {
            for kind in g.kinds() {
                let Some(p) = g.get(arm, kind) else { continue };
                let mut per_repeat: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
                let mut per_question: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
                for ((q, r), e) in p {
                    per_repeat.entry(*r).or_default().push(pct(e));
                    per_question.entry(q).or_default().push(pct(e));
                }
                let means: Vec<f64> = per_repeat
                    .values()
                    .filter_map(|v| mean(v.iter().copied()))
                    .collect();
                let sd = sample_sd(&means).unwrap_or(0.0);
                let within: Vec<f64> = per_question
                    .values()
                    .filter(|v| v.len() >= 2)
                    .filter_map(|v| sample_sd(v).map(|s| s * s))
                    .collect();
                let resolvable = mean(within.iter().copied()).and_then(|var| {
                    resolvable_difference(
                        var.sqrt() * (2.0 / f64::from(repeats)).sqrt(),
                        within.len(),
                        ALPHA,
                    )
                });
                let shown: Vec<String> = means.iter().map(|m| f(*m, 1)).collect();
                let _ = writeln!(
                    md,
                    "| {arm} | {} | {} | {} | {} | {} |",
                    kind.name(),
                    per_question.len(),
                    shown.join(", "),
                    f(sd, 1),
                    fo(resolvable, 1)
                );
            }
        }
        md.push('\n');
    }

    // Settle gaps.
    let _ = writeln!(
        md,
        "## drive_to: where it aimed and where the robot settled\n"
    );
    let _ = writeln!(
        md,
        "The controller model's predicted resting place against the pose when the drive ended (drives that ended arrived or stalled).\n"
    );
    let _ = writeln!(
        md,
        "| arm | drives | median gap (m) | p90 gap (m) | max gap (m) |\n|---|---:|---:|---:|---:|"
    );
    for arm in &g.arms {
        let gaps: Vec<f64> = eps
            .iter()
            .filter(|e| &e.arm == arm)
            .flat_map(|e| e.settles.iter().map(|s| s.gap_m))
            .collect();
        let _ = writeln!(
            md,
            "| {arm} | {} | {} | {} | {} |",
            gaps.len(),
            fo(quantile(&gaps, 0.5), 3),
            fo(quantile(&gaps, 0.9), 3),
            fo(quantile(&gaps, 1.0), 3)
        );
    }
    md
}

/// A CSV field, quoted when it must be.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One row per episode.
pub fn render_csv(episodes: &[Episode]) -> String {
    let mut eps = episodes.to_vec();
    sort_episodes(&mut eps);
    let mut out = String::from(
        "question,kind,arm,repeat,seed,fraction,points,max_points,iou,hit,exact,ndtw,length_ratio,calls,platform_s,ending,reason\n",
    );
    for e in &eps {
        let (points, max, iou, hit, exact, ndtw, lr) = match &e.score {
            Score::InstructionFollowing(s) => (
                f(s.points, 3),
                f(s.max_points, 3),
                String::new(),
                String::new(),
                String::new(),
                f(s.ndtw, 4),
                f(s.length_ratio, 4),
            ),
            Score::ObjectReference(s) => (
                String::new(),
                String::new(),
                f(s.iou, 4),
                s.hit.to_string(),
                String::new(),
                String::new(),
                String::new(),
            ),
            Score::Numerical(s) => (
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                s.exact.to_string(),
                String::new(),
                String::new(),
            ),
        };
        let reason = match &e.ending {
            Ending::Unparsed { error } => error.as_str(),
            Ending::GaveUp { reason } => reason.as_str(),
            _ => "",
        };
        let row = [
            csv_field(&e.question),
            kind_of(&e.score).name().to_string(),
            csv_field(&e.arm),
            e.repeat.to_string(),
            e.seed.to_string(),
            f(e.score.fraction(), 4),
            points,
            max,
            iou,
            hit,
            exact,
            ndtw,
            lr,
            e.calls.len().to_string(),
            f(e.platform_s, 3),
            ending_name(&e.ending).to_string(),
            csv_field(reason),
        ];
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// What the summary plot shows: the mean score (fraction of the question's worth) per kind per arm.
pub fn summary_data(episodes: &[Episode]) -> super::plot::SummaryData {
    let g = Grouped::new(episodes);
    let kinds = g.kinds();
    let values = kinds
        .iter()
        .map(|k| {
            g.arms
                .iter()
                .map(|a| {
                    g.get(a, *k)
                        .and_then(|p| mean(p.values().map(|e| e.score.fraction())))
                })
                .collect()
        })
        .collect();
    super::plot::SummaryData {
        kinds: kinds.iter().map(|k| k.name().to_string()).collect(),
        arms: g.arms.clone(),
        values,
    }
}

/// Write `report.md`, `episodes.csv` and `summary.png` under `out` from its episode files.
pub fn write_report(out: &Path) -> anyhow::Result<usize> {
    let eps = load_episodes(out)?;
    let w = |name: &str, bytes: &[u8]| {
        crate::eval::episode::write_atomic(&out.join(name), bytes)
            .with_context(|| format!("writing {}", out.join(name).display()))
    };
    w("report.md", render_markdown(&eps).as_bytes())?;
    w("episodes.csv", render_csv(&eps).as_bytes())?;
    let img = super::plot::draw_summary(&summary_data(&eps));
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .context("encoding summary.png")?;
    w("summary.png", &png)?;
    Ok(eps.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::episode::{Answer, CallRecord, Settle};
    use crate::eval::score::{
        ConstraintOutcome, InstructionScore, Met, NumericalScore, ReferenceScore,
    };

    fn episode(question: &str, arm: &str, repeat: u32, score: Score, calls: usize) -> Episode {
        Episode {
            question: question.into(),
            scene: "builtin:flat".into(),
            arm: arm.into(),
            repeat,
            seed: 42,
            calls: (0..calls)
                .map(|_| CallRecord {
                    tool: "ground".into(),
                    arguments: serde_json::json!({}),
                    refused: None,
                })
                .collect(),
            answer: Answer::default(),
            trajectory: Vec::new(),
            waypoints: Vec::new(),
            settles: Vec::new(),
            platform_s: 60.0,
            matcher: None,
            ending: Ending::Agent,
            score,
        }
    }

    fn ins(points: f64, closest: f64) -> Score {
        Score::InstructionFollowing(InstructionScore {
            points,
            max_points: 6.0,
            constraints: vec![ConstraintOutcome {
                constraint: "go_near".into(),
                met: Met::InOrder,
                points,
                at_s: None,
                closest_m: Some(closest),
            }],
            ndtw: points / 6.0,
            length_ratio: 1.0,
            driven_m: 5.0,
            reference_m: 5.0,
        })
    }

    fn rf(hit: bool, iou: f64) -> Score {
        Score::ObjectReference(ReferenceScore {
            answered: true,
            iou,
            hit,
            centre_distance_m: Some(1.0 - iou),
            overlaps_object: None,
        })
    }

    fn num(exact: bool) -> Score {
        Score::Numerical(NumericalScore {
            answer: Some(2),
            truth: if exact { 2 } else { 3 },
            exact,
        })
    }

    /// Four IF questions on two arms, three OR, two numerical.
    fn hand_made() -> Vec<Episode> {
        let mut v = vec![
            // full: 6, 3, 6, 0 points (mean 3.75 = 62.5%); npm: 3, 3, 0, 0 (mean 1.5 = 25%).
            episode("a-0", "full", 0, ins(6.0, 0.5), 4),
            episode("a-1", "full", 0, ins(3.0, 1.0), 6),
            episode("a-2", "full", 0, ins(6.0, 0.3), 4),
            episode("a-3", "full", 0, ins(0.0, 2.2), 6),
            episode("a-0", "no_platform_model", 0, ins(3.0, 1.5), 5),
            episode("a-1", "no_platform_model", 0, ins(3.0, 1.0), 5),
            episode("a-2", "no_platform_model", 0, ins(0.0, 2.0), 5),
            episode("a-3", "no_platform_model", 0, ins(0.0, 3.0), 5),
            episode("b-0", "full", 0, rf(true, 0.5), 3),
            episode("b-1", "full", 0, rf(true, 0.3), 3),
            episode("b-2", "full", 0, rf(false, 0.0), 3),
            episode("b-0", "no_platform_model", 0, rf(true, 0.4), 3),
            episode("b-1", "no_platform_model", 0, rf(false, 0.05), 3),
            episode("b-2", "no_platform_model", 0, rf(false, 0.0), 3),
            episode("c-0", "full", 0, num(true), 2),
            episode("c-1", "full", 0, num(false), 2),
            episode("c-0", "no_platform_model", 0, num(true), 2),
            episode("c-1", "no_platform_model", 0, num(true), 2),
        ];
        v[0].settles = vec![
            Settle {
                predicted: [0.0, 0.0],
                settled: [0.1, 0.0],
                gap_m: 0.1,
            },
            Settle {
                predicted: [0.0, 0.0],
                settled: [0.3, 0.0],
                gap_m: 0.3,
            },
        ];
        v[1].settles = vec![Settle {
            predicted: [0.0, 0.0],
            settled: [0.2, 0.0],
            gap_m: 0.2,
        }];
        v[5].ending = Ending::GaveUp {
            reason: "runner: the server exited with status 1".into(),
        };
        v
    }

    fn row<'a>(md: &'a str, section: &str, arm: &str) -> Vec<&'a str> {
        let start = md.find(section).unwrap();
        let line = md[start..]
            .lines()
            .find(|l| l.starts_with(&format!("| {arm} |")))
            .unwrap();
        line.trim_matches('|').split('|').map(str::trim).collect()
    }

    #[test]
    fn the_t_table_and_the_paired_t_are_right() {
        // Student's t, two-sided 5% (printed tables).
        for (df, want) in [
            (1, 12.706),
            (2, 4.303),
            (3, 3.182),
            (10, 2.228),
            (30, 2.042),
            (44, 2.015),
        ] {
            let t = t_critical(df, 0.05).unwrap();
            assert!((t - want).abs() < 1e-3, "df {df}: {t}");
        }
        // d = 1, 2, 3: mean 2, sd 1, t = 2 / (1 / sqrt 3) = 3.4641.
        let p = paired_t(&[2.0, 4.0, 6.0], &[1.0, 2.0, 3.0]).unwrap();
        assert_eq!((p.n, p.df), (3, 2));
        assert!((p.mean_diff - 2.0).abs() < 1e-12);
        assert!((p.sd_diff - 1.0).abs() < 1e-12);
        assert!((p.t - 3.0f64.sqrt() * 2.0).abs() < 1e-9);
        // Two-sided p of t = 3.4641 on 2 df: 1 - t / sqrt(t^2 + 2) = 1 - 3.4641 / 3.7417 = 0.0742.
        assert!((p.p - 0.0742).abs() < 1e-4, "{}", p.p);
        let flat = paired_t(&[1.0, 2.0], &[0.0, 1.0]).unwrap();
        assert!(flat.degenerate && flat.t.is_infinite() && flat.p == 0.0);
        assert_eq!(paired_t(&[1.0], &[0.0]), None);
        assert_eq!(t_critical(0, 0.05), None);
        assert_eq!(
            sign_counts(&[1.0, -0.5, 0.0, 2.0], &[0.0, 0.0, 0.0, 1.0]),
            (2, 1, 1)
        );
        assert_eq!(quantile(&[4.0, 1.0, 3.0, 2.0], 0.5), Some(2.5));
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        assert!((quantile(&ten, 0.9).unwrap() - 9.1).abs() < 1e-12);
        assert_eq!(quantile(&[], 0.5), None);
        // sd 2, 5 pairs: t crit(4) = 2.776; 2.776 * 2 / sqrt 5 = 2.483.
        assert!((resolvable_difference(2.0, 5, 0.05).unwrap() - 2.483).abs() < 1e-3);
    }

    #[test]
    fn the_reports_numbers_on_hand_made_episodes() {
        let md = render_markdown(&hand_made());
        assert!(
            md.contains("18 episodes of 9 questions (4 instruction following, 3 object reference, 2 numerical); arms: full, no_platform_model; repeats: 1."),
            "{md}"
        );
        let full = row(&md, "## Instruction following", "full");
        // arm, n, mean score, %, Δ, t, t crit, nDTW, length ratio, closest, calls.
        assert_eq!(full[1], "4");
        assert_eq!(full[2], "3.75 of 6");
        assert_eq!(full[3], "62.5");
        assert_eq!(full[4], "–");
        // nDTW = points / 6: 1, 0.5, 1, 0 -> 0.625. Closest: (0.5 + 1 + 0.3 + 2.2) / 4 = 1.0.
        assert_eq!(full[7], "0.625");
        assert_eq!(full[9], "1.00");
        assert_eq!(full[10], "5.0");
        let npm = row(&md, "## Instruction following", "no_platform_model");
        assert_eq!(npm[2], "1.50 of 6");
        assert_eq!(npm[3], "25.0");
        // Differences in pp: -50, 0, -100, 0: mean -37.5, sd 47.87, t = -37.5 / (47.87 / 2) = -1.567.
        assert_eq!(npm[4], "-37.5");
        assert_eq!(npm[5], "-1.57");
        assert_eq!(npm[6], "3.18");
        // Closest (1.5 + 1 + 2 + 3) / 4 = 1.875.
        assert_eq!(npm[9], "1.88");
        let or_full = row(&md, "## Object reference", "full");
        // 2 of 3 hits; IoU (0.5 + 0.3 + 0) / 3 = 0.2667; centre (0.5 + 0.7 + 1.0) / 3 = 0.733.
        assert_eq!(&or_full[1..6], &["3", "2", "66.7%", "0.267", "0.73"]);
        let or_npm = row(&md, "## Object reference", "no_platform_model");
        // Hits 1, 0, 0 against 1, 1, 0: d = 0, -100, 0: mean -33.3, sd 57.7, t = -1.
        assert_eq!(
            &or_npm[2..9],
            &["1", "33.3%", "0.150", "0.85", "-33.3", "-1.00", "4.30"]
        );
        let nu = row(&md, "## Numerical", "no_platform_model");
        // 2 of 2 exact against 1 of 2: d = 0, +100: mean +50, sd 70.7, t = 1.
        assert_eq!(&nu[1..7], &["2", "2", "100.0%", "+50.0", "1.00", "12.71"]);
        let differ = md.find("## Questions that differ").unwrap();
        let part = &md[differ..];
        assert!(part.contains("| no_platform_model | instruction_following | 4 | 0 | 2 | 2 |"));
        assert!(part.contains("| no_platform_model | object_reference | 3 | 0 | 1 | 2 |"));
        assert!(part.contains("| no_platform_model | numerical | 2 | 1 | 0 | 1 |"));
        // Settles of full: 0.1, 0.3, 0.2 -> median 0.2, p90 0.28, max 0.3.
        let s = row(&md, "## drive_to", "full");
        assert_eq!(&s[1..5], &["3", "0.200", "0.280", "0.300"]);
        let s = row(&md, "## drive_to", "no_platform_model");
        assert_eq!(&s[1..5], &["0", "n/a", "n/a", "n/a"]);
        let e = row(&md, "## How episodes ended", "no_platform_model");
        assert_eq!(&e[1..7], &["9", "8", "0", "0", "0", "1"]);
        assert!(!md.contains("## Spread across repeats"), "one repeat");
    }

    #[test]
    fn repeats_give_the_spread_and_the_resolvable_difference() {
        // Two questions, two repeats: q0 scores 100 then 50, q1 0 then 50 (%).
        let v = vec![
            episode("a-0", "full", 0, ins(6.0, 0.1), 1),
            episode("a-0", "full", 1, ins(3.0, 0.1), 1),
            episode("a-1", "full", 0, ins(0.0, 0.1), 1),
            episode("a-1", "full", 1, ins(3.0, 0.1), 1),
        ];
        let md = render_markdown(&v);
        let r = row(&md, "## Spread across repeats", "full");
        // Repeat means 50 and 50: sd 0. Within-question sd: 35.36 each (variance 1250); s = 35.36,
        // s sqrt(2/2) = 35.36; t crit(1) 12.706 * 35.36 / sqrt 2 = 317.7.
        assert_eq!(&r[2..6], &["2", "50.0, 50.0", "0.0", "317.7"]);
    }

    #[test]
    fn the_report_is_the_same_bytes_whatever_the_order() {
        let a = hand_made();
        let mut b = a.clone();
        b.reverse();
        b.swap(0, 7);
        assert_eq!(render_markdown(&a), render_markdown(&b));
        assert_eq!(render_csv(&a), render_csv(&b));
        let (pa, pb) = (
            super::super::plot::draw_summary(&summary_data(&a)),
            super::super::plot::draw_summary(&summary_data(&b)),
        );
        assert_eq!(pa.as_raw(), pb.as_raw());
    }

    #[test]
    fn the_report_names_the_label_matcher_and_says_when_they_differ() {
        let mut eps = hand_made();
        assert!(render_markdown(&eps).contains("Label matcher: not recorded."));
        let lexical = MatcherRecord {
            name: "lexical".into(),
            model: None,
        };
        for e in &mut eps {
            e.matcher = Some(lexical.clone());
        }
        assert!(render_markdown(&eps).contains("Label matcher: `lexical`."));
        eps[0].matcher = Some(MatcherRecord {
            name: "minilm".into(),
            model: Some(crate::contract::ModelFile {
                file: "m.onnx".into(),
                sha256: "0123456789abcdef".into(),
            }),
        });
        let md = render_markdown(&eps);
        let n = eps.len() - 1;
        assert!(
            md.contains(&format!(
                "**The episodes ran with different label matchers** ({n} with `lexical`, 1 with `minilm (m.onnx, sha256 0123456789ab)`)"
            )),
            "{md}"
        );
    }

    #[test]
    fn the_csv_has_one_sorted_row_per_episode() {
        let csv = render_csv(&hand_made());
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 19);
        assert_eq!(
            lines[1],
            "a-0,instruction_following,full,0,42,1.0000,6.000,6.000,,,,1.0000,1.0000,4,60.000,agent,"
        );
        assert_eq!(
            lines[2],
            "a-0,instruction_following,no_platform_model,0,42,0.5000,3.000,6.000,,,,0.5000,1.0000,5,60.000,agent,"
        );
        assert!(lines[4].ends_with("runner_failure,runner: the server exited with status 1"));
        assert_eq!(
            lines[9],
            "b-0,object_reference,full,0,42,1.0000,,,0.5000,true,,,,3,60.000,agent,"
        );
        assert_eq!(csv_field("a,\"b\""), "\"a,\"\"b\"\"\"");
    }

    #[test]
    fn numbers_print_without_negative_zero() {
        assert_eq!(f(-0.0001, 2), "0.00");
        assert_eq!(f(-0.5, 1), "-0.5");
        assert_eq!(signed(0.0, 1), "0.0");
        assert_eq!(signed(2.25, 2), "+2.25");
        assert_eq!(f(f64::NAN, 2), "n/a");
    }
}
