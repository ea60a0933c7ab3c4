//! `calibrate`: bistable module parameters fitted to observations by least squares.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use clap::Args;
use reconf_bistable::calibration::{self, Labelled, Param};

use crate::bistable::ModuleArgs;
use crate::errors::{lib_error, read_toml};
use crate::output::{Format, print};

/// Fit module parameters (e.g. the unprinted l_e_mm, l_in_mm) to observations by least squares.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub module: ModuleArgs,
    /// Parameters to fit, comma-separated module-file keys.
    #[arg(long, value_delimiter = ',', default_value = "l_e_mm,l_in_mm")]
    pub fit: Vec<String>,
    /// Observations: `thesis-forward`, `thesis-inverse`, or a TOML file with `[[observations]]`
    /// tables (`label`, `kind` = resting_angle | barrier | symmetric_threshold, and the
    /// unit-named fields theta_in_deg, lc_mm, side, value_deg / value_mj / value_mm, sigma_*).
    #[arg(long, default_value = "thesis-forward")]
    pub observations: String,
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

#[derive(Debug, serde::Deserialize)]
struct ObservationFile {
    observations: Vec<Labelled>,
}

pub fn calibrate(args: CalibrateArgs) -> Result<()> {
    let module = args.module.build()?;
    let params: Vec<Param> =
        args.fit.iter().map(|k| Param::from_key(k.trim())).collect::<Result<_, _>>().map_err(lib_error)?;
    let observations = match args.observations.as_str() {
        "thesis-forward" => calibration::published::forward(),
        "thesis-inverse" => calibration::published::inverse(),
        path => read_toml::<ObservationFile>(Path::new(path), "observations")?.observations,
    };
    let fit = calibration::calibrate(&module, &params, &observations).map_err(lib_error)?;
    match args.format {
        Format::Json | Format::Csv => print(&format!("{}\n", serde_json::to_value(&fit)?)),
        Format::Table => {
            let mut s = String::from("parameter            value        std dev\n");
            for p in &fit.parameters {
                let _ = writeln!(s, "{:<16} {:>12.5} {:>12.5}", p.name, p.value, p.std_dev);
            }
            let _ = writeln!(
                s,
                "chi2 = {:.3} with {} degrees of freedom ({} evaluations)\n",
                fit.chi2, fit.dof, fit.evaluations
            );
            let _ = writeln!(s, "{:<52} {:>10} {:>10} {:>8} {:>7}", "observation", "observed", "model", "sigma", "z");
            for r in &fit.residuals {
                let _ = writeln!(
                    s,
                    "{:<52} {:>10.3} {:>10.3} {:>8.3} {:>7.2}  {}",
                    r.label, r.observed, r.model, r.sigma, r.normalized, r.unit
                );
            }
            print(&s)
        }
    }
}
