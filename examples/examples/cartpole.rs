//! The cart-pole swung up from hanging with SQP-RTI, on a track of limited length:
//! `cargo run --release --example cartpole` (plot in `out/cartpole.png`).

use examples::own_model::{cartpole, out_path, plot_closed_loop, rti_closed_loop};
use mpc_runtime::nlp::OcpDefinition;

const N: usize = cartpole::INTERVALS;

fn main() -> Result<(), String> {
    let model = cartpole::Model::new(cartpole::PARAMS);
    let def: OcpDefinition<f64, { cartpole::NX }, { cartpole::NU }, N> = cartpole::swing_up();
    let x0 = cartpole::START;
    let run = rti_closed_loop::<_, 4, 1, N, N, 0>(
        &model,
        &def,
        x0,
        cartpole::CONTROL_DT,
        cartpole::STEPS,
    );
    let last = run.x.last().copied().unwrap_or(x0);
    let track = run.x.iter().map(|x| x[0].abs()).fold(0.0, f64::max);
    println!(
        "cart-pole, SQP-RTI at {} Hz: final state {last:.3?}, largest |p| {track:.3} m \
         (track limit {} m), failed solves {}",
        1.0 / cartpole::CONTROL_DT,
        cartpole::TRACK_LIMIT,
        run.failed
    );
    let path = out_path("cartpole")?;
    plot_closed_loop(
        &path,
        "cart-pole swing-up, SQP-RTI",
        &cartpole::STATE_NAMES,
        &cartpole::INPUT_NAMES,
        &run,
    )?;
    println!("plot: {}", path.display());
    Ok(())
}
