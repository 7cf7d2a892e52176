//! A run's page: its summary, the choice and the search's notes, the plots,
//! the fits, the cycles, and the plan and cell file as run.

use super::RunData;
use super::html::{f, head};
use crate::Manifest;
use crate::formats::ChoiceFile;
use crate::svg::esc;
use engine::record::CycleRecord;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Rows of the cycle table shown; the parquet file has them all.
const TABLE_ROWS: usize = 2000;

pub fn render(d: &RunData) -> String {
    let m = &d.manifest;
    let running = m.status == "running";
    let mut o = head(&format!("planrun: {}", m.run_id), running);
    let _ = write!(
        o,
        "<h1>Run {} <span class=\"note\">plan {}</span></h1>",
        esc(&m.run_id),
        esc(&m.plan_name)
    );
    if running {
        o.push_str("<p class=\"note\">The run is still going: this page reloads every 10 s; refresh the report with <code>planrun report</code>.</p>");
    }
    summary_table(&mut o, m, &d.cycles);
    if let Some(c) = &d.choice {
        choice_section(&mut o, c);
        search_section(&mut o, c);
    }
    o.push_str("<h2>Plots</h2><div class=\"plots\">");
    super::plots::run_plots(&mut o, d);
    o.push_str("</div>");
    if let Some(c) = &d.choice {
        fits_section(&mut o, c);
    }
    if let Some(r) =
        crate::preform::of_bend_run(&m.plan_file, &m.plan_text, &m.cell_text, &d.cycles)
    {
        super::preform::section(&mut o, &r);
    }
    cycles_section(&mut o, &d.cycles);
    let _ = write!(
        o,
        "<h2>Plan and cell</h2><details open><summary>{}</summary><pre>{}</pre></details><details><summary>cell file {}</summary><pre>{}</pre></details>",
        esc(&m.plan_file),
        esc(&m.plan_text),
        esc(&m.cell_file),
        esc(&m.cell_text)
    );
    o.push_str("</body></html>\n");
    o
}

/// The run at a glance: how it ended, its specimens, when, where, with what.
fn summary_table(o: &mut String, m: &Manifest, cycles: &[CycleRecord]) {
    let measured = cycles
        .iter()
        .filter(|c| c.measured_beta_deg.is_some())
        .count();
    let _ = write!(
        o,
        "<table class=\"summary\"><tr><th class=\"l\">status</th><td class=\"l\">{}</td></tr><tr><th class=\"l\">specimens</th><td class=\"l\">{} of {} planned: {} measured, {} failed</td></tr><tr><th class=\"l\">started / ended</th><td class=\"l\">{} / {}</td></tr><tr><th class=\"l\">cell</th><td class=\"l\">{} ({})</td></tr><tr><th class=\"l\">material / batch</th><td class=\"l\">{} / {}</td></tr><tr><th class=\"l\">seed / version</th><td class=\"l\">{} / planrun {}</td></tr><tr><th class=\"l\">parameter-file</th><td class=\"l\">{}</td></tr></table>",
        esc(&format!(
            "{}{}",
            m.status,
            m.reason
                .as_ref()
                .map(|r| format!(": {r}"))
                .unwrap_or_default()
        )),
        cycles.len(),
        m.planned_cycles
            .map(|n| n.to_string())
            .unwrap_or_else(|| "?".into()),
        measured,
        cycles.len() - measured,
        esc(&m.started_at),
        esc(m.ended_at.as_deref().unwrap_or("–")),
        esc(&m.cell_name),
        esc(&m.cell_kind),
        esc(&m.material),
        esc(m.tape_batch.as_deref().unwrap_or("–")),
        m.seed,
        esc(&match &m.program_commit {
            Some(c) => format!("{} ({c})", m.program_version),
            None => m.program_version.clone(),
        }),
        esc(m.params_written.as_deref().unwrap_or("not written"))
    );
}

/// What an adaptive search decided or ran into, in order.
fn search_section(o: &mut String, c: &ChoiceFile) {
    let Some(notes) = c.search.as_ref().filter(|n| !n.is_empty()) else {
        return;
    };
    o.push_str("<h2>Search</h2><table class=\"search\"><tr><th>target β</th><th>specimens</th><th class=\"l\">what the search decided</th></tr>");
    for n in notes {
        let _ = write!(
            o,
            "<tr><td>{}°</td><td>{}</td><td class=\"l\">{}</td></tr>",
            f(Some(n.beta_target_deg), 1),
            n.specimens,
            esc(&n.message)
        );
    }
    o.push_str("</table>");
}

