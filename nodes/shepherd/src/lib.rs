//! The `shepherd` command's modules: the command line (`cli`), one module per command, and
//! the launcher's file format, expansion and process supervisor. Nothing depends on this
//! crate; its library target exists for its own end-to-end tests.

pub mod bag;
pub mod cli;
pub mod delay;
pub mod dqn;
pub mod eval;
pub mod launch;
pub mod lut;
pub mod param;
pub mod play;
pub mod repro;
pub mod sim;
pub mod ui;
pub mod vehicle;

use cli::{BagCommand, Cli, Command, DelayCommand, DqnCommand, LutCommand, RulesCommand, VehicleCommand};

/// Runs one command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let quiet = cli.quiet;
    match cli.command {
        Command::Sim(a) => sim::run(a, quiet),
        Command::Vehicle(VehicleCommand::Fly(a)) => vehicle::fly(a),
        Command::Vehicle(VehicleCommand::Serve(a)) => vehicle::serve(a),
        Command::Vehicle(VehicleCommand::Airframe) => vehicle::airframe_show(),
        Command::Lut(LutCommand::Build(a)) => lut::build(a, quiet),
        Command::Lut(LutCommand::Sweep(a)) => lut::sweep(a, quiet),
        Command::Delay(DelayCommand::Fit(a)) => delay::fit(a),
        Command::Launch(a) => launch::run(a),
        Command::Param(p) => param::run(p),
        Command::Eval(a) => eval::run(a),
        Command::Play(a) => play::run(a),
        Command::Bag(BagCommand::Recover { bag }) => bag::recover(&bag),
        Command::Bag(BagCommand::Info { bag }) => bag::info(&bag),
        Command::Bag(BagCommand::Bench(a)) => bag::bench(a),
        Command::Repro(c) => repro::run(c, quiet),
        Command::Dqn(DqnCommand::Train(a)) => dqn::train(a, quiet),
        Command::Rules(RulesCommand::Show { rules, json }) => {
            let r = rules.rules()?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                let changes = r.changes();
                println!("# {} rules{}; fingerprint {}", r.preset, if changes.is_empty() { String::new() } else { format!(", changed: {}", changes.join(", ")) }, r.fingerprint());
                print!("{}", r.to_yaml());
            }
            Ok(())
        }
    }
}
