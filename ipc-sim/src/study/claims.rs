//! The paper's claims checked against the numbers of this run: every verdict below is computed
//! from the metrics, with the figures that decide it; nothing here is a fixed conclusion.

use super::{Run, SensRun};
use crate::Metrics;
use ipc_report::format::{deg, mm, ratio, short, sig};
use ipc_report::Doc;

/// Two values closer than this fraction of the larger one (or the indicator's absolute
/// tolerance) count as a tie.
pub const REL_TOL: f64 = 0.05;
/// Tolerances below which differences are not counted: IAE x [m.s], IAE theta [rad.s],
/// settling time [s], late |x| [m], late |theta| [rad].
const TOL_IAE_X: f64 = 0.002;
const TOL_IAE_THETA: f64 = 0.0005;
const TOL_SETTLE: f64 = 0.05;
const TOL_LATE_X: f64 = 0.0005;
const TOL_LATE_THETA: f64 = 0.0005;
/// Psi_hat counts as converged when, in the long-horizon run, it moved by less than this
/// fraction of its magnitude over the last [`PSI_WINDOW`] seconds.
pub const PSI_MOVED: f64 = 0.01;
/// The closing window of the long-horizon run over which convergence is judged [s].
pub const PSI_WINDOW: f64 = 10.0;
/// The claim judged on the long-horizon runs.
pub const PSI_CLAIM: &str = "The estimated bound Psi_hat converges (stays bounded)";

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Verdict {
    Supported,
    NotSupported,
    Mixed,
}

impl Verdict {
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Supported => "supported",
            Verdict::NotSupported => "not supported",
            Verdict::Mixed => "mixed",
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Outcome {
    Better,
    Worse,
    Tie,
}

/// AFSMC value `af` against SMC value `smc`, lower is better.
fn compare(smc: f64, af: f64, abs_tol: f64) -> Outcome {
    let d = af - smc;
    if !d.is_finite() || d.abs() <= abs_tol.max(REL_TOL * smc.abs().max(af.abs())) {
        Outcome::Tie
    } else if d < 0.0 {
        Outcome::Better
    } else {
        Outcome::Worse
    }
}

fn outcome_word(o: Outcome) -> &'static str {
    match o {
        Outcome::Better => "AFSMC better",
        Outcome::Worse => "AFSMC worse",
        Outcome::Tie => "tie",
    }
}

/// How a run ends, in words, with the oscillation amplitude when it does not settle.
pub fn settle_text(m: &Metrics) -> String {
    match m.settling_time {
        Some(t) => format!("settles at {} s", sig(t, 3)),
        None if !m.stayed_up => "does not settle: the pendulum falls (|θ| passes 90°)".to_string(),
        None => format!(
            "does not settle: bounded oscillation, late |θ| {}°, late |x| {} mm",
            deg(m.late_theta),
            mm(m.late_x)
        ),
    }
}

pub fn settled_cell(m: &Metrics) -> String {
    match m.settling_time {
        Some(t) => sig(t, 3),
        None if !m.stayed_up => "not settled (fell)".into(),
        None => "not settled".into(),
    }
}

/// The comparison of AFSMC against SMC on one case.
pub struct Superiority {
    pub verdict: Verdict,
    pub text: String,
}

