//! `arena_estimator`: the estimator stepper on `/arena/detections`, `/drone/odom` and
//! `/planner/status`, publishing `/arena/state`, `/arena/markers` and (once, latched)
//! `/arena/static_markers`, and the REP 105 frame tree (`/tf_static` map -> odom, `/tf`
//! odom -> base_link). The `estimator.*`
//! parameters can be set while it runs.

use node_runtime::{run_node, Inbox, Started};
use pipeline::estimator::{EstimatorNodeParams, EstimatorOutput, EstimatorStepper};
use pipeline::rules::GameRules;
use pipeline::{log_bad_input, topics};
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::shepherd_msgs::msg as sm;

enum Event {
    Detections(sm::Detections),
    Odometry(Odometry),
    Status(sm::PlannerStatus),
    Params(EstimatorNodeParams),
}

fn main() {
    run_node("arena_estimator", &["estimator"], |Started { mut ros, params, param_changes }: Started<EstimatorNodeParams>| async move {
        let mut stepper = EstimatorStepper::from_params(&params)?;
        let state_pub = ros.publisher(&topics::ARENA_STATE)?;
        let marker_pub = ros.publisher(&topics::MARKERS)?;
        let static_marker_pub = ros.publisher(&topics::STATIC_MARKERS)?;
        let _ = static_marker_pub.publish(pipeline::estimator::markers::static_markers(&params.rules()?));
        // REP 105: map -> odom once (latched), odom -> base_link from each odometry sample.
        let tf_pub = ros.publisher(&topics::TF)?;
        let tf_static_pub = ros.publisher(&topics::TF_STATIC)?;
        let _ = tf_static_pub.publish(pipeline::convert::static_transforms());
        let mut inbox = Inbox::new(&ros);
        inbox.subscribe(&mut ros, &topics::DETECTIONS, Event::Detections)?;
        inbox.subscribe(&mut ros, &topics::DRONE_ODOM, Event::Odometry)?;
        inbox.subscribe(&mut ros, &topics::PLANNER_STATUS, Event::Status)?;
        inbox.add_param_changes(param_changes, Event::Params);
        let mut out = EstimatorOutput::default();
        while let Some(event) = inbox.next().await {
            match event {
                Event::Params(p) => {
                    if let Err(e) = stepper.set_params(p.estimator) {
                        log::error!("{e}");
                    }
                }
                Event::Detections(m) => stepper.detections(&m, &mut out),
                Event::Odometry(m) => stepper.odometry(&m, &mut out),
                Event::Status(m) => stepper.status(&m, &mut out),
            }
            out.bad.iter().for_each(log_bad_input);
            for s in out.states.drain(..) {
                let _ = state_pub.publish(s);
            }
            for m in out.markers.drain(..) {
                let _ = marker_pub.publish(m);
            }
            for t in out.transforms.drain(..) {
                let _ = tf_pub.publish(t);
            }
            out.clear();
        }
        Ok::<(), anyhow::Error>(())
    });
}
