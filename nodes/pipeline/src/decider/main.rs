//! `lut_decider`: the decider stepper on `/arena/state` and `/planner/status`, publishing
//! `/decider/decision`. Its policy's asset file (`lut_file` or `delay_file`) must be given.

use node_runtime::{run_node, Inbox, Started};
use pipeline::decider::{DeciderOutput, DeciderParams, DeciderStepper};
use pipeline::{log_bad_input, topics};
use shepherd_msgs::shepherd_msgs::msg as sm;

enum Input {
    State(sm::ArenaState),
    Status(sm::PlannerStatus),
}

fn main() {
    run_node("lut_decider", &[], |Started { mut ros, params, .. }: Started<DeciderParams>| async move {
        let mut stepper = DeciderStepper::from_params(&params)?;
        log::info!("policy {} ready", stepper.policy());
        let decision_pub = ros.publisher(&topics::DECISION)?;
        let mut inbox = Inbox::new(&ros);
        inbox.subscribe(&mut ros, &topics::ARENA_STATE, Input::State)?;
        inbox.subscribe(&mut ros, &topics::PLANNER_STATUS, Input::Status)?;
        let mut out = DeciderOutput::default();
        while let Some(input) = inbox.next().await {
            match input {
                Input::State(m) => stepper.state(&m, &mut out),
                Input::Status(m) => stepper.status(&m, &mut out),
            }
            out.bad.iter().for_each(log_bad_input);
            for d in out.decisions.drain(..) {
                let _ = decision_pub.publish(d);
            }
            out.clear();
        }
        Ok::<(), anyhow::Error>(())
    });
}
