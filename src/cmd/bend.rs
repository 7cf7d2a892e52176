//! `planrun bend GEOMETRY`: the production bending program. A preform's
//! bends from a geometry-file, with heating times from the parameter-file and
//! β corrected by the offset table; refused before anything moves when a bend
//! cannot be made.

use crate::cli::BendArgs;
use crate::exit::{IO, RunEnded};
use crate::measurement::load_cell;
use crate::open;
use crate::output;
use crate::session::{self, Session, Source};
use crate::stop::Stop;
use engine::interpreter;

pub fn bend(args: &BendArgs, stop: &Stop) -> anyhow::Result<()> {
    let file = args.geometry.display().to_string();
    let text = open::read_text(&args.geometry)?;
    let geometry = engine::geometry::parse(&file, &text)?;
    let cell = load_cell(args.cell.as_deref().unwrap_or("sim"))?;
    let params_path = args
        .params
        .clone()
        .unwrap_or_else(|| format!("params/{}.yaml", geometry.material).into());
    if !params_path.exists() {
        anyhow::bail!(RunEnded {
            code: IO,
            message: format!(
                "{}: no parameter-file: a preform's heating times come from it; make one with a plan that writes it (`choose.write`, e.g. plans/heat_sweep.yaml), or name one with --params",
                params_path.display()
            ),
        });
    }
    let params = open::params_file(&params_path)?;
    let offsets_path = args.offsets.clone().or_else(|| {
        Some(format!("params/{}.offsets.yaml", geometry.material).into())
            .filter(|p: &std::path::PathBuf| p.is_file())
    });
    let offsets = match &offsets_path {
        Some(p) if !args.no_offsets => Some(open::offset_table(p)?),
        _ => None,
    };
    let program = engine::geometry::program(&geometry, &params, offsets.as_ref(), &cell.limits)?;
    if args.dry_run {
        print!(
            "{}",
            output::program(
                &geometry,
                &program,
                &params_path,
                offsets_path.as_deref().filter(|_| offsets.is_some())
            )
        );
        return Ok(());
    }
    let seed = args.seed.unwrap_or_else(open::clock_seed);
    let hash = engine::plan::sha256_hex(&text);
    let src = Source {
        name: &geometry.name,
        file: &file,
        hash: &hash,
        text: &text,
        material: &geometry.material,
        tape_batch: None,
        planned: Some(program.steps.len()),
    };
    let mut sim = open::cell(&cell, seed)?;
    let mut session = Session::start(&args.out, &src, &cell, seed, args.json, stop)?;
    let _run = session.enter();
    let summary = interpreter::run_program(
        &program,
        &mut *sim,
        &mut session.journal,
        &mut session.hooks,
    );
    let (dir, mut manifest, cycles, _lock) = session.record_cycles()?;
    // The preform as bent, from each bend's measured l, α, β, for the
    // designer to lay against the CAD.
    if let Some(r) = results::preform::of_bend_run(&file, &text, &cell.source, &cycles) {
        let now = results::rfc3339(time::OffsetDateTime::now_utc());
        let step = cad::step::write(
            &format!("{}-measured", geometry.name),
            &r.measured,
            &format!("planrun {}", crate::session::VERSION),
            &now,
        );
        results::rundir::write_atomic(&dir.file("measured.step"), step.as_bytes())?;
        let stl = cad::stl::write(&geometry.name, &r.measured, r.thickness_mm);
        results::rundir::write_atomic(&dir.file("measured.stl"), stl.as_bytes())?;
    }
    session::close(
        &dir,
        &mut manifest,
        &summary,
        time::OffsetDateTime::now_utc(),
    )?;
    if args.json {
        println!("{}", output::json_summary(&dir, &summary, None, &manifest));
    } else {
        print!("{}", output::bends(&dir, &summary, &cycles));
    }
    session::outcome(&dir, &summary)
}
