//! Which measurements this build has, wired into the cells: the stereo
//! measurement (feature `stereo`, on by default) as the simulated cell's
//! model and the real cell's camera; without it, a cell file or command
//! that needs it is refused with what to do.

use sim::CellFile;

/// The simulated cell's measurement models.
pub fn models() -> sim::Models {
    sim::Models {
        #[cfg(feature = "stereo")]
        stereo: Some(stereo::simcam::model),
        #[cfg(not(feature = "stereo"))]
        stereo: None,
    }
}

/// The real cell's camera sources.
pub fn cameras() -> real::Cameras {
    real::Cameras {
        #[cfg(feature = "stereo")]
        stereo: Some(stereo::camera::open_source),
        #[cfg(not(feature = "stereo"))]
        stereo: None,
    }
}

/// Refuses a cell file (`file`) that asks for a measurement this build
/// does not have.
pub fn check(file: &str, cfg: &CellFile) -> Result<(), sim::Error> {
    models().check(file, cfg)?;
    let stereo_camera = cfg
        .remote
        .as_ref()
        .is_some_and(|r| r.camera.stereo.is_some());
    if stereo_camera && cameras().stereo.is_none() {
        return Err(sim::Error::Unavailable {
            file: file.into(),
            key: "remote.camera.stereo".into(),
            instead: "`camera: {sim: HOST:PORT}` with the cell simulator",
        });
    }
    Ok(())
}

/// Reads and validates a cell file (`sim`: the embedded one), refusing a
/// measurement this build does not have.
pub fn load_cell(path: &str) -> Result<CellFile, sim::Error> {
    let cfg = sim::load_cell(path)?;
    check(path, &cfg)?;
    Ok(cfg)
}

/// Parses a cell file's text, refusing a measurement this build does not
/// have.
pub fn parse(file: &str, text: &str) -> Result<CellFile, sim::Error> {
    let cfg = sim::cellfile::parse(file, text)?;
    check(file, &cfg)?;
    Ok(cfg)
}

/// The refusal of a stereo command (`measure`, `render`, `camera`) in a
/// build without the stereo measurement.
#[cfg(not(feature = "stereo"))]
pub fn without_stereo(command: &str) -> anyhow::Error {
    crate::exit::RunEnded {
        code: crate::exit::INVALID,
        message: format!("`planrun {command}`: {}", sim::measure::WITHOUT_STEREO),
    }
    .into()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stereo_cell() -> String {
        let text = sim::cellfile::DEFAULT_SIM.replace("  mode: ideal ", "  mode: stereo ");
        assert_ne!(
            text,
            sim::cellfile::DEFAULT_SIM,
            "cells/sim.yaml names its mode"
        );
        text
    }

    #[cfg(not(feature = "stereo"))]
    #[test]
    fn a_build_without_stereo_refuses_a_stereo_cell_and_says_how_to_get_it() {
        let e = parse("stereo.yaml", &stereo_cell())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("stereo.yaml") && e.contains("measurement.mode"),
            "{e}"
        );
        assert!(e.contains("built without the stereo measurement"), "{e}");
        assert!(e.contains("cargo build --release"), "{e}");
        let e = without_stereo("measure").to_string();
        assert!(
            e.contains("planrun measure") && e.contains("cargo feature `stereo`"),
            "{e}"
        );
    }

    #[cfg(feature = "stereo")]
    #[test]
    fn a_build_with_stereo_takes_a_stereo_cell() {
        assert!(parse("stereo.yaml", &stereo_cell()).is_ok());
    }
}
