//! What the report pages share: the page head and style sheet, and how a
//! number is shown.

use crate::svg::esc;

const STYLE: &str = "body{font-family:sans-serif;margin:24px;color:#222;max-width:1100px}h1{font-size:22px}h2{font-size:18px;margin-top:28px;border-bottom:1px solid #ddd}table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ddd;padding:3px 8px;text-align:right}th{background:#f4f4f4}td.l,th.l{text-align:left}.bad{color:#b00}pre{background:#f7f7f7;padding:10px;font-size:12px;overflow:auto}.plots svg{margin:6px 12px 6px 0;border:1px solid #eee}.note{color:#666;font-size:13px}";

/// The page up to its body; a page of a run still going reloads itself.
pub(super) fn head(title: &str, refresh: bool) -> String {
    format!(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>{}<style>{STYLE}</style></head><body>",
        esc(title),
        if refresh {
            "<meta http-equiv=\"refresh\" content=\"10\">"
        } else {
            ""
        }
    )
}

/// A number to `digits` decimals; a dash for none or a non-finite one.
pub(super) fn f(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}
