//! `trajectory_planner`: the planner stepper on `/arena/state` and `/decider/decision`,
//! publishing `/planner/setpoint` and `/planner/status`.

use node_runtime::{run_node, Inbox, Started};
use pipeline::planner::{PlannerNodeParams, PlannerOutput, PlannerStepper};
use pipeline::{log_bad_input, topics};
use shepherd_msgs::shepherd_msgs::msg as sm;

enum Input {
    State(sm::ArenaState),
    Decision(sm::Decision),
}

fn main() {
    run_node("trajectory_planner", &[], |Started { mut ros, params, .. }: Started<PlannerNodeParams>| async move {
        let mut stepper = PlannerStepper::from_params(&params)?;
        let sp_pub = ros.publisher(&topics::SETPOINT)?;
        let status_pub = ros.publisher(&topics::PLANNER_STATUS)?;
        let mut inbox = Inbox::new(&ros);
        inbox.subscribe(&mut ros, &topics::ARENA_STATE, Input::State)?;
        inbox.subscribe(&mut ros, &topics::DECISION, Input::Decision)?;
        let mut out = PlannerOutput::default();
        while let Some(input) = inbox.next().await {
            match input {
                Input::State(m) => stepper.state(&m, &mut out),
                Input::Decision(m) => stepper.decision(&m, &mut out),
            }
            out.bad.iter().for_each(log_bad_input);
            for (sp, status) in out.steps.drain(..) {
                let _ = sp_pub.publish(sp);
                let _ = status_pub.publish(status);
            }
            out.clear();
        }
        Ok::<(), anyhow::Error>(())
    });
}
