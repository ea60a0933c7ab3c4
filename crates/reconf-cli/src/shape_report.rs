//! A solved configuration of `solve-shape` in interface units (mm, rad, J, N) and its three
//! printed forms: one JSON document (or one per batch line), CSV rows, and the table.

use std::fmt::Write as _;

use reconf_origami::{Blocked, Convergence, ModuleResult, ModuleShape};
use reconf_units::M_PER_MM;
use serde_json::{Value, json};

use crate::origami::{TendonKind, module_json};
use crate::output::{Format, r6};

/// One solved configuration.
pub(crate) struct Row {
    pub tendon_mm: Vec<f64>,
    pub modules: Vec<ModuleResult>,
    pub shapes: Vec<ModuleShape>,
    pub energy_j: f64,
    pub slack: Option<[bool; 3]>,
    pub tensions_n: Vec<f64>,
    /// The displacement each tendon reached (the command unless blocked), mm.
    pub achieved_mm: Vec<f64>,
    /// Per tendon: why it stopped short of the command, or `None`.
    pub blocked: Vec<Option<Blocked>>,
    /// The shape jumped on a warm solve (a discontinuous change of the active set).
    pub snap: bool,
    pub convergence: Convergence,
    /// Keys added to the JSON (method, collisions).
    pub extra: Value,
}

impl Row {
    pub fn end_effector_mm(&self) -> [f64; 3] {
        self.modules.last().map(|m| [0, 1, 2].map(|k| m.top_in_base.translation[k] / M_PER_MM)).unwrap_or([0.0; 3])
    }

    pub fn to_json(&self) -> Value {
        let c = &self.convergence;
        let mut v = json!({
            "tendon_mm": self.tendon_mm.iter().map(|d| r6(*d)).collect::<Vec<_>>(),
            "diagonals_mm": self.modules.iter().flat_map(|m| m.diagonals).map(|b| r6(b / M_PER_MM)).collect::<Vec<_>>(),
            "end_effector_mm": self.end_effector_mm().map(r6),
            "energy_j": self.energy_j,
            "tensions_n": self.tensions_n,
            "tendon_mm_achieved": self.achieved_mm.iter().map(|d| r6(*d)).collect::<Vec<_>>(),
            "blocked": self.blocked.iter().map(|b| b.map(Blocked::as_str)).collect::<Vec<_>>(),
            "snap": self.snap,
            "modules": self.modules.iter().map(module_json).collect::<Vec<_>>(),
            "convergence": json!({ "iterations": c.iterations, "kkt_residual": c.kkt_residual, "violation": c.violation }),
        });
        if let Some(slack) = self.slack {
            v["slack"] = json!(slack);
        }
        if let (Some(obj), Some(extra)) = (v.as_object_mut(), self.extra.as_object()) {
            for (k, e) in extra {
                obj.insert(k.clone(), e.clone());
            }
        }
        v
    }
}

/// The rows as `format`: with `sweep`, every row (JSON: under `points`); `end` says how a
/// sweep ended.
pub(crate) fn render(rows: &[Row], format: Format, sweep: bool, end: Option<&str>, kind: TendonKind) -> String {
    match format {
        Format::Json => {
            let mut v = if sweep {
                json!({ "points": rows.iter().map(Row::to_json).collect::<Vec<_>>() })
            } else {
                rows.first().map(Row::to_json).unwrap_or(Value::Null)
            };
            if let (Some(e), Some(obj)) = (end, v.as_object_mut()) {
                obj.insert("end".into(), json!(e));
            }
            format!("{v}\n")
        }
        Format::Csv => csv(rows, kind),
        Format::Table => {
            let mut out = String::new();
            for r in rows {
                table_row(&mut out, r, !sweep || rows.len() == 1);
            }
            if let Some(e) = end {
                let _ = writeln!(out, "end: {e}");
            }
            out
        }
    }
}

