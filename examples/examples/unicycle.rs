//! A unicycle (two inputs: speed and turn rate) parked at the origin with SQP-RTI inside a
//! corridor: `cargo run --release --example unicycle` (plot in `out/unicycle.png`).

use examples::own_model::{out_path, plot_closed_loop, rti_closed_loop, unicycle};
use mpc_runtime::nlp::OcpDefinition;

const N: usize = unicycle::INTERVALS;

fn main() -> Result<(), String> {
    let model = unicycle::Model::new(unicycle::PARAMS);
    let def: OcpDefinition<f64, { unicycle::NX }, { unicycle::NU }, N> = unicycle::parking();
    let x0 = unicycle::START;
    let run = rti_closed_loop::<_, 3, 2, N, { 2 * N }>(
        &model,
        &def,
        x0,
        unicycle::CONTROL_DT,
        unicycle::STEPS,
    );
    let last = run.x.last().copied().unwrap_or(x0);
    let clearance = run
        .x
        .iter()
        .map(|x| unicycle::obstacle(x, &[0.0; 2], &unicycle::PARAMS)[0].sqrt())
        .fold(f64::INFINITY, f64::min);
    println!(
        "unicycle, SQP-RTI at {} Hz: final state {last:.3?}, closest to the obstacle's centre \
         {clearance:.3} m (radius {} m, not enforced: box bounds only), failed solves {}",
        1.0 / unicycle::CONTROL_DT,
        unicycle::OBSTACLE_RADIUS,
        run.failed
    );
    let path = out_path("unicycle")?;
    plot_closed_loop(
        &path,
        "unicycle parking, SQP-RTI",
        &unicycle::STATE_NAMES,
        &unicycle::INPUT_NAMES,
        &run,
    )?;
    println!("plot: {}", path.display());
    Ok(())
}