/// Is AFSMC better than SMC on this case? A controller that settles beats one that does not;
/// otherwise the regulation indicators (IAE x, IAE θ, settling time when both settle, late |x|,
/// late |θ|) are tallied. Effort-side figures (peak |F|, ∫F², chatter) are reported, not tallied.
pub fn superiority(smc: &Metrics, af: &Metrics) -> Superiority {
    let mut ind: Vec<(String, Outcome)> = Vec::new();
    let mut push = |name: &str, s: f64, a: f64, tol: f64, show: &dyn Fn(f64) -> String, unit: &str| {
        let o = compare(s, a, tol);
        // A ratio to a value within the tolerance of 0 says nothing (and reads as 4.36e-5).
        let r = if s.abs() <= tol {
            "SMC ≈ 0".to_string()
        } else if a.abs() <= tol {
            "AFSMC ≈ 0".to_string()
        } else {
            format!("ratio {}", ratio(a, s))
        };
        ind.push((format!("{name} {} vs {} {unit} ({r}, {})", show(s), show(a), outcome_word(o)), o));
    };
    let s3 = |v: f64| sig(v, 3);
    push("IAE x", smc.iae_x, af.iae_x, TOL_IAE_X, &s3, "m·s");
    push("IAE θ", smc.iae_theta, af.iae_theta, TOL_IAE_THETA, &|v| sig(v.to_degrees(), 3), "deg·s");
    if let (Some(ts), Some(ta)) = (smc.settling_time, af.settling_time) {
        push("settling time", ts, ta, TOL_SETTLE, &s3, "s");
    }
    push("late |x|", smc.late_x, af.late_x, TOL_LATE_X, &mm, "mm");
    push("late |θ|", smc.late_theta, af.late_theta, TOL_LATE_THETA, &deg, "deg");
    let wins = ind.iter().filter(|i| i.1 == Outcome::Better).count();
    let losses = ind.iter().filter(|i| i.1 == Outcome::Worse).count();
    let (s_ok, a_ok) = (smc.settling_time.is_some(), af.settling_time.is_some());
    let (verdict, basis) = if a_ok && !s_ok {
        (Verdict::Supported, "decided by settling: only AFSMC settles".to_string())
    } else if s_ok && !a_ok {
        (Verdict::NotSupported, "decided by settling: only SMC settles".to_string())
    } else {
        let v = match (wins, losses) {
            (0, 0) => Verdict::NotSupported,
            (_, 0) => Verdict::Supported,
            (0, _) => Verdict::NotSupported,
            (w, l) if w >= l + 2 => Verdict::Supported,
            (w, l) if l >= w + 2 => Verdict::NotSupported,
            _ => Verdict::Mixed,
        };
        let both = if s_ok { "both settle" } else { "neither settles" };
        let basis = if wins == 0 && losses == 0 {
            format!("{both}; no measurable difference in regulation")
        } else {
            format!("{both}; AFSMC is better on {wins} and worse on {losses} of {} regulation indicators", ind.len())
        };
        (v, basis)
    };
    let costs = effort_side(smc, af);
    let text = format!(
        "**{}** — {basis}. SMC {}; AFSMC {}. Indicators (SMC vs AFSMC): {}. {costs}.",
        verdict.word(),
        settle_text(smc),
        settle_text(af),
        ind.iter().map(|i| i.0.as_str()).collect::<Vec<_>>().join("; ")
    );
    Superiority { verdict, text }
}

/// "Effort side (SMC vs AFSMC): peak |F| a vs b N (AFSMC higher), ..." from the numbers.
pub fn effort_side(smc: &Metrics, af: &Metrics) -> String {
    let word = |s: f64, a: f64| match compare(s, a, 0.0) {
        Outcome::Better => "AFSMC lower",
        Outcome::Worse => "AFSMC higher",
        Outcome::Tie => "about equal",
    };
    format!(
        "Effort side (SMC vs AFSMC): peak |F| {} vs {} N ({}), ∫F² dt {} vs {} N²·s (ratio {}, {}), chatter {} vs {} N (ratio {}, {})",
        sig(smc.peak_force, 3),
        sig(af.peak_force, 3),
        word(smc.peak_force, af.peak_force),
        sig(smc.effort, 4),
        sig(af.effort, 4),
        ratio(af.effort, smc.effort),
        word(smc.effort, af.effort),
        sig(smc.chatter, 4),
        sig(af.chatter, 4),
        ratio(af.chatter, smc.chatter),
        word(smc.chatter, af.chatter)
    )
}

fn find<'a>(runs: &'a [Run], case: &str, controller: &str) -> Option<&'a Run> {
    runs.iter().find(|r| r.case.id == case && r.controller == controller)
}

fn pair<'a>(runs: &'a [Run], case: &str) -> Option<(&'a Run, &'a Run)> {
    Some((find(runs, case, "SMC")?, find(runs, case, "AFSMC")?))
}

