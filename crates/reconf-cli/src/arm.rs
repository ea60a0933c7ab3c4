//! `arm-sequence` (section 3.4.2): two bistable modules in series, which transitions first,
//! and the cable lengths that make a chosen one go first.

use std::fmt::Write as _;

use anyhow::Result;
use clap::Args;
use reconf_bistable::{Tuning, series};
use reconf_units::{j_to_mj, m_to_mm, rad_to_deg};
use serde_json::{Value, json};

use crate::bistable::ModuleArgs;
use crate::errors::lib_error;
use crate::output::{Format, print, round};

/// Two modules in series on shared actuation cables (section 3.4.2): which transitions first.
#[derive(Debug, Args)]
pub struct ArmArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Module 1 (at the base): theta_in, degrees.
    #[arg(long, allow_hyphen_values = true)]
    pub m1_theta_in_deg: f64,
    /// Module 1: cable length, millimetres.
    #[arg(allow_hyphen_values = true, long)]
    pub m1_lc_mm: f64,
    /// Module 2 (outer): theta_in, degrees.
    #[arg(long, allow_hyphen_values = true)]
    pub m2_theta_in_deg: f64,
    /// Module 2: cable length, millimetres.
    #[arg(allow_hyphen_values = true, long)]
    pub m2_lc_mm: f64,
    /// Where both modules rest before the pull (left: the right cable pulls, shape C).
    #[arg(long, value_enum, default_value = "left")]
    pub start: StartWell,
    /// Also solve new cable lengths (theta_in kept) that make this module (1 or 2) go first.
    #[arg(long)]
    pub make_first: Option<u8>,
    /// Required barrier margin for --make-first (0.2: at most 80% of the other's barrier).
    #[arg(allow_hyphen_values = true, long, default_value_t = 0.2)]
    pub margin: f64,
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum StartWell {
    Left,
    Right,
}

pub fn arm_sequence(args: ArmArgs) -> Result<()> {
    let module = args.module.build()?;
    let t1 = Tuning::from_deg_mm(args.m1_theta_in_deg, args.m1_lc_mm);
    let t2 = Tuning::from_deg_mm(args.m2_theta_in_deg, args.m2_lc_mm);
    for t in [t1, t2] {
        module.tuning_box.check(t).map_err(lib_error)?;
    }
    let start = match args.start {
        StartWell::Left => series::Well::Left,
        StartWell::Right => series::Well::Right,
    };
    let seq = series::predict([(&module, t1), (&module, t2)], start).map_err(lib_error)?;
    // a failed retune still prints the prediction, then exits 3
    let (retuned, retune_error) = match args.make_first {
        Some(first) => match series::retune_to_go_first([(&module, t1), (&module, t2)], start, first, args.margin) {
            Ok(t) => (Some(t), None),
            Err(e) => (None, Some(lib_error(e))),
        },
        None => (None, None),
    };
    let retuned_seq = match &retuned {
        Some(t) => Some(series::predict([(&module, t[0]), (&module, t[1])], start).map_err(lib_error)?),
        None => None,
    };
    let retuned = retuned.as_ref().zip(retuned_seq.as_ref());
    let printed = match args.format {
        Format::Json | Format::Csv => {
            let mut v = sequence_json(&seq);
            if let Some((t, s)) = retuned {
                v["retuned"] = json!({
                    "m1_lc_mm": round(m_to_mm(t[0].l_c), 6),
                    "m2_lc_mm": round(m_to_mm(t[1].l_c), 6),
                    "sequence": sequence_json(s),
                });
            }
            print(&format!("{v}\n"))
        }
        Format::Table => print(&sequence_table(&seq, retuned)),
    };
    printed?;
    retune_error.map_or(Ok(()), Err)
}

fn sequence_json(s: &series::Sequence) -> Value {
    let esc = |e: &series::Escape| {
        json!({
            "barrier_mj": round(j_to_mj(e.barrier), 6),
            "critical_moment_nmm": round(m_to_mm(e.critical_moment), 6),
            "from_angle_deg": round(rad_to_deg(e.from_angle), 6),
        })
    };
    json!({
        "first_by_barrier": s.first_by_barrier,
        "first_by_moment": s.first_by_moment,
        "shapes": s.shapes,
        "module_1": esc(&s.escapes[0]),
        "module_2": esc(&s.escapes[1]),
    })
}

fn sequence_table(seq: &series::Sequence, retuned: Option<(&[Tuning; 2], &series::Sequence)>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "sequence         {} (module {} first by barrier, {} by moment)",
        seq.shapes, seq.first_by_barrier, seq.first_by_moment
    );
    for (k, e) in seq.escapes.iter().enumerate() {
        let _ = writeln!(
            s,
            "module {}         leaves {:.2} deg over a {:.3} mJ barrier; snaps at {:.3} N mm",
            k + 1,
            rad_to_deg(e.from_angle),
            j_to_mj(e.barrier),
            m_to_mm(e.critical_moment)
        );
    }
    if let Some((t, r)) = retuned {
        let _ = writeln!(
            s,
            "retuned          L_c1 = {:.3} mm, L_c2 = {:.3} mm -> {}",
            m_to_mm(t[0].l_c),
            m_to_mm(t[1].l_c),
            r.shapes
        );
    }
    s
}