fn choice_section(o: &mut String, c: &ChoiceFile) {
    o.push_str("<h2>Choice</h2><table class=\"choice\"><tr><th>target β</th><th>parameter</th><th>value</th><th>95% interval</th><th>preheat_s</th><th>heating_s</th><th>expected β</th><th>deviation</th><th>cost</th><th class=\"l\">models</th></tr>");
    for ch in &c.choices {
        let models: Vec<String> = ch
            .models
            .iter()
            .map(|m| format!("{} {:.2}", m.model.as_str(), m.weight))
            .collect();
        let _ = write!(
            o,
            "<tr{}><td>{}°</td><td>{}</td><td>{}</td><td>{} – {}</td><td>{}</td><td>{}</td><td>{}°</td><td>{}°</td><td>{}</td><td class=\"l\">{}</td></tr>",
            if ch.feasible { "" } else { " class=\"bad\"" },
            f(Some(ch.beta_target_deg), 1),
            esc(ch.parameter.key()),
            f(Some(ch.value), 3),
            f(Some(ch.interval[0]), 3),
            f(Some(ch.interval[1]), 3),
            f(Some(ch.preheat_s), 3),
            f(Some(ch.heating_s), 3),
            f(Some(ch.expected_beta_deg), 2),
            f(Some(ch.expected_deviation_deg), 2),
            f(Some(ch.cost), 3),
            esc(&models.join(", "))
        );
    }
    o.push_str("</table>");
    if c.choices.is_empty() {
        o.push_str("<p class=\"bad\">No choice: the data could not be fitted.</p>");
    }
}

fn fits_section(o: &mut String, c: &ChoiceFile) {
    o.push_str("<h2>Fits</h2><table class=\"fits\"><tr><th>target β</th><th class=\"l\">group</th><th class=\"l\">model</th><th class=\"l\">parameters</th><th>RMSE</th><th>AICc</th><th>weight</th><th class=\"l\">note</th></tr>");
    for g in &c.groups {
        let weights: BTreeMap<&str, f64> = g
            .selected
            .iter()
            .map(|w| (w.model.as_str(), w.weight))
            .collect();
        for m in &g.models {
            let name = m.model.as_str();
            let params: Vec<String> = m
                .params
                .iter()
                .map(|(k, v)| format!("{k}={v:.3}"))
                .collect();
            let _ = write!(
                o,
                "<tr><td>{}°</td><td class=\"l\">{}={}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}°</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>",
                f(Some(g.beta_target_deg), 1),
                esc(g.other.0.key()),
                f(Some(g.other.1), 3),
                esc(name),
                esc(&params.join(" ")),
                f(Some(m.rmse_deg), 2),
                f(Some(m.aicc), 1),
                f(weights.get(name).copied(), 2),
                esc(g.note.as_deref().unwrap_or(""))
            );
        }
    }
    o.push_str("</table>");
}

fn cycles_section(o: &mut String, cycles: &[CycleRecord]) {
    let _ = write!(
        o,
        "<h2>Cycles</h2><p class=\"note\">{} specimens{}; every column is in cycles.parquet.</p>",
        cycles.len(),
        if cycles.len() > TABLE_ROWS {
            format!(", the first {TABLE_ROWS} shown")
        } else {
            String::new()
        }
    );
    o.push_str("<table class=\"cycles\"><tr><th>seq</th><th>point</th><th>rep</th><th>preheat_s</th><th>heating_s</th><th>target β</th><th>cmd β</th><th>measured β</th><th>error</th><th>α</th><th>l</th><th class=\"l\">status</th><th class=\"l\">reason</th></tr>");
    for c in cycles.iter().take(TABLE_ROWS) {
        let _ = write!(
            o,
            "<tr{}><td>{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.1}</td><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            if c.status.measured() {
                ""
            } else {
                " class=\"bad\""
            },
            c.seq,
            c.point,
            c.replicate,
            c.preheat_s,
            c.heating_s,
            c.beta_target_deg,
            c.beta_cmd_deg,
            f(c.measured_beta_deg, 2),
            f(c.beta_error_deg, 2),
            f(c.measured_alpha_deg, 2),
            f(c.measured_l_mm, 2),
            c.status.as_str(),
            esc(c.reason.as_deref().unwrap_or(""))
        );
    }
    o.push_str("</table>");
}