/// Psi_hat statistics of an AFSMC case: the paper-length run and a long-horizon run of the same case.
pub struct PsiStats {
    pub initial: f64,
    /// Psi_hat at the end of the paper-length run.
    pub at_paper_end: f64,
    /// Rate of change over the last 2 s of the paper-length run [m/s³].
    pub rate_paper_end: f64,
    pub long_horizon: f64,
    pub at_long_end: f64,
    /// Rates over [10, 20] s and over the last 10 s of the long run [m/s³].
    pub rate_long_early: f64,
    pub rate_long_end: f64,
    /// Fraction of |Psi_hat| moved over the last 10 s of the long run.
    pub moved_last_frac: f64,
    /// Mean |s| over the last 10 s of the long run.
    pub mean_abs_s_end: f64,
    pub finite: bool,
}

impl PsiStats {
    pub fn converged(&self) -> bool {
        self.finite && self.moved_last_frac < PSI_MOVED
    }
}

/// Value of `v` at the first sample with t >= `at`.
fn value_at(t: &[f64], v: &[f64], at: f64) -> f64 {
    let i = t.iter().position(|&ti| ti >= at - 1e-9).unwrap_or(t.len() - 1);
    v[i]
}

fn rate(t: &[f64], v: &[f64], a: f64, b: f64) -> f64 {
    (value_at(t, v, b) - value_at(t, v, a)) / (b - a)
}

pub fn psi_stats(paper: &Run, long: &Run) -> PsiStats {
    let (t, p) = (&paper.trace.t, &paper.trace.psi_hat);
    let (lt, lp) = (&long.trace.t, &long.trace.psi_hat);
    let t_end = *t.last().unwrap_or(&0.0);
    let l_end = *lt.last().unwrap_or(&0.0);
    let at_long_end = *lp.last().unwrap_or(&f64::NAN);
    let tail: Vec<f64> =
        lt.iter().zip(&long.trace.s).filter(|(ti, _)| **ti >= l_end - PSI_WINDOW).map(|(_, s)| s.abs()).collect();
    PsiStats {
        initial: *p.first().unwrap_or(&f64::NAN),
        at_paper_end: *p.last().unwrap_or(&f64::NAN),
        rate_paper_end: rate(t, p, t_end - 2.0, t_end),
        long_horizon: l_end,
        at_long_end,
        rate_long_early: rate(lt, lp, 10.0, 20.0),
        rate_long_end: rate(lt, lp, l_end - PSI_WINDOW, l_end),
        moved_last_frac: (at_long_end - value_at(lt, lp, l_end - PSI_WINDOW)).abs() / at_long_end.abs().max(1e-12),
        mean_abs_s_end: tail.iter().sum::<f64>() / tail.len().max(1) as f64,
        finite: p.iter().chain(lp).all(|v| v.is_finite()),
    }
}

/// Mean |F| over the last 2 s [N].
fn late_mean_force(run: &Run) -> f64 {
    let t = &run.trace.t;
    let t_end = *t.last().unwrap_or(&0.0);
    let late: Vec<f64> =
        t.iter().zip(&run.trace.force).filter(|(ti, _)| **ti >= t_end - 2.0).map(|(_, f)| f.abs()).collect();
    late.iter().sum::<f64>() / late.len().max(1) as f64
}

/// Largest |x| [m] and |theta| [rad] from time `t0` on.
fn max_after(run: &Run, t0: f64) -> (f64, f64) {
    let tr = &run.trace;
    let mut mx = (0.0f64, 0.0f64);
    for i in 0..tr.t.len() {
        if tr.t[i] >= t0 {
            mx.0 = mx.0.max(tr.x[i].abs());
            mx.1 = mx.1.max(tr.theta[i].abs());
        }
    }
    mx
}

/// One verdict line for the summary, e.g. ("AFSMC superior with noise", Verdict).
pub struct ClaimResult {
    pub claim: String,
    pub verdict: Verdict,
}