fn csv(rows: &[Row], kind: TendonKind) -> String {
    let n = rows.first().map(|r| r.modules.len()).unwrap_or(0);
    let mut out = String::from(if kind == TendonKind::Three { "d1_mm,d2_mm,d3_mm" } else { "tendon_mm" });
    out.push_str(",ee_x_mm,ee_y_mm,ee_z_mm,energy_j");
    for m in 1..=n {
        let _ = write!(
            out,
            ",m{m}_alpha_rad,m{m}_beta_rad,m{m}_phi_rad,m{m}_dx_mm,m{m}_dy_mm,m{m}_dz_mm,m{m}_b1_mm,m{m}_b2_mm,m{m}_b3_mm"
        );
    }
    out.push_str(if kind == TendonKind::Three {
        ",d1_achieved_mm,d2_achieved_mm,d3_achieved_mm,blocked1,blocked2,blocked3"
    } else {
        ",tendon_mm_achieved,blocked"
    });
    out.push('\n');
    for r in rows {
        let mut line: Vec<String> = r.tendon_mm.iter().map(|d| format!("{d:.6}")).collect();
        line.extend(r.end_effector_mm().iter().map(|v| format!("{v:.6}")));
        line.push(format!("{:.9e}", r.energy_j));
        for m in &r.modules {
            line.extend(m.euler_xyz.iter().map(|v| format!("{v:.6}")));
            line.extend(m.d.iter().map(|v| format!("{:.6}", v / M_PER_MM)));
            line.extend(m.diagonals.iter().map(|v| format!("{:.6}", v / M_PER_MM)));
        }
        line.extend(r.achieved_mm.iter().map(|v| format!("{v:.6}")));
        line.extend(r.blocked.iter().map(|b| b.map(Blocked::as_str).unwrap_or("").to_string()));
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

/// One row of the table: its summary line, what blocked it, and with `modules` its modules
/// and the solver's report.
fn table_row(out: &mut String, r: &Row, modules: bool) {
    let ee = r.end_effector_mm();
    let _ = writeln!(
        out,
        "tendon {:?} mm   end effector ({:.3}, {:.3}, {:.3}) mm   energy {:.4e} J{}",
        r.tendon_mm.iter().map(|d| (d * 1e4).round() / 1e4).collect::<Vec<_>>(),
        ee[0],
        ee[1],
        ee[2],
        r.energy_j,
        r.slack.map(|s| format!("   slack {s:?}")).unwrap_or_default()
    );
    if r.blocked.iter().any(Option::is_some) || r.snap {
        let what: Vec<String> = r
            .blocked
            .iter()
            .zip(&r.achieved_mm)
            .enumerate()
            .filter_map(|(i, (b, a))| b.map(|b| format!("tendon {} stopped at {a:.4} mm ({})", i + 1, b.as_str())))
            .collect();
        let snap = if r.snap { "   snap: the shape jumped (active set changed)" } else { "" };
        let _ = writeln!(out, "blocked: {}{snap}", if what.is_empty() { "none".into() } else { what.join(", ") });
    }
    if !modules {
        return;
    }
    let _ = writeln!(
        out,
        "{:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}   diagonals (mm)",
        "module", "alpha", "beta", "phi", "dx_mm", "dy_mm", "dz_mm"
    );
    for (i, m) in r.modules.iter().enumerate() {
        let [alpha, beta, phi] = m.euler_xyz;
        let [dx, dy, dz] = m.d.map(|v| v / M_PER_MM);
        let [b1, b2, b3] = m.diagonals.map(|v| v / M_PER_MM);
        let _ = writeln!(
            out,
            "{:>6} {alpha:>9.4} {beta:>9.4} {phi:>9.4} {dx:>9.3} {dy:>9.3} {dz:>9.3}   {b1:.3} {b2:.3} {b3:.3}",
            i + 1
        );
    }
    let c = &r.convergence;
    let _ = writeln!(out, "solver: {} iterations, KKT residual {:.2e}", c.iterations, c.kkt_residual);
}
