//! A unicycle (two inputs: speed and turn rate) parked at the origin with SQP-RTI inside a
//! corridor and around a round obstacle (a soft path constraint on the squared distance from
//! its centre): `cargo run --release --example unicycle` (plot in `out/unicycle.png`). The same
//! run without the path constraint shows what it changes.

use examples::own_model::{out_path, plot_closed_loop, rti_closed_loop, unicycle, ClosedLoop};
use mpc_runtime::qp::dense_variables;

const N: usize = unicycle::INTERVALS;
/// Dense QP size: inputs and one slack per stage for the soft obstacle row.
const NZ: usize = dense_variables(N, unicycle::NU, 0, unicycle::NH);

fn main() -> Result<(), String> {
    let model = unicycle::Model::new(unicycle::PARAMS);
    let x0 = unicycle::START;
    let (dt, steps) = (unicycle::CONTROL_DT, unicycle::STEPS);
    let run = rti_closed_loop::<_, 3, 2, N, NZ, { unicycle::NH }>(
        &model,
        &unicycle::parking::<N>(),
        x0,
        dt,
        steps,
    );
    let free = rti_closed_loop::<_, 3, 2, N, { dense_variables(N, 2, 0, 0) }, 0>(
        &model,
        &unicycle::parking_ignoring_obstacle::<N>(),
        x0,
        dt,
        steps,
    );
    let report = |name: &str, run: &ClosedLoop<3, 2>| {
        let last = run.x.last().copied().unwrap_or(x0);
        println!(
            "unicycle {name}, SQP-RTI at {} Hz: final state {last:.3?}, closest to the obstacle's \
             centre {:.3} m (radius {} m), failed solves {}",
            1.0 / dt,
            unicycle::clearance(run),
            unicycle::OBSTACLE_RADIUS,
            run.failed
        );
    };
    report("with the obstacle constraint", &run);
    report("without it", &free);
    let path = out_path("unicycle")?;
    plot_closed_loop(
        &path,
        "unicycle parking around an obstacle, SQP-RTI",
        &unicycle::STATE_NAMES,
        &unicycle::INPUT_NAMES,
        &run,
    )?;
    println!("plot: {}", path.display());
    Ok(())
}