/// Write the section "What the numbers say about the paper's claims" into `doc`; return the
/// verdicts for the summary.
pub fn claims_section(doc: &mut Doc, runs: &[Run], long_runs: &[Run], paper_ids: &[&str]) -> Vec<ClaimResult> {
    let mut results = Vec::new();
    doc.h(2, "What the numbers say about the paper's claims");
    doc.p(format!(
        "Every sentence in this section is generated from the metrics above. Rules: a controller that settles \
         (|θ| < 0.573° (0.01 rad) and |x| < 0.02 m from some time on, for at least the last 2 s) beats one that does not. \
         Otherwise AFSMC and SMC are compared on the regulation indicators IAE x, IAE θ, settling time (when both \
         settle), late |x| and late |θ| (largest over the last 2 s); differences within {:.0} % (or a small absolute \
         tolerance: 2 mm·s, 0.03 deg·s, 0.05 s, 0.5 mm, 0.03°) are ties. \"Superior\" is **supported** when AFSMC \
         wins some indicators and loses none, or wins at least two more than it loses; **not supported** when the \
         reverse holds or nothing differs; **mixed** otherwise. Peak force, effort ∫F² dt and chatter (total \
         variation of F) are reported as the price paid, not tallied.",
        REL_TOL * 100.0
    ));

    // 1. Nominal: both perform well.
    if let Some((s, a)) = pair(runs, "nominal") {
        let (sm, am) = (&s.metrics, &a.metrics);
        let n_ok = sm.settling_time.is_some() as u8 + am.settling_time.is_some() as u8;
        let verdict = match n_ok {
            2 => Verdict::Supported,
            1 => Verdict::Mixed,
            _ => Verdict::NotSupported,
        };
        let rx = sm.iae_x.max(am.iae_x) / sm.iae_x.min(am.iae_x).max(1e-12);
        let rt = sm.iae_theta.max(am.iae_theta) / sm.iae_theta.min(am.iae_theta).max(1e-12);
        let comparable = if rx <= 2.0 && rt <= 2.0 {
            format!(
                "The responses are comparable: the IAE values differ by factors {} (x) and {} (θ), both within 2",
                sig(rx, 3),
                sig(rt, 3)
            )
        } else {
            format!(
                "The responses are not comparable: the IAE values differ by factors {} (x) and {} (θ)",
                sig(rx, 3),
                sig(rt, 3)
            )
        };
        let claim = "Both methods perform well on the nominal system";
        doc.h(3, claim);
        doc.p(format!(
            "**{}** — {} of 2 controllers settle. SMC {}; AFSMC {}. {comparable} (IAE x {} vs {} m·s, IAE θ {} vs {} deg·s). \
             {}.",
            verdict.word(),
            n_ok,
            settle_text(sm),
            settle_text(am),
            sig(sm.iae_x, 3),
            sig(am.iae_x, 3),
            sig(sm.iae_theta.to_degrees(), 3),
            sig(am.iae_theta.to_degrees(), 3),
            effort_side(sm, am)
        ));
        results.push(ClaimResult { claim: claim.into(), verdict });
    }

    // 2-4. AFSMC superior under noise, friction, length change.
    for (id, claim) in [
        ("noise", "AFSMC is superior with position-sensor noise"),
        ("friction", "AFSMC is superior with the friction uncertainty"),
        ("length", "AFSMC is superior with the pendulum length change"),
    ] {
        if let Some((s, a)) = pair(runs, id) {
            let sup = superiority(&s.metrics, &a.metrics);
            doc.h(3, claim);
            doc.p(format!("Case `{id}`: {}", sup.text));
            results.push(ClaimResult { claim: claim.into(), verdict: sup.verdict });
        }
    }

    // 5. Psi_hat converges / stays bounded.
    {
        let claim = PSI_CLAIM;
        let mut parts = Vec::new();
        let (mut converged, mut drifting, mut non_finite, mut n) = (Vec::new(), Vec::new(), Vec::new(), 0);
        let mut horizon = 0.0;
        for id in paper_ids {
            if let (Some(a), Some(l)) = (find(runs, id, "AFSMC"), long_runs.iter().find(|r| r.case.id == *id)) {
                let st = psi_stats(a, l);
                n += 1;
                horizon = st.long_horizon;
                let state = if !st.finite {
                    non_finite.push(id.to_string());
                    "non-finite".to_string()
                } else if st.converged() {
                    converged.push(id.to_string());
                    format!("converged (moved {} % over the last 10 s)", sig(100.0 * st.moved_last_frac, 2))
                } else {
                    drifting.push(id.to_string());
                    let q = st.rate_long_end / st.rate_long_early;
                    let trend = if !q.is_finite() {
                        "no earlier rate to compare"
                    } else if q < 0.2 {
                        "slowing fast"
                    } else if q < 0.8 {
                        "slowing"
                    } else {
                        "not slowing"
                    };
                    format!(
                        "still drifting at {} m/s³ over the last 10 s vs {} m/s³ over 10–20 s (rate ratio {}, {trend}; mean |s| over the last 10 s {})",
                        sig(st.rate_long_end, 3),
                        sig(st.rate_long_early, 3),
                        sig(q, 3),
                        sig(st.mean_abs_s_end, 3)
                    )
                };
                parts.push(format!(
                    "{id}: {} → {} at {} s (rate {} m/s³ over the last 2 s) → {} at {} s, {state}",
                    sig(st.initial, 3),
                    sig(st.at_paper_end, 4),
                    sig(a.case.stop_time, 3),
                    sig(st.rate_paper_end, 3),
                    sig(st.at_long_end, 4),
                    sig(st.long_horizon, 3)
                ));
            }
        }
        let verdict = if n == 0 || !non_finite.is_empty() || converged.is_empty() {
            Verdict::NotSupported
        } else if drifting.is_empty() {
            Verdict::Supported
        } else {
            Verdict::Mixed
        };
        let head = if n == 0 {
            "no AFSMC run to judge".to_string()
        } else if !non_finite.is_empty() {
            format!("Psi_hat becomes non-finite in: {}", non_finite.join(", "))
        } else if drifting.is_empty() {
            format!("Psi_hat converges in all {n} paper cases within {} s", sig(horizon, 3))
        } else {
            format!(
                "Psi_hat stays finite in all {n} cases, converges in {} of {n} ({}) but keeps drifting in {} after {} s",
                converged.len(),
                if converged.is_empty() { "none".to_string() } else { converged.join(", ") },
                drifting.join(" and "),
                sig(horizon, 3)
            )
        };
        doc.h(3, claim);
        doc.p(format!(
            "**{}** — {head}. Each AFSMC paper case is re-run for {} s to tell convergence from slow drift (converged = moved \
             less than {} % of |Psi_hat| over the last {} s: right of the grey line in the figure \"Psi_hat over {} s\"). {}. Eq. 48 makes Psi_hat monotone (Psi_hat' = α2 |s| sign(g_z)), so it can \
             only settle if s goes to 0; it runs negative because g_z < 0 near the upright, and the switching term \
             Psi_hat sgn(s) sign(g_z) then acts with gain |Psi_hat|.",
            verdict.word(),
            sig(horizon, 3),
            PSI_MOVED * 100.0,
            short(PSI_WINDOW, 3),
            // as the figure's caption writes it
            short(horizon, 3),
            parts.join("; ")
        ));
        results.push(ClaimResult { claim: claim.into(), verdict });
    }

    // 6. AFSMC reduces chatter.
    {
        let claim = "AFSMC reduces control chatter";
        let mut lower = Vec::new();
        let mut parts = Vec::new();
        for id in paper_ids {
            if let Some((s, a)) = pair(runs, id) {
                let o = compare(s.metrics.chatter, a.metrics.chatter, 0.0);
                if o == Outcome::Better {
                    lower.push(id.to_string());
                }
                parts.push(format!(
                    "{id}: {} vs {} N (ratio {}, {})",
                    sig(s.metrics.chatter, 4),
                    sig(a.metrics.chatter, 4),
                    ratio(a.metrics.chatter, s.metrics.chatter),
                    match o {
                        Outcome::Better => "lower",
                        Outcome::Worse => "higher",
                        Outcome::Tie => "same",
                    }
                ));
            }
        }
        let verdict = if lower.len() == parts.len() && !parts.is_empty() {
            Verdict::Supported
        } else if lower.is_empty() {
            Verdict::NotSupported
        } else {
            Verdict::Mixed
        };
        doc.h(3, claim);
        doc.p(format!(
            "**{}** — AFSMC has the lower total variation of F in {} of {} paper cases{}. Chatter SMC vs AFSMC: {}.",
            verdict.word(),
            lower.len(),
            parts.len(),
            if lower.is_empty() { String::new() } else { format!(" ({})", lower.join(", ")) },
            parts.join("; ")
        ));
        results.push(ClaimResult { claim: claim.into(), verdict });
    }

    // Friction compensation.
    if let (Some((fs, fa)), Some((cs, ca))) = (pair(runs, "friction"), pair(runs, "friction_compensated")) {
        doc.h(3, "Friction compensation (friction vs friction_compensated)");
        let mut parts = Vec::new();
        for (name, before, after) in [("SMC", fs, cs), ("AFSMC", fa, ca)] {
            let (b, a) = (&before.metrics, &after.metrics);
            let ox = compare(b.iae_x, a.iae_x, TOL_IAE_X);
            let olx = compare(b.late_x, a.late_x, TOL_LATE_X);
            let olt = compare(b.late_theta, a.late_theta, TOL_LATE_THETA);
            let position = match (ox, olx) {
                (Outcome::Better, Outcome::Better)
                | (Outcome::Better, Outcome::Tie)
                | (Outcome::Tie, Outcome::Better) => "improves the cart position",
                (Outcome::Worse, Outcome::Worse) | (Outcome::Worse, Outcome::Tie) | (Outcome::Tie, Outcome::Worse) => {
                    "worsens the cart position"
                }
                (Outcome::Tie, Outcome::Tie) => "leaves the cart position unchanged",
                _ => "changes the cart position both ways",
            };
            let angle = match olt {
                Outcome::Better => "reduces the residual angle",
                Outcome::Worse => "increases the residual angle",
                Outcome::Tie => "leaves the residual angle unchanged",
            };
            let chat = match compare(b.chatter, a.chatter, 0.0) {
                Outcome::Better => "lowers chatter",
                Outcome::Worse => "raises chatter",
                Outcome::Tie => "leaves chatter unchanged",
            };
            parts.push(format!(
                "{name}: compensation {position}, {angle} and {chat} — settling [s] {} → {}; IAE x {} → {} m·s (ratio {}); \
                 late |x| {} → {} mm; late |θ| {} → {}°; chatter {} → {} N (ratio {}); ∫F² dt {} → {} N²·s",
                settled_cell(b),
                settled_cell(a),
                sig(b.iae_x, 3),
                sig(a.iae_x, 3),
                ratio(a.iae_x, b.iae_x),
                mm(b.late_x),
                mm(a.late_x),
                deg(b.late_theta),
                deg(a.late_theta),
                sig(b.chatter, 4),
                sig(a.chatter, 4),
                ratio(a.chatter, b.chatter),
                sig(b.effort, 4),
                sig(a.effort, 4)
            ));
        }
        doc.list(parts);
        let sup_f = superiority(&fs.metrics, &fa.metrics);
        let sup_c = superiority(&cs.metrics, &ca.metrics);
        doc.p(format!(
            "AFSMC superior without compensation: **{}**; with compensation: **{}**. With compensation: {}",
            sup_f.verdict.word(),
            sup_c.verdict.word(),
            sup_c.text
        ));
    }

    // Experiment scenario.
    if let Some((s, a)) = pair(runs, "experiment") {
        doc.h(3, "Experiment scenario (simulated: [0, 0, 15°, 0] on the rail with friction)");
        let (sx, st) = max_after(s, 3.0);
        let (ax, at) = max_after(a, 3.0);
        let near = sx < crate::metrics::SETTLED_X && ax < crate::metrics::SETTLED_X;
        let near_v = if near {
            Verdict::Supported
        } else if sx < crate::metrics::SETTLED_X || ax < crate::metrics::SETTLED_X {
            Verdict::Mixed
        } else {
            Verdict::NotSupported
        };
        let sup = superiority(&s.metrics, &a.metrics);
        let fluct = compare(s.metrics.iae_theta, a.metrics.iae_theta, TOL_IAE_THETA);
        let fluct_late = compare(st, at, TOL_LATE_THETA);
        let fluct_v = match (fluct, fluct_late) {
            (Outcome::Better, Outcome::Better) | (Outcome::Better, Outcome::Tie) | (Outcome::Tie, Outcome::Better) => {
                Verdict::Supported
            }
            (Outcome::Worse, Outcome::Worse)
            | (Outcome::Worse, Outcome::Tie)
            | (Outcome::Tie, Outcome::Worse)
            | (Outcome::Tie, Outcome::Tie) => Verdict::NotSupported,
            _ => Verdict::Mixed,
        };
        let (fs_, fa_) = (late_mean_force(s), late_mean_force(a));
        let force_v = if fs_ > 1.0 && fa_ > 1.0 {
            Verdict::Supported
        } else if fs_ > 1.0 || fa_ > 1.0 {
            Verdict::Mixed
        } else {
            Verdict::NotSupported
        };
        doc.list(vec![
            format!(
                "\"Both controllers keep the cart near the equilibrium after 3 s\": **{}** — largest |x| after 3 s is {} mm (SMC) and {} mm (AFSMC) against the {} mm settling band; largest |θ| after 3 s {}° and {}°.",
                near_v.word(),
                mm(sx),
                mm(ax),
                mm(crate::metrics::SETTLED_X),
                deg(st),
                deg(at)
            ),
            format!("\"AFSMC gives a relatively better performance\": {}", sup.text),
            format!(
                "\"The angle fluctuates considerably more with SMC\": **{}** — IAE θ {} vs {} deg·s (ratio AFSMC/SMC {}), largest |θ| after 3 s {}° vs {}°.",
                fluct_v.word(),
                sig(s.metrics.iae_theta.to_degrees(), 3),
                sig(a.metrics.iae_theta.to_degrees(), 3),
                ratio(a.metrics.iae_theta, s.metrics.iae_theta),
                deg(st),
                deg(at)
            ),
            format!(
                "\"Friction prevents the control force from converging to zero\": **{}** — mean |F| over the last 2 s is {} N (SMC) and {} N (AFSMC).",
                force_v.word(),
                sig(fs_, 3),
                sig(fa_, 3)
            ),
        ]);
    }
    results
}

