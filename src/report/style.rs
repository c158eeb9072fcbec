//! The report's look: one fixed colour per architecture (the same in every figure, legend and
//! sparkline), the line styles of the two sources, and the page's CSS.

use super::figure::Dash;
use crate::analysis::Source;
use crate::arch::Arch;

/// The colour of an architecture (its catalogue row's).
pub fn arch_color(arch: Arch) -> (u8, u8, u8) {
    arch.def().color
}

/// `#rrggbb`.
pub fn hex((r, g, b): (u8, u8, u8)) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// Ours solid (a second or later cell of one robot and architecture dotted, then long
/// dashes), the original dashed.
pub fn dash(source: Source, variant_rank: usize) -> Dash {
    match (source, variant_rank) {
        (Source::Original, _) => Dash::Dashed,
        (Source::Ours, 0) => Dash::Solid,
        (Source::Ours, 1) => Dash::Dotted,
        (Source::Ours, _) => Dash::Long,
    }
}

/// The page's stylesheet (inline; print-friendly).
pub const CSS: &str = r#"
:root { --fg: #1b1b1b; --muted: #5c5c5c; --rule: #d0d0d0; --bg-alt: #f6f6f6; }
* { box-sizing: border-box; }
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif;
  color: var(--fg); max-width: 1320px; margin: 0 auto; padding: 24px 28px 60px; line-height: 1.45; font-size: 15px; }
h1 { font-size: 1.7em; margin: 0 0 .2em; }
h2 { font-size: 1.3em; margin: 2em 0 .5em; border-bottom: 1px solid var(--rule); padding-bottom: .2em; }
h3 { font-size: 1.08em; margin: 1.4em 0 .4em; }
p, li { max-width: 980px; }
.muted { color: var(--muted); }
.note { background: #fff8e1; border-left: 4px solid #f0b400; padding: .5em .8em; margin: .6em 0; max-width: 980px; }
.about { background: #eef4fb; border-left: 4px solid #3b78c2; padding: .5em .8em; margin: .6em 0; max-width: 980px; }
nav ul { display: flex; flex-wrap: wrap; gap: .4em 1.4em; list-style: none; padding: 0; }
nav a, a { color: #0b5cad; text-decoration: none; }
figure { margin: 1em 0 1.6em; break-inside: avoid; page-break-inside: avoid; }
figcaption { color: var(--muted); font-size: .92em; max-width: 980px; margin-top: .4em; }
.grid { display: grid; grid-template-columns: repeat(2, minmax(0, 1fr)); gap: 10px 18px; }
.grid.one { grid-template-columns: minmax(0, 1fr); }
.panel { border: 1px solid var(--rule); border-radius: 4px; padding: 4px; background: #fff; break-inside: avoid; }
.panel svg { width: 100%; height: auto; display: block; }
.absent { display: flex; align-items: center; justify-content: center; min-height: 160px; color: var(--muted);
  background: var(--bg-alt); border: 1px dashed var(--rule); border-radius: 4px; padding: 1em; text-align: center; }
.absent b { color: var(--fg); }
.legend { display: flex; flex-wrap: wrap; gap: .3em 1.3em; margin: .3em 0 .6em; font-size: .92em; }
.legend span { display: inline-flex; align-items: center; gap: .35em; white-space: nowrap; }
table { border-collapse: collapse; margin: .4em 0 1.2em; font-size: .88em; font-variant-numeric: tabular-nums; }
th, td { border-bottom: 1px solid var(--rule); padding: 3px 7px; text-align: right; vertical-align: middle; white-space: nowrap; }
th { background: var(--bg-alt); white-space: normal; }
.scroll { overflow-x: auto; max-width: 100%; }
table.final, table.vs-baseline { font-size: .84em; }
table.final th, table.final td { padding: 3px 5px; }
td.l, th.l { text-align: left; }
tr.env td { background: #eef3f8; font-weight: 600; text-align: left; }
tr.original td { color: var(--muted); }
td.reason { text-align: left; white-space: normal; min-width: 260px; max-width: 460px; font-size: .95em; color: var(--muted); }
.v-ok { color: #2e7d32; } .v-collapsed { color: #c62828; font-weight: 600; }
.v-diverged { color: #6a1b9a; font-weight: 600; } .v-incomplete { color: #9e6a00; }
tr.r-consistent td, td.r-consistent { background: #e3f4e5; } tr.r-differs td, td.r-differs { background: #fbe3e1; }
tr.r-inconclusive td, td.r-inconclusive { background: #fff6dc; } tr.r-untestable td, td.r-untestable { background: var(--bg-alt); color: var(--muted); }
table.verdict td.l, table.verdict td.verdict-label { white-space: normal; min-width: 7em; }
table.verdict td.reason { min-width: 200px; max-width: 380px; }
table.verdict td:first-child { white-space: nowrap; }
td.verdict-label { font-weight: 600; } p.headline { font-size: 1.12em; }
td.claim { text-align: left; white-space: normal; min-width: 220px; max-width: 320px; }
.claim-detail { font-weight: normal; font-size: .9em; color: var(--muted); white-space: normal; display: inline-block; max-width: 260px; }
table.claims td { vertical-align: top; white-space: normal; }
.gaits { display: flex; flex-wrap: wrap; gap: 14px; margin: .4em 0 1.2em; }
figure.gait { margin: 0; width: 362px; border: 1px solid var(--rule); border-radius: 4px; padding: 6px; }
figure.gait.failing { border-color: #c62828; }
figure.gait img.clip { display: block; width: 100%; max-width: 360px; height: auto; }
figure.gait img.strip { display: block; width: 100%; height: auto; margin-top: 4px; }
figure.gait svg { display: block; width: 100%; height: auto; }
p.small { font-size: .85em; margin: .2em 0; }
.sw { display: inline-block; width: 11px; height: 11px; border-radius: 2px; vertical-align: -1px; margin-right: 4px; }
code { font-size: .92em; background: var(--bg-alt); padding: 0 3px; border-radius: 3px; }
dl.prov { display: grid; grid-template-columns: max-content 1fr; gap: .2em 1em; max-width: 1100px; }
dl.prov dt { font-weight: 600; } dl.prov dd { margin: 0; }
details summary { cursor: pointer; color: #0b5cad; }
@media print {
  body { max-width: none; padding: 0; font-size: 10.5pt; }
  nav, details summary { display: none; }
  details > * { display: block; }
  h2 { break-after: avoid; page-break-after: avoid; }
  .scroll { overflow: visible; }
  table { font-size: 8pt; }
  a { color: inherit; }
  .grid { gap: 6px 10px; }
}
"#;