/// Sentence (and supporting figures) on how sensitive AFSMC is to afsmc_s_scale and afsmc_width.
pub fn sensitivity_sentence(rows: &[SensRun], scales: &[f64], widths: &[f64]) -> String {
    let mut cases: Vec<&str> = Vec::new();
    for r in rows {
        if !cases.contains(&r.case_id) {
            cases.push(r.case_id);
        }
    }
    let factor = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi, if lo > 0.0 { hi / lo } else { f64::INFINITY })
    };
    let mut worst_iae = (0.0, "", 0.0, 0.0);
    let mut worst_chat = (0.0, "", 0.0, 0.0);
    let (mut f_scale, mut f_width) = (1.0f64, 1.0f64);
    let mut late_theta_max: f64 = 0.0;
    let mut unsettled = Vec::new();
    let mut fell = 0;
    for c in &cases {
        let rs: Vec<&SensRun> = rows.iter().filter(|r| r.case_id == *c).collect();
        let iae: Vec<f64> = rs.iter().map(|r| r.metrics.iae_x).collect();
        let chat: Vec<f64> = rs.iter().map(|r| r.metrics.chatter).collect();
        let (lo, hi, f) = factor(&iae);
        if f > worst_iae.0 {
            worst_iae = (f, c, lo, hi);
        }
        let (lo, hi, f) = factor(&chat);
        if f > worst_chat.0 {
            worst_chat = (f, c, lo, hi);
        }
        // Main effects on IAE x: mean over the other parameter for each level.
        let mean_at = |pick: &dyn Fn(&SensRun) -> bool| {
            let v: Vec<f64> = rs.iter().filter(|r| pick(r)).map(|r| r.metrics.iae_x).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let by_scale: Vec<f64> = scales.iter().map(|s| mean_at(&|r: &SensRun| r.s_scale == *s)).collect();
        let by_width: Vec<f64> = widths.iter().map(|w| mean_at(&|r: &SensRun| r.width == *w)).collect();
        f_scale = f_scale.max(factor(&by_scale).2);
        f_width = f_width.max(factor(&by_width).2);
        for r in &rs {
            late_theta_max = late_theta_max.max(r.metrics.late_theta);
            if r.metrics.settling_time.is_none() {
                unsettled.push(format!("{} (s_scale {}, width {})", r.case_id, r.s_scale, r.width));
            }
            if !r.metrics.stayed_up {
                fell += 1;
            }
        }
    }
    let label = if !unsettled.is_empty() || worst_iae.0 >= 2.0 || worst_chat.0 >= 2.0 {
        "strongly"
    } else if worst_iae.0 >= 1.25 || worst_chat.0 >= 1.25 {
        "moderately"
    } else {
        "weakly"
    };
    let settled = rows.len() - unsettled.len();
    let dominant = if f_scale > f_width * 1.05 {
        format!("s_scale matters more than width (IAE x of the per-level means varies ×{} across s_scale, ×{} across width, worst case)", sig(f_scale, 3), sig(f_width, 3))
    } else if f_width > f_scale * 1.05 {
        format!("width matters more than s_scale (IAE x of the per-level means varies ×{} across width, ×{} across s_scale, worst case)", sig(f_width, 3), sig(f_scale, 3))
    } else {
        format!(
            "s_scale and width matter about equally (×{} and ×{} on the per-level means of IAE x)",
            sig(f_scale, 3),
            sig(f_width, 3)
        )
    };
    format!(
        "The AFSMC results are **{label} sensitive** to the fuzzy-set design: over the {} settings per case, IAE x varies by up to ×{} \
         (case {}: {}–{} m·s) and chatter by up to ×{} (case {}: {}–{} N); {settled} of {} runs settle{}{}, the largest late |θ| is {}°, \
         and {dominant}.",
        scales.len() * widths.len(),
        sig(worst_iae.0, 3),
        worst_iae.1,
        sig(worst_iae.2, 3),
        sig(worst_iae.3, 3),
        sig(worst_chat.0, 3),
        worst_chat.1,
        sig(worst_chat.2, 4),
        sig(worst_chat.3, 4),
        rows.len(),
        if unsettled.is_empty() { String::new() } else { format!(" (not settled: {})", unsettled.join(", ")) },
        if fell > 0 { format!(", {fell} fall") } else { String::new() },
        deg(late_theta_max)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(iae_x: f64, settle: Option<f64>, chatter: f64) -> Metrics {
        Metrics {
            iae_x,
            iae_theta: 0.1,
            settling_time: settle,
            peak_force: 30.0,
            effort: 100.0,
            chatter,
            stayed_up: true,
            late_theta: 0.0,
            late_x: 0.0,
            saturated_points: 0,
        }
    }

    #[test]
    fn settling_decides_first() {
        let s = superiority(&m(0.1, None, 10.0), &m(0.5, Some(2.0), 10.0));
        assert_eq!(s.verdict, Verdict::Supported);
        let s = superiority(&m(0.5, Some(2.0), 10.0), &m(0.1, None, 10.0));
        assert_eq!(s.verdict, Verdict::NotSupported);
    }

    #[test]
    fn ties_and_tallies() {
        assert_eq!(superiority(&m(0.1, Some(2.0), 1.0), &m(0.1, Some(2.0), 9.0)).verdict, Verdict::NotSupported);
        assert_eq!(superiority(&m(0.2, Some(2.0), 1.0), &m(0.1, Some(2.0), 9.0)).verdict, Verdict::Supported);
        assert_eq!(superiority(&m(0.1, Some(2.0), 1.0), &m(0.2, Some(2.0), 9.0)).verdict, Verdict::NotSupported);
        let mut worse_theta = m(0.05, Some(2.0), 1.0);
        worse_theta.iae_theta = 0.3;
        assert_eq!(superiority(&m(0.1, Some(2.0), 1.0), &worse_theta).verdict, Verdict::Mixed);
    }
}
